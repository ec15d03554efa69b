//! The blend's weights, hand-over and passivity, on scripted tool motions: the tool's pose is
//! imposed (as an operator stiff enough to move it anyway would) and the work the guides do
//! on it, W = ∫ F·Ẋ dt, is summed from the displacement of every tick.

use super::*;
use crate::control::{GuideController, pose_error};
use nalgebra::{Translation3, UnitQuaternion, Vector3};
use vguide_shared::protocol::GuideRef;
use vguide_shared::{GuideSpec, KeyPoint, XSpline};

const DT_S: f64 = 0.001;

/// A straight guide along x at (y, z), with the tool orientation `q` all along.
fn line(id: i64, y: f64, z: f64, q: UnitQuaternion<f64>) -> Arc<ActiveGuide> {
    let kps = (0..4)
        .map(|i| KeyPoint::new(Vector3::new(0.3 + 0.1 * i as f64, y, z), *q.quaternion()))
        .collect();
    Arc::new(ActiveGuide {
        guide: GuideRef { id, version: 1 },
        spline: XSpline::new(&GuideSpec::new(kps)).unwrap(),
    })
}

/// One leg of a scripted motion: from (p0, q0) to (p1, q1) in `duration_s`, minimum jerk.
#[derive(Clone, Copy)]
struct Leg {
    duration_s: f64,
    p0: Vector3<f64>,
    p1: Vector3<f64>,
    q0: UnitQuaternion<f64>,
    q1: UnitQuaternion<f64>,
}

/// Minimum-jerk τ(u) = 10u³ − 15u⁴ + 6u⁵ and dτ/du.
fn min_jerk(u: f64) -> (f64, f64) {
    let u = u.clamp(0.0, 1.0);
    (
        u * u * u * (10.0 - 15.0 * u + 6.0 * u * u),
        30.0 * u * u * (1.0 - u) * (1.0 - u),
    )
}

/// Pose and twist of a script at `t_s` (every leg starts and ends at rest).
fn pose_at(legs: &[Leg], mut t_s: f64) -> (Isometry3<f64>, Vector6<f64>) {
    let mut leg = legs[legs.len() - 1];
    let mut u = 1.0;
    for l in legs {
        if t_s <= l.duration_s {
            leg = *l;
            u = t_s / l.duration_s;
            break;
        }
        t_s -= l.duration_s;
    }
    let (tau, dtau) = min_jerk(u);
    let dtau_dt = dtau / leg.duration_s;
    let p = leg.p0 + (leg.p1 - leg.p0) * tau;
    let rel = leg.q1 * leg.q0.inverse();
    let axis_angle = rel.scaled_axis();
    let q = UnitQuaternion::from_scaled_axis(axis_angle * tau) * leg.q0;
    let v = (leg.p1 - leg.p0) * dtau_dt;
    let w = axis_angle * dtau_dt;
    (
        Isometry3::from_parts(Translation3::from(p), q),
        Vector6::new(v.x, v.y, v.z, w.x, w.y, w.z),
    )
}

/// What a scripted run measured.
#[derive(Debug)]
struct Run {
    /// Σ w_i·H_i at the first tick, J.
    initial_energy_j: f64,
    /// The largest W(t) over the run, J.
    max_work_j: f64,
    /// The largest |F(t+1) − F(t)| of the force half, N.
    max_force_step_n: f64,
    /// Weights at the end.
    final_weights: Vec<f64>,
    /// Weights after every tick.
    weights: Vec<Vec<f64>>,
}

