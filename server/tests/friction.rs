//! Issue 11 items 1 and 9 (docs/architecture.md §4 "Joint friction", "Engaging far from a
//! guide"): a released arm comes to rest like a real one in gravity compensation, friction
//! does not change the guided feel, and a guided mode entered far from the guide brings the tool
//! there gently.

mod common;

use common::*;
use nalgebra::{UnitQuaternion, Vector3};
use vguide_server::control::{APPROACH_MAX_FORCE_N, APPROACH_MAX_TORQUE_N_M};
use vguide_server::robot::RobotModel;
use vguide_server::rt::{Command, Snapshot};
use vguide_shared::protocol::{Gains, Mode};
use vguide_shared::{GuideSpec, KeyPoint};

fn frictionless() -> RobotModel {
    frictionless_ur5e()
}

fn joint_speed(s: &Snapshot) -> f64 {
    s.dq.iter().fold(0.0f64, |m, v| m.max(v.abs()))
}

/// What the new user did: drag the tool in `free` at ~0.3 m/s with the wrist turning, let go.
/// Returns the time after release until every joint is below 1 mrad/s for good (None if it
/// never is within 3 s), and how far the tool drifted in the 3 s after release.
fn drag_and_release(model: RobotModel) -> (Option<f64>, f64) {
    let mut h = Harness::with_model(model, Gains::default());
    let p0 = tool_p(&h.run(10));
    let q0 = h.snap().world_from_tcp.rotation;
    h.run_with(500, |k, _, h| {
        if k % 10 == 0 {
            let t = k as f64 * 1e-3;
            let turn = UnitQuaternion::from_scaled_axis(Vector3::new(0.0, 0.0, 1.2 * t));
            let q = (turn * q0).into_inner();
            h.hand(
                p0 + Vector3::new(0.0, 0.3 * t, 0.1 * t),
                Some([q.w, q.i, q.j, q.k]),
            );
        }
    });
    h.release();
    let at_release = tool_p(&h.snap());
    let mut last_moving = 0usize;
    let s = h.run_with(3000, |k, s, _| {
        if joint_speed(s) > 1e-3 {
            last_moving = k;
        }
    });
    let drift = (tool_p(&s) - at_release).norm();
    let rest = (last_moving < 2999).then_some(last_moving as f64 * 1e-3);
    (rest, drift)
}

#[test]
fn a_released_arm_comes_to_rest_within_a_second() {
    let (rest, drift) = drag_and_release(RobotModel::ur5e());
    let rest = rest.expect("the arm was still moving 3 s after release");
    println!("released after a drag: at rest after {rest:.3} s, drift {drift:.4} m");
    assert!(rest <= 1.0, "came to rest after {rest} s");
    assert!(drift < 0.1, "drifted {drift} m after release");
}

#[test]
fn without_friction_the_released_arm_keeps_moving() {
    // The reproduction: the frictionless pendulum the new user saw.
    let (rest, drift) = drag_and_release(frictionless());
    println!("frictionless: rest {rest:?}, drift {drift:.3} m");
    assert!(
        rest.is_none(),
        "a frictionless arm settled after {rest:?} s"
    );
}

#[test]
fn the_urdf_friction_is_used_and_defaults_scale_with_effort() {
    let urdf = vguide_server::robot::UR5E_URDF.replacen(
        r#"<dynamics damping="0.0" friction="0.0"/>"#,
        r#"<dynamics damping="1.5" friction="4.0"/>"#,
        1,
    );
    let m = RobotModel::from_urdf(&urdf, "tool0", [0.0, 0.0, 0.1]).unwrap();
    assert_eq!(m.joints[0].friction_n_m, 4.0);
    assert_eq!(m.joints[0].damping_n_m_s_per_rad, 1.5);
    let d = RobotModel::ur5e();
    for j in &d.joints {
        let (c, v) = vguide_server::robot::default_friction(j.effort_n_m);
        assert!(c > 0.0 && v > 0.0);
        assert_eq!(
            (j.friction_n_m, j.damping_n_m_s_per_rad),
            (c, v),
            "{}",
            j.name
        );
    }
    assert!(d.joints[0].friction_n_m > 4.0 * d.joints[5].friction_n_m);
}

