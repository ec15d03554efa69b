//! The manual-clock harness the controller test suites share: one session core on a worker,
//! stepped tick by tick (no sleeps, deterministic).
#![allow(dead_code)]

use nalgebra::{Isometry3, UnitQuaternion, Vector3, Vector6};
use std::sync::Arc;
use vguide_server::control::{ActiveGuide, OperatorAction};
use vguide_server::robot::{JointArray, RobotModel, UR5E_HOME_Q};
use vguide_server::rt::{Command, ManualClock, SessionCore, SessionShared, Snapshot, Worker};
use vguide_shared::protocol::{Gains, GuideRef, HandPose};
use vguide_shared::{GuideSpec, KeyPoint, XSpline};

pub struct Harness {
    pub worker: Worker<ManualClock>,
    pub shared: Arc<SessionShared>,
}

impl Harness {
    pub fn new() -> Self {
        Self::with_model(RobotModel::ur5e(), Gains::default())
    }

    /// The default arm without joint friction: for tests of the controller's law itself,
    /// which static friction would blur by a fraction of a millimetre.
    pub fn frictionless() -> Self {
        Self::with_model(frictionless_ur5e(), Gains::default())
    }

    pub fn with_model(model: RobotModel, gains: Gains) -> Self {
        Self::with_model_at(model, gains, UR5E_HOME_Q)
    }

    /// Any robot, at rest in `q0`.
    pub fn with_model_at(model: RobotModel, gains: Gains, q0: JointArray) -> Self {
        let shared = SessionShared::new();
        let core = SessionCore::new(Arc::new(model), gains, q0, shared.clone());
        let mut worker = Worker::new(ManualClock::default(), 1);
        worker.push(Box::new(core));
        Self { worker, shared }
    }

    pub fn send(&self, c: Command) {
        self.shared.send(c).expect("queue has room");
    }

    pub fn run(&mut self, ticks: usize) -> Snapshot {
        for _ in 0..ticks {
            self.worker.run_period();
        }
        self.snap()
    }

    /// Runs `ticks`, calling `f` before each tick with the current snapshot.
    pub fn run_with(
        &mut self,
        ticks: usize,
        mut f: impl FnMut(usize, &Snapshot, &Self),
    ) -> Snapshot {
        for k in 0..ticks {
            let s = self.snap();
            f(k, &s, self);
            self.worker.run_period();
        }
        self.snap()
    }

    pub fn snap(&self) -> Snapshot {
        *self.worker.sessions()[0].last()
    }

    pub fn push(&self, w: [f64; 6]) {
        self.send(Command::SetOperator(OperatorAction::Wrench(Vector6::from(
            w,
        ))));
    }

    pub fn release(&self) {
        self.send(Command::SetOperator(OperatorAction::Released));
    }

    pub fn hand(&self, p: Vector3<f64>, q: Option<[f64; 4]>) {
        self.send(Command::SetOperator(OperatorAction::Hand(HandPose {
            position: p.into(),
            orientation: q,
        })));
    }

    pub fn attach(&self, spec: &GuideSpec, version: u32) -> Arc<ActiveGuide> {
        let g = Arc::new(ActiveGuide {
            guide: GuideRef { id: 1, version },
            spline: XSpline::new(spec).unwrap(),
        });
        self.send(Command::SetGuide(Some(g.clone())));
        g
    }
}

pub fn tool_p(s: &Snapshot) -> Vector3<f64> {
    s.world_from_tcp.translation.vector
}

pub fn home_tool() -> Isometry3<f64> {
    let h = Harness::new();
    h.snap().world_from_tcp
}

/// Straight guide along world y through the home TCP, home orientation, `n` key points.
pub fn straight_guide(n: usize) -> GuideSpec {
    let t = home_tool();
    let q = *t.rotation.quaternion();
    let p0 = t.translation.vector;
    GuideSpec::new(
        (0..n)
            .map(|i| {
                let y = -0.15 + 0.3 * i as f64 / (n - 1) as f64;
                KeyPoint::new(p0 + Vector3::new(0.0, y, 0.0), q)
            })
            .collect(),
    )
}

/// A curved 6D guide starting at the home TCP: an arc in the horizontal plane, the tool
/// tilting up to ~0.5 rad and turning about the vertical.
pub fn curved_guide() -> GuideSpec {
    let t = home_tool();
    let p0 = t.translation.vector;
    let q0 = t.rotation;
    GuideSpec::new(
        (0..7)
            .map(|i| {
                let a = i as f64 * 0.12;
                let p = p0 + Vector3::new(0.12 * (1.0 - a.cos()), 0.2 * a.sin(), 0.02 * a);
                let r = UnitQuaternion::from_scaled_axis(Vector3::new(0.0, 0.0, 0.6 * a))
                    * UnitQuaternion::from_scaled_axis(Vector3::new(0.5 * a, 0.0, 0.0))
                    * q0;
                KeyPoint::new(p, *r.quaternion())
            })
            .collect(),
    )
}

pub fn lateral_distance(s: &Snapshot) -> f64 {
    let vm = s.vm.expect("guided");
    (tool_p(s) - vm.position).norm()
}

/// The default UR5e with its joint friction removed.
pub fn frictionless_ur5e() -> RobotModel {
    let mut m = RobotModel::ur5e();
    for j in &mut m.joints {
        j.friction_n_m = 0.0;
        j.damping_n_m_s_per_rad = 0.0;
    }
    m
}