/// Holds the tool at the script's start for 0.3 s (the guides engage), then runs the script
/// and 0.2 s at rest after it.
fn run(set: &mut GuideSet, legs: &[Leg]) -> Run {
    let (x0, _) = pose_at(legs, 0.0);
    for _ in 0..300 {
        set.update(&x0, &Vector6::zeros(), DT_S).unwrap();
    }
    let total_s: f64 = legs.iter().map(|l| l.duration_s).sum();
    let ticks = (total_s / DT_S).round() as usize + 200;
    let mut r = Run {
        initial_energy_j: 0.0,
        max_work_j: f64::NEG_INFINITY,
        max_force_step_n: 0.0,
        final_weights: vec![],
        weights: vec![],
    };
    let mut work_j = 0.0;
    let mut last_f: Option<Vector6<f64>> = None;
    for k in 0..ticks {
        let (x, v) = pose_at(legs, k as f64 * DT_S);
        let out = set.update(&x, &v, DT_S).unwrap();
        if k == 0 {
            r.initial_energy_j = out.stored_energy_j;
        }
        if let Some(f) = last_f {
            let step = (out.wrench - f).fixed_rows::<3>(0).norm();
            if step > r.max_force_step_n && std::env::var("BLEND_DEBUG").is_ok() {
                eprintln!("tick {k}: step {step:.3} N, {:?}", set.status());
            }
            r.max_force_step_n = r.max_force_step_n.max(step);
        }
        last_f = Some(out.wrench);
        // The tool moves from X_k to X_k+1 under F_k.
        let (x1, _) = pose_at(legs, (k + 1) as f64 * DT_S);
        let dx = pose_error(
            &x1.translation.vector,
            x1.rotation.quaternion(),
            &x.translation.vector,
            x.rotation.quaternion(),
        );
        work_j += out.wrench.dot(&dx);
        r.max_work_j = r.max_work_j.max(work_j);
        let w: Vec<f64> = set.status()[..]
            .iter()
            .flatten()
            .map(|s| s.weight)
            .collect();
        r.weights.push(w);
    }
    r.final_weights = r.weights.last().cloned().unwrap_or_default();
    r
}

fn set_of(
    guides: &[Arc<ActiveGuide>],
    params: BlendParams,
    mode: Mode,
    tool: &Isometry3<f64>,
) -> GuideSet {
    let mut set = GuideSet::new(soft_gains());
    set.set_mode(mode);
    let mut arr = [const { None }; MAX_GUIDES];
    for (slot, g) in arr.iter_mut().zip(guides) {
        *slot = Some(g.clone());
    }
    set.set_guides(arr, params, tool, &mut |_| {});
    set
}

/// K_p = 1000 N/m: a guide 2.5 cm away is within the approach's 30 N (docs/architecture.md
/// §4), so both guides of a test engage with Eq. (4) at the start.
fn soft_gains() -> Gains {
    Gains {
        stiffness: [1000.0, 1000.0, 1000.0, 3000.0, 3000.0, 3000.0],
        ..Gains::default()
    }
}

fn params(blend: BlendMode, energy_tank: bool) -> BlendParams {
    BlendParams {
        blend,
        energy_tank,
        ..BlendParams::default()
    }
}

#[test]
fn probabilistic_weights_are_the_normalized_gaussians() {
    let mut w = [0.0; 2];
    probabilistic_weights(&[0.01, 0.03], 0.02, &mut w);
    // exp(−d²/2σ²): exp(−0.125) and exp(−1.125); ratio e⁻¹.
    let expect0 = 1.0 / (1.0 + (-1.0_f64).exp());
    assert!((w[0] - expect0).abs() < 1e-12, "{w:?}");
    assert!((w[0] + w[1] - 1.0).abs() < 1e-12);
    // Far from every guide the weights stay finite and favour the nearest.
    let mut far = [0.0; 3];
    probabilistic_weights(&[10.0, 10.5, 30.0], 0.02, &mut far);
    assert_eq!(far, [1.0, 0.0, 0.0]);
}

#[test]
fn one_guide_set_is_the_single_guide_controller_bit_for_bit() {
    let q = UnitQuaternion::identity();
    let g = line(1, 0.0, 0.5, q);
    let legs = [Leg {
        duration_s: 0.5,
        p0: Vector3::new(0.35, 0.004, 0.5),
        p1: Vector3::new(0.5, -0.003, 0.51),
        q0: q,
        q1: UnitQuaternion::from_euler_angles(0.1, 0.0, 0.05),
    }];
    let (x0, _) = pose_at(&legs, 0.0);
    let mut single = GuideController::new(Gains::default());
    single.set_mode(Mode::Guided);
    single.set_guide(Some(g.clone()), &x0);
    let mut set = GuideSet::new(Gains::default());
    set.set_mode(Mode::Guided);
    set.set_guide(Some(g), &x0, &mut |_| {});
    for k in 0..600 {
        let (x, v) = pose_at(&legs, k as f64 * DT_S);
        let a = single.update(&x, &v, DT_S).unwrap();
        let b = set.update(&x, &v, DT_S).unwrap();
        assert_eq!(a.wrench, b.wrench, "tick {k}");
        assert_eq!(a.vm, b.vm, "tick {k}");
    }
    assert_eq!(set.status()[0].unwrap().weight, 1.0);
}

