//! Feel tests with the real controller and physics: a guide must never trap the operator.
//!
//! Where a guide's parameterization is stationary (dp/dt = 0 and ω = 0, e.g. at an end whose
//! Akima end rule gives a zero derivative), a zero J_s made the virtual mechanism's driving
//! term J_sᵀ(K(X − X_vm) + BẊ) vanish: s_vm stayed put and the tool was held against a
//! saturated guide force however hard the hand pulled. These tests pull a simulated hand along
//! such guides and require the virtual mechanism to follow (manual clock, deterministic).

use nalgebra::{Quaternion, Vector3};
use std::sync::Arc;
use vguide_server::control::{ActiveGuide, OperatorAction};
use vguide_server::robot::{RobotModel, UR5E_HOME_Q};
use vguide_server::rt::{Command, ManualClock, SessionCore, SessionShared, Snapshot, Worker};
use vguide_shared::protocol::{Gains, GuideRef, HandPose, Mode};
use vguide_shared::{GuideSpec, KeyPoint, Parameterization, XSpline};

struct Harness {
    worker: Worker<ManualClock>,
    shared: Arc<SessionShared>,
}

impl Harness {
    fn new() -> Self {
        let shared = SessionShared::new();
        let core = SessionCore::new(
            Arc::new(RobotModel::ur5e()),
            Gains::default(),
            UR5E_HOME_Q,
            shared.clone(),
        );
        let mut worker = Worker::new(ManualClock::default(), 1);
        worker.push(Box::new(core));
        Self { worker, shared }
    }

    fn send(&self, c: Command) {
        self.shared.send(c).expect("queue has room");
    }

    fn run(&mut self, ticks: usize) -> Snapshot {
        for _ in 0..ticks {
            self.worker.run_period();
        }
        self.snap()
    }

    fn snap(&self) -> Snapshot {
        *self.worker.sessions()[0].last()
    }

    fn hand(&self, p: Vector3<f64>) {
        self.send(Command::SetOperator(OperatorAction::Hand(HandPose {
            position: p.into(),
            // The guide's orientation, held as a person holds the tool (the viewer's hand
            // keeps the orientation of the press): a hand that leaves the wrist free lets it
            // spin in `free`, and engaging then first turns it back at the approach's pace.
            orientation: Some([0.0, 1.0, 0.0, 0.0]),
        })));
    }

    fn attach(&self, spec: &GuideSpec) -> Arc<ActiveGuide> {
        let g = Arc::new(ActiveGuide {
            guide: GuideRef { id: 1, version: 1 },
            spline: XSpline::new(spec).unwrap(),
        });
        self.send(Command::SetGuide(Some(g.clone())));
        g
    }
}

/// Collinear key points at x = x0 + dx_i, y = 0.125 m, z = 0.5 m, tool pointing down
/// (orientation [w, x, y, z] = [0, 1, 0, 0]).
fn line_guide(x0: f64, dx: &[f64], parameterization: Parameterization) -> GuideSpec {
    GuideSpec {
        key_points: dx
            .iter()
            .map(|d| {
                KeyPoint::new(
                    Vector3::new(x0 + d, 0.125, 0.5),
                    Quaternion::new(0.0, 1.0, 0.0, 0.0),
                )
            })
            .collect(),
        lever_arm_m: 0.1,
        parameterization,
    }
}

/// The reported guide: exact binary spacings with m₁ = 3m₀, so Akima's end rule
/// m₋₁ = 2m₀ − m₁ gives dp/dt = 0 at t = 0.
const REPORTED_DX: [f64; 6] = [0.0, 0.03125, 0.125, 0.15625, 0.28125, 0.3125];

struct Outcome {
    s_before: f64,
    s_after: f64,
    s_max: f64,
    tool_x: f64,
    guide: Arc<ActiveGuide>,
}

/// The reported scenario: the hand at `hand_from` in `free` for 3000 ticks, `guided` for 1000,
/// then the hand at `hand_to` for 3000 ticks.
fn pull(spec: &GuideSpec, hand_from: Vector3<f64>, hand_to: Vector3<f64>) -> Outcome {
    let mut h = Harness::new();
    let guide = h.attach(spec);
    h.send(Command::SetMode(Mode::Free));
    h.hand(hand_from);
    h.run(3000);
    h.send(Command::SetMode(Mode::Guided));
    let before = h.run(1000);
    h.hand(hand_to);
    let after = h.run(3000);
    assert_eq!(after.fault_count, 0, "faults: {:?}", after.fault_list());
    Outcome {
        s_before: before.vm.expect("guided").s,
        s_after: after.vm.expect("guided").s,
        s_max: guide.spline.s_max(),
        tool_x: after.world_from_tcp.translation.vector.x,
        guide,
    }
}