/// The hand walks along the straight guide at 0.1 m/s for 1.2 s, 1 cm to the side.
/// Returns (distance travelled along the guide, mean |F_hand| while walking).
fn guided_pull(model: RobotModel) -> (f64, f64) {
    let mut h = Harness::with_model(model, Gains::default());
    h.attach(&straight_guide(3), 1);
    h.send(Command::SetMode(Mode::Guided));
    let p0 = tool_p(&h.run(300));
    let (mut sum, mut n) = (0.0, 0);
    let s = h.run_with(1200, |k, s, h| {
        if k % 10 == 0 {
            h.hand(p0 + Vector3::new(0.01, 0.1 * k as f64 * 1e-3, 0.0), None);
        }
        if k > 100 {
            let f = s.operator_wrench;
            sum += (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt();
            n += 1;
        }
    });
    ((tool_p(&s) - p0).y, sum / n as f64)
}

#[test]
fn friction_changes_the_guided_feel_by_less_than_five_percent() {
    let (d_f, f_f) = guided_pull(RobotModel::ur5e());
    let (d_0, f_0) = guided_pull(frictionless());
    let dd = (d_f / d_0 - 1.0).abs();
    let df = (f_f / f_0 - 1.0).abs();
    println!(
        "guided pull: travelled {d_f:.4} m vs {d_0:.4} m ({:.2} %), \
         mean hand force {f_f:.2} N vs {f_0:.2} N ({:.2} %)",
        100.0 * dd,
        100.0 * df
    );
    assert!(dd <= 0.05, "travel differs by {:.1} %", 100.0 * dd);
    assert!(df <= 0.05, "hand force differs by {:.1} %", 100.0 * df);
}

/// A straight guide along y, `offset` away from the home TCP, orientation `rot` · home.
fn offset_guide(offset: Vector3<f64>, rot: UnitQuaternion<f64>) -> GuideSpec {
    let t = home_tool();
    let q = rot * t.rotation;
    let p0 = t.translation.vector + offset;
    GuideSpec::new(
        (0..3)
            .map(|i| {
                KeyPoint::new(
                    p0 + Vector3::new(0.0, -0.1 + 0.1 * i as f64, 0.0),
                    *q.quaternion(),
                )
            })
            .collect(),
    )
}

/// What engaging a guided mode did.
struct Engagement {
    /// Peak |f| N and |τ| N·m while approaching.
    approach_peak: (f64, f64),
    /// Peak |f| N and |τ| N·m over the whole run (approach, handover, holding).
    peak: (f64, f64),
    /// Peak tool speed, m/s.
    speed: f64,
    /// Largest tick-to-tick change of |f| after the approach, N.
    jump: f64,
    /// The tick at which the snapshot first showed no approach.
    done: Option<usize>,
    last: Snapshot,
}

impl std::fmt::Debug for Engagement {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "approach peak {:.1} N {:.2} N·m, overall peak {:.1} N {:.2} N·m, {:.3} m/s, \
             done after {:?} ticks, largest force step after {:.2} N",
            self.approach_peak.0,
            self.approach_peak.1,
            self.peak.0,
            self.peak.1,
            self.speed,
            self.done,
            self.jump
        )
    }
}

/// Switches to `mode` with the guide `spec` attached and records `ticks` ticks.
fn engage(spec: &GuideSpec, mode: Mode, ticks: usize) -> Engagement {
    let mut h = Harness::new();
    h.attach(spec, 1);
    h.run(5);
    h.send(Command::SetMode(mode));
    let mut e = Engagement {
        approach_peak: (0.0, 0.0),
        peak: (0.0, 0.0),
        speed: 0.0,
        jump: 0.0,
        done: None,
        last: h.snap(),
    };
    let mut prev: Option<Vector3<f64>> = None;
    e.last = h.run_with(ticks, |k, s, _| {
        let f = Vector3::new(s.force[0], s.force[1], s.force[2]);
        let t = Vector3::new(s.force[3], s.force[4], s.force[5]).norm();
        e.peak = (e.peak.0.max(f.norm()), e.peak.1.max(t));
        if s.approaching {
            e.approach_peak = (e.approach_peak.0.max(f.norm()), e.approach_peak.1.max(t));
        }
        let v = Vector3::new(s.tool_twist[0], s.tool_twist[1], s.tool_twist[2]).norm();
        e.speed = e.speed.max(v);
        if k > 1 && !s.approaching && e.done.is_none() {
            e.done = Some(k);
        }
        if let (Some(_), Some(p)) = (e.done, prev) {
            e.jump = e.jump.max((f - p).norm());
        }
        prev = Some(f);
    });
    e
}

