//! Headless controller tests on the default robot with the manual clock: no sleeps, every
//! test deterministic (issue #3 §5).

mod common;

use common::*;
use nalgebra::{UnitQuaternion, Vector3, Vector6};
use vguide_server::control::soft_beta;
use vguide_server::robot::{RobotModel, UR5E_HOME_Q};
use vguide_server::rt::{Command, Snapshot};
use vguide_shared::protocol::{FaultKind, Gains, Mode};
use vguide_shared::quat;
use vguide_shared::{GuideSpec, KeyPoint, XSpline};

#[test]
fn gravity_compensation_holds_the_arm() {
    let mut h = Harness::new();
    let s = h.run(10_000);
    let drift =
        s.q.iter()
            .zip(UR5E_HOME_Q)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
    assert!(drift < 1e-6, "drift {drift} rad over 10 s");
    assert_eq!(s.fault_count, 0);
}

#[test]
fn free_mode_push_moves_the_tool_along_the_push() {
    for dir in [
        Vector3::x(),
        Vector3::y(),
        -Vector3::z(),
        Vector3::new(1.0, 1.0, 1.0).normalize(),
    ] {
        let mut h = Harness::new();
        let p0 = tool_p(&h.snap());
        let f = dir * 10.0;
        h.push([f.x, f.y, f.z, 0.0, 0.0, 0.0]);
        let s = h.run(100);
        let d = tool_p(&s) - p0;
        assert!(d.norm() > 1e-3, "moved only {} m", d.norm());
        // The arm's operational-space inertia is anisotropic, so the motion is not exactly
        // parallel to the push; it must still be mostly along it.
        let cos = d.normalize().dot(&dir);
        assert!(
            cos > 0.75,
            "push {dir:?} moved the tool along {d:?} (cos {cos})"
        );
    }
}

