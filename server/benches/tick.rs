//! Criterion: one control tick (commands + kinematics + controller + Rapier step +
//! publication) and its parts, on the default UR5e-class arm in `guided` mode.

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Vector3, Vector6};
use std::hint::black_box;
use std::sync::Arc;
use vguide_server::control::{ActiveGuide, GuideController, JointState, joint_torques};
use vguide_server::robot::{
    GRAVITY_M_PER_S2, JointArray, JointVector, Kinematics, RobotModel, UR5E_HOME_Q,
};
use vguide_server::rt::{Command, ManualClock, SessionCore, SessionShared, Worker};
use vguide_server::scenario::home_arc_guide;
use vguide_server::sim::Sim;
use vguide_shared::XSpline;
use vguide_shared::protocol::{Gains, GuideRef, Mode};

fn guide(model: &RobotModel) -> Arc<ActiveGuide> {
    Arc::new(ActiveGuide {
        guide: GuideRef { id: 1, version: 1 },
        spline: XSpline::new(&home_arc_guide(model)).unwrap(),
    })
}

fn bench(c: &mut Criterion) {
    let model = Arc::new(RobotModel::ur5e());
    let shared = SessionShared::new();
    let mut worker = Worker::new(ManualClock::default(), 1);
    worker.push(Box::new(SessionCore::new(
        model.clone(),
        Gains::default(),
        UR5E_HOME_Q,
        shared.clone(),
    )));
    shared.send(Command::SetGuide(Some(guide(&model)))).unwrap();
    shared.send(Command::SetMode(Mode::Guided)).unwrap();
    shared
        .send(Command::SetOperator(
            vguide_server::control::OperatorAction::Wrench(Vector6::new(
                2.0, 1.0, 0.0, 0.0, 0.0, 0.0,
            )),
        ))
        .unwrap();
    for _ in 0..100 {
        worker.run_period();
    }
    c.bench_function("tick/full", |b| b.iter(|| worker.run_period()));

    let mut kin = Kinematics::default();
    let mut ctrl = GuideController::new(Gains::default());
    model.forward(&UR5E_HOME_Q, &GRAVITY_M_PER_S2, &mut kin);
    ctrl.set_guide(Some(guide(&model)), &kin.world_from_tcp);
    ctrl.set_mode(Mode::Guided);
    let dq = [0.05, -0.02, 0.03, 0.01, 0.0, 0.02, 0.0];
    c.bench_function("tick/kinematics", |b| {
        b.iter(|| model.forward(black_box(&UR5E_HOME_Q), &GRAVITY_M_PER_S2, &mut kin))
    });
    c.bench_function("tick/controller", |b| {
        b.iter(|| {
            let twist = kin.jacobian * JointVector::from(dq);
            let out = ctrl
                .update(black_box(&kin.world_from_tcp), &twist, 1e-3)
                .unwrap();
            black_box(joint_torques(
                &model,
                &kin,
                &JointState {
                    q: &UR5E_HOME_Q,
                    dq: &dq,
                    q_rest: &UR5E_HOME_Q,
                },
                &out.wrench,
                &ctrl.gains,
                Some(&out.wrench),
            ))
        })
    });
    let mut sim = Sim::new(&model, 1e-3, GRAVITY_M_PER_S2);
    sim.set_state(&UR5E_HOME_Q, &dq);
    let tau: JointArray = kin.gravity_torque.into();
    c.bench_function("tick/rapier_step", |b| {
        b.iter(|| {
            sim.step(
                black_box(&tau),
                Vector3::zeros(),
                Vector3::zeros(),
                Vector3::zeros(),
            )
        })
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .warm_up_time(std::time::Duration::from_millis(500))
        .measurement_time(std::time::Duration::from_secs(2));
    targets = bench
}
criterion_main!(benches);