#[test]
fn engaging_far_from_the_guide_approaches_gently() {
    // The guide 40 cm below and 20 cm in front of the tool (the new user's was ~80 cm off; the
    // UR5e cannot reach as far from home in every direction).
    let spec = offset_guide(Vector3::new(0.2, 0.0, -0.4), UnitQuaternion::identity());
    let e = engage(&spec, Mode::Guided, 8000);
    let off = lateral_distance(&e.last);
    println!("approach over 0.45 m: {e:?}, final distance {off:.4} m");
    let (f, t) = e.approach_peak;
    assert!(
        f <= APPROACH_MAX_FORCE_N + 1e-9,
        "peak approach force {f} N"
    );
    assert!(
        t <= APPROACH_MAX_TORQUE_N_M + 1e-9,
        "peak approach torque {t} N·m"
    );
    // The handover to Eq. (4) is blended: nothing much above the caps after it either.
    assert!(
        e.peak.0 <= 1.25 * APPROACH_MAX_FORCE_N,
        "peak force {} N",
        e.peak.0
    );
    assert!(
        e.peak.1 <= 1.25 * APPROACH_MAX_TORQUE_N_M,
        "peak torque {} N·m",
        e.peak.1
    );
    assert!(e.speed < 0.3, "approached at {} m/s", e.speed);
    let done = e.done.expect("still approaching after 8 s");
    assert!(
        done > 500,
        "the approach ended after {done} ticks, far from the guide"
    );
    assert!(off < 2e-3, "{off} m off the guide");
    assert!(
        e.jump < 10.0,
        "the force jumped {} N after the approach",
        e.jump
    );
}

#[test]
fn engaging_with_the_orientation_far_off_turns_the_tool_gently() {
    let spec = offset_guide(
        Vector3::new(0.0, 0.0, 0.0),
        UnitQuaternion::from_scaled_axis(Vector3::new(0.0, 0.0, 1.2)),
    );
    let e = engage(&spec, Mode::Guided, 8000);
    let err = e.last.vm.map(|vm| {
        let q = UnitQuaternion::from_quaternion(vm.orientation);
        (q.inverse() * e.last.world_from_tcp.rotation).angle()
    });
    println!("approach over 1.2 rad: {e:?}, error {err:?}");
    let t = e.approach_peak.1;
    assert!(
        t <= APPROACH_MAX_TORQUE_N_M + 1e-9,
        "peak approach torque {t} N·m"
    );
    assert!(
        e.peak.1 <= 1.25 * APPROACH_MAX_TORQUE_N_M,
        "peak torque {} N·m",
        e.peak.1
    );
    assert!(e.done.is_some(), "still approaching after 8 s");
    assert!(err.unwrap() < 0.01, "{err:?} rad off the guide");
}

#[test]
fn engaging_near_the_guide_is_unchanged() {
    // On the guide already: no approach, the usual 0.2 s ramp.
    let e = engage(&straight_guide(3), Mode::Guided, 500);
    assert_eq!(e.done, Some(2), "an approach started on the guide");
    assert!(e.peak.0 < 5.0, "{} N on the guide", e.peak.0);
}

/// A 20 cm drag along y over 4 s with the hand holding the orientation of the press (as the
/// viewer's hand does). Returns (tool rotation at the end rad, distance off the line m).
fn drag_line(model: RobotModel) -> (f64, f64) {
    let mut h = Harness::with_model(model, Gains::default());
    let start = h.run(10).world_from_tcp;
    let p0 = start.translation.vector;
    let q = start.rotation.into_inner();
    let grasp = Some([q.w, q.i, q.j, q.k]);
    h.hand(p0, grasp);
    h.run(500);
    let mut off = 0.0f64;
    let s = h.run_with(4000, |k, s, h| {
        if k % 20 == 0 {
            h.hand(p0 + Vector3::new(0.0, 0.2 * k as f64 / 4000.0, 0.0), grasp);
        }
        let d = tool_p(s) - p0;
        off = off.max((d.x * d.x + d.z * d.z).sqrt());
    });
    (
        (start.rotation.inverse() * s.world_from_tcp.rotation).angle(),
        off,
    )
}

#[test]
fn a_dragged_tool_follows_the_hand_with_friction_as_without() {
    let (turn_f, off_f) = drag_line(RobotModel::ur5e());
    let (turn_0, off_0) = drag_line(frictionless());
    println!(
        "20 cm drag: turned {turn_f:.4} rad, {off_f:.4} m off the line \
         (frictionless {turn_0:.4} rad, {off_0:.4} m)"
    );
    assert!(turn_f < 0.05, "the tool turned {turn_f} rad");
    assert!(off_f < 2e-3, "the tool left the line by {off_f} m");
}