#[test]
fn straight_guide_lateral_stiffness_and_return() {
    let mut h = Harness::frictionless();
    // The controller's law exactly: joint friction would hold the tool a fraction of a mm
    // short of equilibrium (friction.rs tests the arm with friction).
    h.attach(&straight_guide(3), 1);
    h.send(Command::SetMode(Mode::Guided));
    let rest = h.run(500);
    let p_rest = tool_p(&rest);
    h.push([20.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    let s = h.run(3000);
    let dev = (tool_p(&s) - p_rest).x;
    assert!(
        (dev - 0.002).abs() <= 0.0002,
        "20 N lateral gives {dev} m, want 2.0 mm ± 10 %"
    );
    // Back onto the guide after release (the guide leaves motion along it free).
    h.release();
    let s = h.run(3000);
    let back = lateral_distance(&s);
    assert!(back < 1e-5, "returned to within {back} m of the guide");
}

#[test]
fn hand_pulling_along_the_guide_off_to_the_side_follows_it() {
    let mut h = Harness::new();
    h.attach(&straight_guide(3), 1);
    h.send(Command::SetMode(Mode::Guided));
    let p0 = tool_p(&h.run(300));
    // The hand walks along +y at 0.1 m/s, 1 cm off to the side (+x).
    let mut worst = 0.0f64;
    let s = h.run_with(1200, |k, s, h| {
        if k % 10 == 0 {
            let y = 0.1 * k as f64 * 1e-3;
            h.hand(p0 + Vector3::new(0.01, y, 0.0), None);
        }
        if k > 200 {
            let d = tool_p(s) - p0;
            worst = worst.max((d.x * d.x + d.z * d.z).sqrt());
        }
    });
    let travelled = (tool_p(&s) - p0).y;
    assert!(
        travelled > 0.08,
        "tool moved only {travelled} m along the guide"
    );
    assert!(worst < 1e-3, "lateral error {worst} m");
}

#[test]
fn curved_guide_orientation_follows_and_torque_stiffness() {
    let mut h = Harness::new();
    let spec = curved_guide();
    let g = h.attach(&spec, 1);
    h.send(Command::SetMode(Mode::Guided));
    h.run(300);
    // Pull along the guide with a position-only hand placed ahead on the curve.
    let mut worst = 0.0f64;
    let s_end = 0.7 * g.spline.s_max();
    let s = h.run_with(4000, |k, s, h| {
        if k % 10 == 0 {
            let vm = s.vm.unwrap();
            let (p, _) = g.spline.pose((vm.s + 0.02).min(s_end));
            h.hand(p, None);
        }
        if k > 300 {
            let vm = s.vm.unwrap();
            let err = quat::angle_between(s.world_from_tcp.rotation.quaternion(), &vm.orientation);
            worst = worst.max(err);
        }
    });
    let vm = s.vm.unwrap();
    assert!(
        vm.s > 0.4 * g.spline.s_max(),
        "moved to s = {} of {}",
        vm.s,
        g.spline.s_max()
    );
    assert!(worst < 0.01, "orientation error {worst} rad");
    // 2 N·m about a tool axis orthogonal to the guide's rotation direction: τ/K_rot.
    h.release();
    let rest = h.run(2000);
    let smp = g.spline.sample(rest.vm.unwrap().s);
    let w = Vector3::new(smp.jacobian[3], smp.jacobian[4], smp.jacobian[5]);
    let tool_x = quat::rotate(rest.world_from_tcp.rotation.quaternion(), &Vector3::x());
    let axis = if w.norm() > 1e-9 {
        (tool_x - w * (tool_x.dot(&w) / w.norm_squared())).normalize()
    } else {
        tool_x
    };
    let t = axis * 2.0;
    h.push([0.0, 0.0, 0.0, t.x, t.y, t.z]);
    let s = h.run(4000);
    let rot = quat::rotation_vector(&quat::mul(
        s.world_from_tcp.rotation.quaternion(),
        &quat::conj(rest.world_from_tcp.rotation.quaternion()),
    ));
    let angle = rot.dot(&axis);
    let want = 2.0 / 3000.0;
    assert!(
        (angle - want).abs() <= 0.1 * want,
        "2 N·m gives {angle} rad, want {want} ± 10 %"
    );
}

#[test]
fn virtual_stops_hold_the_end_and_push_back() {
    let mut h = Harness::new();
    let spec = straight_guide(3);
    let g = h.attach(&spec, 1);
    h.send(Command::SetMode(Mode::Guided));
    h.run(300);
    let end = g.spline.pose(g.spline.s_max()).0;
    // Walk the hand to 5 cm past the end and hold it there.
    let p0 = tool_p(&h.snap());
    let target = end + Vector3::new(0.0, 0.05, 0.0);
    let mut worst = 0.0f64;
    let s = h.run_with(5000, |k, s, h| {
        if k % 10 == 0 {
            let a = (k as f64 / 3000.0).min(1.0);
            h.hand(p0 + (target - p0) * a, None);
        }
        worst = worst.max((tool_p(s) - end).y);
    });
    let past = (tool_p(&s) - end).norm();
    assert!(
        worst < 0.01 && past < 0.01,
        "tool went {worst} m past the end (now {past} m)"
    );
    // The stop pushes back: the guide force opposes the hand's pull along the guide.
    let pull = s.operator_wrench[1];
    let push_back = s.force[1];
    assert!(pull > 10.0, "hand pull {pull} N");
    assert!(
        push_back < -0.9 * pull,
        "guide force {push_back} N against a {pull} N pull"
    );
    // After release the tool does not go past the end.
    h.release();
    let mut beyond = 0.0f64;
    h.run_with(2000, |_, s, _| beyond = beyond.max((tool_p(s) - end).y));
    assert!(
        beyond < past + 1e-4,
        "went {beyond} m past the end after release"
    );
}

#[test]
fn soft_guide_follows_beta_and_a_45_n_pull_escapes() {
    let mut h = Harness::frictionless();
    // The controller's law exactly: joint friction would hold the tool a fraction of a mm
    // short of equilibrium (friction.rs tests the arm with friction).
    h.attach(&straight_guide(3), 1);
    h.send(Command::SetMode(Mode::Soft));
    h.run(500);
    // A 15 N push is held (the peak pull is ≈ 0.29·K·d_max = 29 N).
    h.push([15.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    let s = h.run(3000);
    let f = Vector3::new(s.force[0], s.force[1], s.force[2]).norm();
    assert!(
        (f - 15.0).abs() < 0.3,
        "soft guide balances 15 N with {f} N"
    );
    let y = lateral_distance(&s) / 0.01;
    assert!(y < 1.0);
    // The pull follows β(Y): |F| = β(Y)·K·|e| with Y, e measured from the snapshot.
    let e = lateral_distance(&s);
    let expect = soft_beta(e / 0.01) * 10_000.0 * e;
    assert!(
        (f - expect).abs() < 0.02 * expect,
        "|F| {f} vs β(Y)·K·d {expect}"
    );
    // A 45 N hand pull escapes: beyond d_max the guide force is zero.
    let p = tool_p(&s);
    h.hand(p + Vector3::new(0.15, 0.0, 0.0), None);
    let s = h.run(3000);
    let d = lateral_distance(&s);
    assert!(d > 0.01, "still held at {d} m");
    let f = Vector3::new(s.force[0], s.force[1], s.force[2]).norm();
    assert_eq!(f, 0.0);
    assert!(s.beta == 0.0);
}

#[test]
fn guided_translation_holds_position_frees_orientation() {
    let mut h = Harness::new();
    h.attach(&straight_guide(3), 1);
    h.send(Command::SetMode(Mode::GuidedTranslation));
    let rest = h.run(500);
    h.push([20.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    let s = h.run(2000);
    let dev = (tool_p(&s) - tool_p(&rest)).x;
    assert!(
        (dev - 0.002).abs() < 0.0002,
        "lateral deviation {dev} m, want 2 mm"
    );
    h.release();
    let rest = h.run(2000);
    // A small torque turns the tool freely while its position stays on the guide.
    h.push([0.0, 0.0, 0.0, 0.2, 0.1, 0.3]);
    let s = h.run(1000);
    let turned = quat::angle_between(
        s.world_from_tcp.rotation.quaternion(),
        rest.world_from_tcp.rotation.quaternion(),
    );
    assert!(turned > 0.1, "orientation is not free: turned {turned} rad");
    assert!(
        lateral_distance(&s) < 5e-4,
        "position left the guide by {} m",
        lateral_distance(&s)
    );
    assert!(
        s.force[3..].iter().all(|&t| t.abs() < 1e-9),
        "torque {:?}",
        &s.force[3..]
    );
}

#[test]
fn hot_swap_while_moving_keeps_the_force_continuous() {
    let mut h = Harness::new();
    let a = straight_guide(3);
    h.attach(&a, 1);
    h.send(Command::SetMode(Mode::Guided));
    let p0 = tool_p(&h.run(300));
    // A refined version of the same path: more key points, another parameterization.
    let mut b = straight_guide(7);
    b.parameterization = vguide_shared::Parameterization::Chord;
    let mut forces = Vec::new();
    let mut speed = 0.0;
    h.run_with(1500, |k, s, h| {
        if k % 5 == 0 {
            h.hand(
                p0 + Vector3::new(0.0, -0.1 + 0.1 * k as f64 * 1e-3, 0.0)
                    + Vector3::new(0.0, 0.1, 0.0),
                None,
            );
        }
        if k == 1000 {
            speed = Vector3::new(s.tool_twist[0], s.tool_twist[1], s.tool_twist[2]).norm();
            h.attach(&b, 2);
        }
        if (990..1010).contains(&k) {
            forces.push(Vector3::new(s.force[0], s.force[1], s.force[2]));
        }
    });
    assert!(speed > 0.05, "tool speed at the swap {speed} m/s");
    let step = forces
        .windows(2)
        .map(|w| (w[1] - w[0]).norm())
        .fold(0.0, f64::max);
    assert!(step <= 2.0, "force step {step} N at the hot swap");
    assert_eq!(h.snap().guide.unwrap().version, 2);
}

#[test]
fn non_finite_command_and_guide_fall_back_safely() {
    let mut h = Harness::new();
    h.attach(&straight_guide(3), 1);
    h.send(Command::SetMode(Mode::Guided));
    h.run(200);
    h.push([f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0]);
    let s = h.run(100);
    assert!(
        s.fault_list()
            .iter()
            .any(|f| f.kind == FaultKind::NonFiniteCommand)
    );
    assert!(s.q.iter().all(|v| v.is_finite()));
    // A guide whose evaluation would overflow (key points astronomically far away) is
    // refused before it can reach the loop: coordinates are limited to ±1e6 m (found by the
    // guide fuzz target, docs/fuzzing.md).
    let far = GuideSpec::new(vec![
        KeyPoint::new(
            Vector3::new(1e154, 0.0, 0.0),
            *UnitQuaternion::identity().quaternion(),
        ),
        KeyPoint::new(
            Vector3::new(1e154, 1e154, 0.0),
            *UnitQuaternion::identity().quaternion(),
        ),
    ]);
    assert!(
        matches!(
            XSpline::new(&far),
            Err(vguide_shared::GuideError::PositionOutOfRange { .. })
        ),
        "a guide 1e154 m away was not refused"
    );
    assert_eq!(h.snap().force.iter().filter(|f| !f.is_finite()).count(), 0);
}

/// Deterministic pseudo-random numbers (SplitMix64).
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
}

fn random_pushes(h: &mut Harness, seconds: usize, seed: u64) -> (f64, f64) {
    let mut rng = Rng(seed);
    let mut max_dq = 0.0f64;
    let mut max_dev = 0.0f64;
    for _ in 0..seconds * 10 {
        let w = [
            20.0 * rng.next(),
            20.0 * rng.next(),
            20.0 * rng.next(),
            1.5 * rng.next(),
            1.5 * rng.next(),
            1.5 * rng.next(),
        ];
        h.push(w);
        let s = h.run(100);
        max_dq = s.dq.iter().fold(max_dq, |m, v| m.max(v.abs()));
        if let Some(vm) = s.vm {
            max_dev = max_dev.max((tool_p(&s) - vm.position).norm());
        }
        assert!(s.q.iter().chain(s.dq.iter()).all(|v| v.is_finite()));
    }
    (max_dq, max_dev)
}

#[test]
fn stability_under_random_pushes() {
    let mut h = Harness::new();
    h.attach(&curved_guide(), 1);
    h.send(Command::SetMode(Mode::Guided));
    h.run(300);
    let (max_dq, max_dev) = random_pushes(&mut h, 10, 7);
    eprintln!("10 s of random pushes: max |q̇| {max_dq:.2} rad/s, max deviation {max_dev:.4} m");
    // Random 20 N pushes slide the arm along the guide between its stops at speed; the joint
    // speed damping keeps the joints near their π rad/s limit and nothing diverges.
    assert!(
        max_dq < 2.0 * std::f64::consts::PI,
        "joint speed reached {max_dq} rad/s"
    );
    // The largest deviations are overshoots at the virtual stops (guide force saturated).
    assert!(max_dev < 0.05, "tool left the guide by {max_dev} m");
    // Released, the arm coasts along the guide (only B_s = 5 N·s/m damps motion along s)
    // and its motion decays.
    h.release();
    let s1 = h.run(1000);
    let s2 = h.run(4000);
    let speed = |s: &Snapshot| s.dq.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let s3 = h.run(4000);
    // Decays, or was already at rest (below 1 mrad/s) when it was let go.
    assert!(
        speed(&s2) < 0.1 && (speed(&s2) < speed(&s1) || speed(&s1) < 1e-3),
        "still moving: {:?}",
        s2.dq
    );
    assert!(speed(&s3) < 1e-3, "not at rest: {:?}", s3.dq);
    assert!(lateral_distance(&s2) < 1e-3);
    assert_eq!(s2.fault_count, 0);
}

/// The paper's gains at 1 kHz need each joint's effective inertia above (2·dt·B + dt²·K)/4,
/// with K, B the joint-space gains JᵀKJ, JᵀBJ. The UR5e's wrist links alone are far below it;
/// the modelled gearbox armature (0.1 kg·m²) lifts every joint above it, and the simulation
/// shows the difference: without armature the guided arm diverges.
#[test]
fn armature_bound_and_instability_without_it() {
    let dt = 1e-3;
    let gains = Gains::default();
    let rot_bound = (2.0 * dt * gains.damping[3] + dt * dt * gains.stiffness[3]) / 4.0;
    assert!(
        (rot_bound - 0.01575).abs() < 1e-12,
        "paper gains give {rot_bound} kg·m²"
    );
    let with = RobotModel::ur5e();
    let mut without = with.clone();
    for j in &mut without.joints {
        j.armature_kg_m2 = 0.0;
    }
    let margin = |model: &RobotModel| -> Vec<f64> {
        // Effective inertia 1/(M⁻¹)_ii from the simulation: unit torque at rest, without the
        // joints' dry friction (it is solved in the same step and would hold the joint).
        let mut sim = vguide_server::sim::Sim::new(&model.frictionless(), dt, Vector3::zeros());
        let mut kin = vguide_server::robot::Kinematics::default();
        model.forward(&UR5E_HOME_Q, &Vector3::zeros(), &mut kin);
        let k = nalgebra::Matrix6::from_diagonal(&Vector6::from(gains.stiffness));
        let b = nalgebra::Matrix6::from_diagonal(&Vector6::from(gains.damping));
        let j6 = kin.jacobian.fixed_columns::<6>(0).into_owned();
        let kq = j6.transpose() * k * j6;
        let bq = j6.transpose() * b * j6;
        (0..6)
            .map(|i| {
                sim.set_state(&UR5E_HOME_Q, &[0.0; 7]);
                let mut tau = [0.0; 7];
                tau[i] = 1.0;
                sim.step(&tau, Vector3::zeros(), Vector3::zeros(), Vector3::zeros());
                let inertia = dt / sim.dq()[i];
                let bound = (2.0 * dt * bq[(i, i)] + dt * dt * kq[(i, i)]) / 4.0;
                inertia / bound
            })
            .collect()
    };
    let m_with = margin(&with);
    let m_without = margin(&without);
    eprintln!("inertia / bound with armature {m_with:.2?}, without {m_without:.2?}");
    assert!(m_with.iter().all(|&m| m > 1.0), "{m_with:?}");
    assert!(m_without.iter().any(|&m| m < 1.0), "{m_without:?}");
    // The same guided scenario, stable with armature, unstable without.
    let run = |model: RobotModel| {
        let mut h = Harness::with_model(model, gains);
        h.attach(&straight_guide(3), 1);
        h.send(Command::SetMode(Mode::Guided));
        h.push([5.0, 0.0, 0.0, 0.3, 0.0, 0.0]);
        let s = h.run(2000);
        s.dq.iter().fold(0.0f64, |m, v| m.max(v.abs())) + s.fault_count as f64
    };
    let stable = run(with);
    let unstable = run(without);
    eprintln!("max |q̇| after 2 s: with armature {stable:.3e}, without {unstable:.3e}");
    assert!(stable < 0.01, "{stable}");
    assert!(unstable > 1.0 || unstable.is_nan(), "{unstable}");
}

#[test]
fn same_scenario_twice_is_bit_identical() {
    let scenario = || {
        let mut h = Harness::new();
        h.attach(&curved_guide(), 1);
        h.send(Command::SetMode(Mode::Guided));
        h.run(100);
        random_pushes(&mut h, 2, 11);
        h.send(Command::SetMode(Mode::Soft));
        h.hand(tool_p(&h.snap()) + Vector3::new(0.02, 0.0, 0.01), None);
        let s = h.run(500);
        let (q, dq) = h.worker.sessions()[0].state();
        (s, q, dq)
    };
    let (a, qa, dqa) = scenario();
    let (b, qb, dqb) = scenario();
    for i in 0..6 {
        assert_eq!(qa[i].to_bits(), qb[i].to_bits());
        assert_eq!(dqa[i].to_bits(), dqb[i].to_bits());
    }
    assert_eq!(a.world_from_tcp, b.world_from_tcp);
    assert_eq!(a.force, b.force);
    assert_eq!(a.vm, b.vm);
}
