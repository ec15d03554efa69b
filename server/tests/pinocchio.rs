//! Kinematics, gravity and simulated dynamics against Pinocchio fixtures
//! (`tests/fixtures/gen_pinocchio.py`): the default UR5e URDF and example-robot-data's UR5.

use nalgebra::{Matrix6, Quaternion, UnitQuaternion, Vector3, Vector6};
use serde::Deserialize;
use vguide_server::robot::{GRAVITY_M_PER_S2, JointVector, Kinematics, RobotModel, pad};
use vguide_server::sim::Sim;

#[derive(Deserialize)]
struct Fixture {
    tip_frame: String,
    tcp_offset_m: [f64; 3],
    joint_names: Vec<String>,
    armature: [f64; 6],
    samples: Vec<Sample>,
}

#[derive(Deserialize)]
struct Sample {
    q: [f64; 6],
    tau: [f64; 6],
    tcp_position: [f64; 3],
    tcp_orientation_wxyz: [f64; 4],
    joint_origins: [[f64; 3]; 6],
    jacobian: [[f64; 6]; 6],
    gravity_torque: [f64; 6],
    mass_matrix: [[f64; 6]; 6],
}

fn load(name: &str) -> (RobotModel, Fixture) {
    let path = format!(
        "{}/tests/fixtures/pinocchio_{name}.json",
        env!("CARGO_MANIFEST_DIR")
    );
    let fx: Fixture = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let urdf = match name {
        "ur5e" => vguide_server::robot::UR5E_URDF.to_string(),
        _ => std::fs::read_to_string(format!(
            "{}/robots/ur5_example_robot_data.urdf",
            env!("CARGO_MANIFEST_DIR")
        ))
        .unwrap(),
    };
    let mut model = RobotModel::from_urdf(&urdf, &fx.tip_frame, fx.tcp_offset_m).unwrap();
    // Pinocchio's ABA is rigid-body dynamics: the joint friction vguide adds to these URDFs
    // (docs/architecture.md §4) would hold the arm at rest against part of the torques.
    for (j, a) in model.joints.iter_mut().zip(fx.armature) {
        j.friction_n_m = 0.0;
        j.damping_n_m_s_per_rad = 0.0;
        // That URDF has no `<vguide_drive>`: vguide derives an armature (docs/robots.md
        // "Armature"); the fixture's numbers are for the one it records (none).
        if name != "ur5e" {
            j.armature_kg_m2 = a;
        }
    }
    (model, fx)
}

#[test]
fn fk_jacobian_gravity_match_pinocchio() {
    for name in ["ur5e", "ur5_erd"] {
        let (model, fx) = load(name);
        for (j, n) in model.joints.iter().zip(&fx.joint_names) {
            assert_eq!(&j.name, n);
        }
        for (j, a) in model.joints.iter().zip(fx.armature) {
            assert_eq!(j.armature_kg_m2, a);
        }
        let mut kin = Kinematics::default();
        let mut worst = [0.0f64; 4];
        for s in &fx.samples {
            model.forward(&pad(&s.q), &GRAVITY_M_PER_S2, &mut kin);
            let p = kin.world_from_tcp.translation.vector;
            worst[0] = worst[0].max((p - Vector3::from(s.tcp_position)).amax());
            let o = s.tcp_orientation_wxyz;
            let qe = UnitQuaternion::from_quaternion(Quaternion::new(o[0], o[1], o[2], o[3]));
            worst[1] = worst[1].max(kin.world_from_tcp.rotation.angle_to(&qe));
            for (i, jo) in s.joint_origins.iter().enumerate() {
                // Joint frame i = moving frame i (its rotation about the axis keeps the origin).
                let o = kin.world_from_link[i].translation.vector;
                worst[0] = worst[0].max((o - Vector3::from(*jo)).amax());
            }
            let je = Matrix6::from_fn(|r, c| s.jacobian[r][c]);
            worst[2] = worst[2].max((kin.jacobian.fixed_columns::<6>(0) - je).amax());
            worst[3] = worst[3].max(
                (kin.gravity_torque.fixed_rows::<6>(0) - Vector6::from(s.gravity_torque)).amax(),
            );
        }
        eprintln!(
            "{name}: max |Δp| {:.1e} m, |Δθ| {:.1e} rad, |ΔJ| {:.1e}, |Δg| {:.1e} N·m",
            worst[0], worst[1], worst[2], worst[3]
        );
        assert!(worst.iter().all(|&e| e <= 1e-9), "{name}: {worst:?}");
    }
}

/// At rest, one Rapier step gives q̈ = M(q)⁻¹(τ − g(q)) with Pinocchio's M (armature
/// included) and g; the committed fixtures carry both.
#[test]
fn simulated_dynamics_at_rest_match_pinocchio() {
    for name in ["ur5e", "ur5_erd"] {
        let (model, fx) = load(name);
        let dt = 1e-3;
        let mut sim = Sim::new(&model, dt, GRAVITY_M_PER_S2);
        let mut worst = 0.0f64;
        for s in &fx.samples {
            let m = Matrix6::from_fn(|r, c| s.mass_matrix[r][c]);
            let ddq = m
                .lu()
                .solve(&(Vector6::from(s.tau) - Vector6::from(s.gravity_torque)))
                .unwrap();
            sim.set_state(&pad(&s.q), &[0.0; 7]);
            sim.step(
                &pad(&s.tau),
                Vector3::zeros(),
                Vector3::zeros(),
                Vector3::zeros(),
            );
            let dq = JointVector::from(sim.dq()).fixed_rows::<6>(0).into_owned();
            let rel = ((dq / dt) - ddq).amax() / ddq.amax().max(1.0);
            worst = worst.max(rel);
        }
        eprintln!("{name}: max relative |Δq̈| at rest {worst:.1e}");
        assert!(worst < 1e-9, "{name}: {worst}");
    }
}

/// A wrench at the TCP acts as τ = Jᵀw on the joints (checked at rest).
#[test]
fn tcp_wrench_acts_through_the_jacobian_transpose() {
    let (model, fx) = load("ur5e");
    let dt = 1e-3;
    let mut sim = Sim::new(&model, dt, GRAVITY_M_PER_S2);
    let mut kin = Kinematics::default();
    let w = Vector6::new(5.0, -3.0, 8.0, 0.4, -0.2, 0.3);
    for s in fx.samples.iter().take(10) {
        model.forward(&pad(&s.q), &GRAVITY_M_PER_S2, &mut kin);
        let m = Matrix6::from_fn(|r, c| s.mass_matrix[r][c]);
        let tau_ext = (kin.jacobian.transpose() * w)
            .fixed_rows::<6>(0)
            .into_owned();
        let ddq = m
            .lu()
            .solve(&(tau_ext - Vector6::from(s.gravity_torque)))
            .unwrap();
        sim.set_state(&pad(&s.q), &[0.0; 7]);
        let p = kin.world_from_tcp.translation.vector;
        sim.step(
            &[0.0; 7],
            w.fixed_rows::<3>(0).into(),
            p,
            w.fixed_rows::<3>(3).into(),
        );
        let got = JointVector::from(sim.dq()).fixed_rows::<6>(0) / dt;
        assert!(
            (got - ddq).amax() <= 1e-9 * ddq.amax().max(1.0),
            "{got} vs {ddq}"
        );
    }
}