/// Two parallel guides 2.5 cm apart whose tool orientations differ by 60° about x. The tool
/// is carried from A to 5 mm off A, turned to B's orientation (the guides apply no torque in
/// `guided_translation`, so they do no work), then carried onto B; every leg from rest to
/// rest. The turn makes B the nearer guide in the L-weighted distance while B's spring holds
/// far more energy (2 cm stretched against 5 mm): switching the weights to B injects energy,
/// which B then spends pulling the tool onto itself.
fn turn_then_carry() -> (Vec<Arc<ActiveGuide>>, Vec<Leg>) {
    let qa = UnitQuaternion::identity();
    let qb = UnitQuaternion::from_euler_angles(std::f64::consts::FRAC_PI_3, 0.0, 0.0);
    let guides = vec![line(1, 0.0, 0.5, qa), line(2, 0.025, 0.5, qb)];
    let on_a = Vector3::new(0.45, 0.0, 0.5);
    let p = Vector3::new(0.45, 0.005, 0.5);
    let legs = vec![
        Leg {
            duration_s: 1.0,
            p0: on_a,
            p1: p,
            q0: qa,
            q1: qa,
        },
        Leg {
            duration_s: 1.0,
            p0: p,
            p1: p,
            q0: qa,
            q1: qb,
        },
        Leg {
            duration_s: 2.0,
            p0: p,
            p1: Vector3::new(0.45, 0.025, 0.5),
            q0: qb,
            q1: qb,
        },
    ];
    (guides, legs)
}

#[test]
fn without_the_tank_a_weight_switch_does_more_work_than_the_springs_held() {
    let (guides, legs) = turn_then_carry();
    let (x0, _) = pose_at(&legs, 0.0);
    let mut set = set_of(
        &guides,
        params(BlendMode::Probabilistic, false),
        Mode::GuidedTranslation,
        &x0,
    );
    let r = run(&mut set, &legs);
    eprintln!(
        "turn then carry without the tank: W_max {:.4} J, H(0) {:.4} J, force step {:.3} N",
        r.max_work_j, r.initial_energy_j, r.max_force_step_n
    );
    assert!(r.final_weights[1] > 0.99, "{:?}", r.final_weights);
    assert!(
        r.max_work_j > r.initial_energy_j + 0.05,
        "W = {} J against H(0) = {} J",
        r.max_work_j,
        r.initial_energy_j
    );
}

#[test]
fn with_the_tank_the_guides_never_do_more_work_than_their_springs_held() {
    let (guides, legs) = turn_then_carry();
    let (x0, _) = pose_at(&legs, 0.0);
    for blend in [BlendMode::Probabilistic, BlendMode::Nearest] {
        let mut set = set_of(&guides, params(blend, true), Mode::GuidedTranslation, &x0);
        let r = run(&mut set, &legs);
        eprintln!(
            "turn then carry with the tank, {blend:?}: W_max {:.4} J, H(0) {:.4} J, force step {:.3} N",
            r.max_work_j, r.initial_energy_j, r.max_force_step_n
        );
        assert!(
            r.max_work_j <= r.initial_energy_j * 1.01 + 1e-3,
            "{blend:?}: W = {} J against H(0) = {} J",
            r.max_work_j,
            r.initial_energy_j
        );
        assert!(r.max_force_step_n <= 2.0, "{blend:?}: {r:?}");
        // Carried onto B, the tool is followed by B in the end.
        assert!(
            r.final_weights[1] > 0.99,
            "{blend:?}: {:?}",
            r.final_weights
        );
        for w in &r.weights {
            assert!(w.iter().all(|&x| x >= 0.0) && w.iter().sum::<f64>() <= 1.0 + 1e-12);
        }
    }
}

/// Two guides 4 cm apart with the same orientation; the tool goes from A to B and back
/// (each leg from rest to rest) in `guided`.
#[test]
fn a_round_trip_between_two_guides_is_passive_and_free_of_force_steps() {
    let q = UnitQuaternion::identity();
    let guides = vec![line(1, 0.0, 0.5, q), line(2, 0.025, 0.5, q)];
    let a = Vector3::new(0.4, 0.002, 0.5);
    let b = Vector3::new(0.5, 0.023, 0.5);
    let leg = |p0, p1| Leg {
        duration_s: 0.8,
        p0,
        p1,
        q0: q,
        q1: q,
    };
    let legs = [leg(a, b), leg(b, a)];
    let (x0, _) = pose_at(&legs, 0.0);
    for blend in [BlendMode::Probabilistic, BlendMode::Nearest] {
        // σ well below the guides' spacing: near one guide, the other has no weight.
        let p = BlendParams {
            sigma_m: 0.006,
            ..params(blend, true)
        };
        let mut set = set_of(&guides, p, Mode::Guided, &x0);
        let r = run(&mut set, &legs);
        eprintln!(
            "round trip, {blend:?}: W_max {:.4} J, H(0) {:.4} J, force step {:.3} N",
            r.max_work_j, r.initial_energy_j, r.max_force_step_n
        );
        assert!(
            r.max_work_j <= r.initial_energy_j * 1.01 + 1e-3,
            "{blend:?}: {r:?}"
        );
        assert!(
            r.max_force_step_n <= 2.0,
            "{blend:?}: {}",
            r.max_force_step_n
        );
        assert!(
            r.final_weights[0] > 0.99,
            "{blend:?}: {:?}",
            r.final_weights
        );
        // Half-way the other guide was followed.
        let mid = &r.weights[800];
        assert!(mid[1] > 0.9, "{blend:?}: {mid:?}");
    }
}

