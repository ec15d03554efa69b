//! Criterion: one control tick (commands + kinematics + controller + Rapier step +
//! publication) and its parts in `guided` mode, on the default UR5e-class arm and on
//! example-robot-data's Panda (7 joints) and UR10 when fetched.

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Vector3, Vector6};
use std::hint::black_box;
use std::sync::Arc;
use vguide_server::control::{ActiveGuide, GuideController, JointState, joint_torques};
use vguide_server::robot::catalogue::{RobotSpec, Robots};
use vguide_server::robot::urdf::MissingMeshes;
use vguide_server::robot::{
    GRAVITY_M_PER_S2, JointArray, JointVector, Kinematics, RobotModel, UR5E_HOME_Q,
};
use vguide_server::rt::{Command, ManualClock, SessionCore, SessionShared, Worker};
use vguide_server::scenario::home_arc_guide;
use vguide_server::sim::Sim;
use vguide_shared::XSpline;
use vguide_shared::protocol::{Gains, GuideRef, Mode};

fn guide(model: &RobotModel, q: &JointArray) -> Arc<ActiveGuide> {
    Arc::new(ActiveGuide {
        guide: GuideRef { id: 1, version: 1 },
        spline: XSpline::new(&home_arc_guide(model, q)).unwrap(),
    })
}

/// The robots timed: the built-in UR5e (ids without a suffix, as before), and
/// example-robot-data's Panda and UR10 when `cargo xtask robot-data` has fetched them (ids
/// `…/panda`, `…/ur10`). For each, the armature and home are written to
/// `target/robot-data/bench-NAME.json` so `mujoco_step.py --robot NAME --bench-json FILE`
/// times MuJoCo on the same model and configuration.
fn robots() -> Vec<(String, Arc<RobotModel>, JointArray)> {
    let mut out = vec![(
        "ur5e".to_string(),
        Arc::new(RobotModel::ur5e()),
        UR5E_HOME_Q,
    )];
    let root = vguide_server::robot::example_robot_data_root();
    let specs = [
        ("panda", "robots/panda_description/urdf/panda.urdf"),
        ("ur10", "robots/ur_description/urdf/ur10_robot.urdf"),
    ];
    for (name, rel) in specs {
        let path = root.join(rel);
        if !path.is_file() {
            eprintln!(
                "{} not found: run `cargo xtask robot-data` to time {name}",
                path.display()
            );
            continue;
        }
        let spec: RobotSpec = format!("{name}={}", path.display()).parse().unwrap();
        let cat = Robots::load(&[spec], &[], &[], MissingMeshes::Primitive).unwrap();
        let r = cat.get(name).unwrap();
        out.push((name.to_string(), r.model.clone(), r.home_q));
    }
    let dir = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../target/robot-data");
    for (name, model, home) in &out {
        write_bench_json(&dir.join(format!("bench-{name}.json")), model, home);
    }
    out
}

/// What `mujoco_step.py --bench-json` needs to simulate the same model from the same state.
fn write_bench_json(path: &std::path::Path, model: &RobotModel, home: &JointArray) {
    let per_joint =
        |f: fn(&vguide_server::robot::Joint) -> f64| model.joints.iter().map(f).collect::<Vec<_>>();
    let json = format!(
        "{{\"armature\": {:?}, \"friction\": {:?}, \"damping\": {:?}, \"q0\": {:?}}}",
        per_joint(|j| j.armature_kg_m2),
        per_joint(|j| j.friction_n_m),
        per_joint(|j| j.damping_n_m_s_per_rad),
        &home[..model.dof()]
    );
    let written =
        std::fs::create_dir_all(path.parent().unwrap()).and_then(|_| std::fs::write(path, json));
    if let Err(e) = written {
        eprintln!("cannot write {}: {e}", path.display());
    }
}

fn bench(c: &mut Criterion) {
    for (name, model, home) in robots() {
        let id = |what: &str| {
            if name == "ur5e" {
                format!("tick/{what}")
            } else {
                format!("tick/{what}/{name}")
            }
        };
        bench_robot(c, &id, &model, home);
    }
}

fn bench_robot(
    c: &mut Criterion,
    id: &dyn Fn(&str) -> String,
    model: &Arc<RobotModel>,
    home: JointArray,
) {
    let shared = SessionShared::new();
    let mut worker = Worker::new(ManualClock::default(), 1);
    worker.push(Box::new(SessionCore::new(
        model.clone(),
        Gains::default(),
        home,
        shared.clone(),
    )));
    shared
        .send(Command::SetGuide(Some(guide(model, &home))))
        .unwrap();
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
    c.bench_function(&id("full"), |b| b.iter(|| worker.run_period()));

    let mut kin = Kinematics::default();
    let mut ctrl = GuideController::new(Gains::default());
    model.forward(&home, &GRAVITY_M_PER_S2, &mut kin);
    ctrl.set_guide(Some(guide(model, &home)), &kin.world_from_tcp);
    ctrl.set_mode(Mode::Guided);
    let mut dq = [0.05, -0.02, 0.03, 0.01, 0.0, 0.02, 0.01];
    dq[model.dof()..].fill(0.0);
    c.bench_function(&id("kinematics"), |b| {
        b.iter(|| model.forward(black_box(&home), &GRAVITY_M_PER_S2, &mut kin))
    });
    c.bench_function(&id("controller"), |b| {
        b.iter(|| {
            let twist = kin.jacobian * JointVector::from(dq);
            let out = ctrl
                .update(black_box(&kin.world_from_tcp), &twist, 1e-3)
                .unwrap();
            black_box(joint_torques(
                model,
                &kin,
                &JointState {
                    q: &home,
                    dq: &dq,
                    q_rest: &home,
                },
                &out.wrench,
                &ctrl.gains,
                Some(&out.wrench),
            ))
        })
    });
    let mut sim = Sim::new(model, 1e-3, GRAVITY_M_PER_S2);
    sim.set_state(&home, &dq);
    let tau: JointArray = kin.gravity_torque.into();
    c.bench_function(&id("rapier_step"), |b| {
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
