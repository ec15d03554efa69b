//! The 1 kHz path does not allocate: a counting global allocator (per thread) around the
//! controller's own work, and around whole ticks compared with Rapier's `step` alone.
#![allow(unsafe_code)]

use nalgebra::Vector3;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::Arc;
use vguide_server::control::{
    ActiveGuide, GuideController, HandModel, JointState, OperatorAction, joint_torques,
};
use vguide_server::robot::{
    GRAVITY_M_PER_S2, JointArray, JointVector, Kinematics, MAX_DOF, RobotModel, UR5E_HOME_Q,
};
use vguide_server::rt::{Command, ManualClock, SessionCore, SessionShared, Worker};
use vguide_server::sim::Sim;
use vguide_shared::protocol::{Gains, GuideRef, HandPose, Mode};
use vguide_shared::{GuideSpec, KeyPoint, XSpline};

struct Counting;

thread_local! {
    static ALLOCS: Cell<u64> = const { Cell::new(0) };
}

// SAFETY: forwards to the system allocator; only counts calls on the current thread.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCS.with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCS.with(|c| c.set(c.get() + 1));
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocs() -> u64 {
    ALLOCS.with(Cell::get)
}

fn guide(model: &RobotModel) -> Arc<ActiveGuide> {
    let mut kin = Kinematics::default();
    model.forward(&UR5E_HOME_Q, &GRAVITY_M_PER_S2, &mut kin);
    let t = kin.world_from_tcp;
    let kps = (0..5)
        .map(|i| {
            let p = t.translation.vector + Vector3::new(0.02 * i as f64, 0.05 * i as f64, 0.0);
            KeyPoint::new(p, *t.rotation.quaternion())
        })
        .collect();
    Arc::new(ActiveGuide {
        guide: GuideRef { id: 1, version: 1 },
        spline: XSpline::new(&GuideSpec::new(kps)).unwrap(),
    })
}

#[test]
fn controller_kinematics_and_operator_do_not_allocate() {
    let model = RobotModel::ur5e();
    let mut kin = Kinematics::default();
    let mut ctrl = GuideController::new(Gains::default());
    model.forward(&UR5E_HOME_Q, &GRAVITY_M_PER_S2, &mut kin);
    ctrl.set_guide(Some(guide(&model)), &kin.world_from_tcp);
    let hand = HandModel::default();
    let op = OperatorAction::Hand(HandPose {
        position: [0.5, 0.2, 0.3],
        orientation: Some([0.0, 1.0, 0.0, 0.0]),
    });
    for mode in [
        Mode::Free,
        Mode::Guided,
        Mode::GuidedTranslation,
        Mode::Soft,
    ] {
        ctrl.set_mode(mode);
        let before = allocs();
        let mut q = UR5E_HOME_Q;
        for k in 0..1000 {
            q[0] = UR5E_HOME_Q[0] + 1e-4 * k as f64;
            model.forward(&q, &GRAVITY_M_PER_S2, &mut kin);
            let twist = kin.jacobian * JointVector::from([0.01; MAX_DOF]);
            let w = op.wrench(&hand, &kin.world_from_tcp, &twist);
            let out = ctrl.update(&kin.world_from_tcp, &twist, 1e-3).unwrap();
            let tau = joint_torques(
                &model,
                &kin,
                &JointState {
                    q: &q,
                    dq: &[0.01; MAX_DOF],
                    q_rest: &UR5E_HOME_Q,
                },
                &(out.wrench + w * 0.0),
                &ctrl.gains,
                Some(&w),
            );
            std::hint::black_box(tau);
        }
        assert_eq!(allocs() - before, 0, "{mode:?}: the controller allocated");
    }
}

/// A whole tick allocates exactly what Rapier's `step` allocates by itself, i.e. nothing of
/// vguide's own (command draining, kinematics, controller, publication, statistics).
#[test]
fn a_tick_allocates_only_inside_rapier() {
    let model = Arc::new(RobotModel::ur5e());
    let shared = SessionShared::new();
    let core = SessionCore::new(model.clone(), Gains::default(), UR5E_HOME_Q, shared.clone());
    let mut worker = Worker::new(ManualClock::default(), 1);
    worker.push(Box::new(core));
    shared.send(Command::SetGuide(Some(guide(&model)))).unwrap();
    shared.send(Command::SetMode(Mode::Guided)).unwrap();
    for _ in 0..200 {
        worker.run_period();
    }
    // Commands in flight every tick (mode toggles), at rest.
    let before = allocs();
    for k in 0..1000 {
        if k % 100 == 0 {
            let _ = shared.send(Command::SetMode(if k % 200 == 0 {
                Mode::Soft
            } else {
                Mode::Guided
            }));
        }
        worker.run_period();
    }
    let per_tick = (allocs() - before) as f64 / 1000.0;
    // Rapier alone, same robot at rest.
    let mut sim = Sim::new(&model, 1e-3, GRAVITY_M_PER_S2);
    let mut kin = Kinematics::default();
    sim.set_state(&UR5E_HOME_Q, &[0.0; MAX_DOF]);
    model.forward(&UR5E_HOME_Q, &GRAVITY_M_PER_S2, &mut kin);
    let tau: JointArray = kin.gravity_torque.into();
    for _ in 0..200 {
        sim.step(&tau, Vector3::zeros(), Vector3::zeros(), Vector3::zeros());
    }
    let before = allocs();
    for _ in 0..1000 {
        sim.step(&tau, Vector3::zeros(), Vector3::zeros(), Vector3::zeros());
    }
    let rapier_per_step = (allocs() - before) as f64 / 1000.0;
    eprintln!("allocations per tick: {per_tick}, of which Rapier's step alone: {rapier_per_step}");
    assert_eq!(per_tick, rapier_per_step);
}