#[test]
fn nearest_keeps_its_guide_within_the_hysteresis() {
    let q = UnitQuaternion::identity();
    let guides = vec![line(1, 0.0, 0.5, q), line(2, 0.02, 0.5, q)];
    // Just past half-way (d_A = 10.5 mm, d_B = 9.5 mm): within the 5 mm hysteresis.
    let x = Isometry3::from_parts(
        Translation3::new(0.45, 0.0105, 0.5),
        UnitQuaternion::identity(),
    );
    let mut set = set_of(&guides, params(BlendMode::Nearest, true), Mode::Free, &x);
    let near_a = Isometry3::from_parts(Translation3::new(0.45, 0.002, 0.5), q);
    set.update(&near_a, &Vector6::zeros(), DT_S).unwrap();
    for _ in 0..500 {
        set.update(&x, &Vector6::zeros(), DT_S).unwrap();
    }
    assert_eq!(set.followed(), 0);
    assert_eq!(set.status()[0].unwrap().weight, 1.0);
    // 15 mm from A, 5 mm from B: past the hysteresis, handed over in HANDOVER_S.
    let x = Isometry3::from_parts(Translation3::new(0.45, 0.015, 0.5), q);
    set.update(&x, &Vector6::zeros(), DT_S).unwrap();
    let w = set.status()[1].unwrap().weight;
    assert!(w > 0.0 && w <= DT_S / HANDOVER_S + 1e-12, "{w}");
    for _ in 0..(HANDOVER_S / DT_S) as usize {
        set.update(&x, &Vector6::zeros(), DT_S).unwrap();
    }
    assert_eq!(set.followed(), 1);
    assert!((set.status()[1].unwrap().weight - 1.0).abs() < 1e-9);
}

#[test]
fn the_idle_guides_vms_track_the_tool_far_from_them() {
    // B is 30 cm away: its VM must follow the tool's closest point, not run Eq. (9) there.
    let q = UnitQuaternion::identity();
    let guides = vec![line(1, 0.0, 0.5, q), line(2, 0.3, 0.5, q)];
    let legs = [Leg {
        duration_s: 1.0,
        p0: Vector3::new(0.32, 0.001, 0.5),
        p1: Vector3::new(0.58, 0.001, 0.5),
        q0: q,
        q1: q,
    }];
    let (x0, _) = pose_at(&legs, 0.0);
    let mut set = set_of(
        &guides,
        params(BlendMode::Probabilistic, true),
        Mode::Guided,
        &x0,
    );
    run(&mut set, &legs);
    let st = set.status();
    let (a, b) = (st[0].unwrap(), st[1].unwrap());
    // Both VMs are level with the tool along x (x = 0.58 is s = 0.28 on both lines).
    assert!((a.s - 0.28).abs() < 0.005, "{a:?}");
    assert!((b.s - 0.28).abs() < 0.005, "{b:?}");
    assert!(
        b.weight < 1e-9 && (b.distance_m - 0.299).abs() < 0.002,
        "{b:?}"
    );
}

#[test]
fn detaching_the_set_retires_every_guide() {
    let q = UnitQuaternion::identity();
    let guides = vec![
        line(1, 0.0, 0.5, q),
        line(2, 0.02, 0.5, q),
        line(3, 0.04, 0.5, q),
    ];
    let x = Isometry3::identity();
    let mut set = set_of(
        &guides,
        params(BlendMode::Probabilistic, true),
        Mode::Free,
        &x,
    );
    let mut retired = vec![];
    set.set_guide(None, &x, &mut |g| retired.push(g.guide.id));
    retired.sort();
    assert_eq!(retired, [1, 2, 3]);
    assert!(set.guide().is_none());
    let out = set.update(&x, &Vector6::zeros(), DT_S).unwrap();
    assert_eq!(out, BlendOutput::default());
}