fn hand(x: f64) -> Vector3<f64> {
    Vector3::new(x, 0.125, 0.5)
}

#[test]
fn reported_guide_carries_the_tool_from_its_stationary_start() {
    for param in [Parameterization::ArcLength, Parameterization::Chord] {
        let spec = line_guide(0.25, &REPORTED_DX, param);
        let o = pull(&spec, hand(0.2), hand(0.55));
        // Held at the stationary start, then carried along ≥ 80 % of the guide.
        assert!(
            o.s_before < 1e-3,
            "{param:?}: s_vm = {} before the pull",
            o.s_before
        );
        assert!(
            o.s_after >= 0.8 * o.s_max,
            "{param:?}: s_vm = {} of {} after the pull (trapped)",
            o.s_after,
            o.s_max
        );
        let x_at_80 = o.guide.spline.pose(0.8 * o.s_max).0.x;
        assert!(
            o.tool_x >= x_at_80 - 1e-3,
            "{param:?}: tool at x = {} m, the guide's 80 % point is at {x_at_80} m",
            o.tool_x
        );
    }
}

#[test]
fn mirrored_guide_lets_the_tool_leave_its_stationary_far_end() {
    // The same key points in reverse order: the stationary end is now s = s_max (at x = 0.25),
    // and pulling towards +x must run s_vm down from s_max.
    let mut dx: Vec<f64> = REPORTED_DX.to_vec();
    dx.reverse();
    let spec = line_guide(0.25, &dx, Parameterization::ArcLength);
    let o = pull(&spec, hand(0.2), hand(0.55));
    assert!(
        o.s_before > o.s_max - 1e-3,
        "s_vm = {} of {} before the pull",
        o.s_before,
        o.s_max
    );
    assert!(
        o.s_after <= 0.2 * o.s_max,
        "s_vm = {} of {} after the pull (trapped at the far end)",
        o.s_after,
        o.s_max
    );
    let x_at_20 = o.guide.spline.pose(0.2 * o.s_max).0.x;
    assert!(
        o.tool_x >= x_at_20 - 1e-3,
        "tool at x = {} m, want ≥ {x_at_20} m",
        o.tool_x
    );
}

#[test]
fn interior_stall_does_not_hold_the_tool() {
    // Steps (3a, 3a, a, 3a, 3a): Akima's knot derivatives around the short segment are both
    // 3a, so dp/du = 3a(1 − 2u)² vanishes (doubly) in its middle, at x = 0.25 + 6.5a. In
    // `chord` the true |dX/ds| goes to zero there like (s − s*)², and a virtual mechanism
    // driven by it only creeps towards s* and never passes it.
    let a = 1.0 / 64.0;
    let dx = [0.0, 3.0 * a, 6.0 * a, 7.0 * a, 10.0 * a, 13.0 * a];
    for param in [Parameterization::Chord, Parameterization::ArcLength] {
        let spec = line_guide(0.25, &dx, param);
        let o = pull(&spec, hand(0.2), hand(0.25 + 13.0 * a - 0.01));
        // s of the stall point (t = 2.5), by bisection on the monotone map.
        let spline = &o.guide.spline;
        let (mut lo, mut hi) = (spline.knot_s()[2], spline.knot_s()[3]);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if spline.t_of_s(mid).0 < 2.5 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let stall_s = lo;
        assert!(
            o.s_before < 1e-3,
            "{param:?}: s_vm = {} before the pull",
            o.s_before
        );
        assert!(
            o.s_after >= 0.8 * o.s_max && o.s_after > stall_s + 0.02,
            "{param:?}: s_vm = {} of {} after the pull (stall at {stall_s})",
            o.s_after,
            o.s_max
        );
        let x_at_80 = spline.pose(0.8 * o.s_max).0.x;
        assert!(
            o.tool_x >= x_at_80 - 1e-3,
            "{param:?}: tool at x = {} m, want ≥ {x_at_80} m",
            o.tool_x
        );
    }
}
