//! Robots nobody here wrote (docs/robots.md): example-robot-data's Franka Panda (7 joints,
//! fingers off the chain, DAE visuals) and UR10, fetched by `cargo xtask test`
//! (`VGUIDE_ROBOT_DATA`, else `target/robot-data/…`). Their kinematics, Jacobian, gravity and
//! dynamics against the committed Pinocchio fixtures (`fixtures/gen_robots.py`), and the
//! guide's feel on each at its default home configuration.

mod common;

use common::*;
use nalgebra::{DMatrix, DVector, Isometry3, Quaternion, UnitQuaternion, Vector3};
use serde::Deserialize;
use std::path::PathBuf;
use vguide_server::control::{JointState, null_space_torque};
use vguide_server::robot::catalogue::{RobotSpec, Robots};
use vguide_server::robot::urdf::MissingMeshes;
use vguide_server::robot::{GRAVITY_M_PER_S2, JointArray, Kinematics, RobotModel, Shape, pad};
use vguide_server::rt::{Command, Snapshot};
use vguide_server::sim::Sim;
use vguide_shared::protocol::{Gains, Mode};
use vguide_shared::{GuideSpec, KeyPoint};

#[derive(Deserialize)]
struct Fixture {
    urdf_in_wheel: String,
    tip_link: String,
    root_link: String,
    joint_names: Vec<String>,
    locked_joint_names: Vec<String>,
    body_mass_kg: Vec<f64>,
    samples: Vec<Sample>,
}

#[derive(Deserialize)]
struct Sample {
    q_rad: Vec<f64>,
    tau_n_m: Vec<f64>,
    link_position_m: Vec<f64>,
    tcp_position_m: [f64; 3],
    tcp_orientation_wxyz: [f64; 4],
    jacobian: Vec<f64>,
    gravity_torque_n_m: Vec<f64>,
    mass_matrix_kg_m2: Vec<f64>,
}

/// The unpacked example-robot-data package root (`package://example-robot-data/`).
fn robot_data() -> PathBuf {
    let root = vguide_server::robot::example_robot_data_root();
    assert!(
        root.is_dir(),
        "example-robot-data is not at {}: run `cargo xtask robot-data` (cargo xtask test does)",
        root.display()
    );
    root
}

fn fixture(name: &str) -> Fixture {
    let path = format!(
        "{}/tests/fixtures/pinocchio_{name}.json",
        env!("CARGO_MANIFEST_DIR")
    );
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// The URDF path of a fixture's robot inside the unpacked wheel.
fn urdf_path(fx: &Fixture) -> PathBuf {
    let rel = fx
        .urdf_in_wheel
        .strip_prefix("cmeel.prefix/share/example-robot-data/")
        .unwrap();
    robot_data().join(rel)
}

/// The robot as the server's catalogue loads it (`--robot NAME=PATH`, default tip, meshes
/// required).
fn catalogue_robot(name: &str) -> (Robots, Fixture) {
    let fx = fixture(name);
    let spec: RobotSpec = format!("{name}={}", urdf_path(&fx).display())
        .parse()
        .unwrap();
    let robots = Robots::load(&[spec], &[], &[], MissingMeshes::Error)
        .unwrap_or_else(|e| panic!("{name}: {e}"));
    (robots, fx)
}

/// The model with the rigid-body dynamics only (no friction, no armature): Pinocchio's.
fn rigid(m: &RobotModel) -> RobotModel {
    let mut m = m.clone();
    for j in &mut m.joints {
        j.friction_n_m = 0.0;
        j.damping_n_m_s_per_rad = 0.0;
        j.armature_kg_m2 = 0.0;
    }
    m
}

const ROBOTS: [&str; 2] = ["panda", "ur10"];

#[test]
fn the_chain_tip_and_locked_joints_are_read_as_pinocchio_was_told() {
    for name in ROBOTS {
        let (robots, fx) = catalogue_robot(name);
        let r = robots.get(name).unwrap();
        let m = &r.model;
        assert_eq!(m.tip_link, fx.tip_link, "{name}: default tip");
        assert_eq!(m.base_link, fx.root_link);
        let names: Vec<_> = m.joints.iter().map(|j| j.name.clone()).collect();
        assert_eq!(names, fx.joint_names);
        let locked: Vec<_> = m.locked_joints.iter().map(|(n, _)| n.clone()).collect();
        assert_eq!(locked, fx.locked_joint_names);
        for (b, want) in m.bodies.iter().zip(&fx.body_mass_kg) {
            assert!(
                (b.mass_kg - want).abs() < 1e-12,
                "{name}: {} vs {want}",
                b.mass_kg
            );
        }
        // The visual meshes were found on disk (DAE for both).
        let meshes = m
            .visuals
            .iter()
            .filter(|v| matches!(v.shape, Shape::Mesh { .. }))
            .count();
        assert!(meshes >= m.dof(), "{name}: {meshes} meshes");
        // Without a `<vguide_drive>`, every joint got a derived armature.
        assert!(m.joints.iter().all(|j| j.armature_kg_m2 > 0.0));
        let info = r.info(false);
        assert_eq!((info.dof, info.home_q.len()), (m.dof(), m.dof()));
        assert!(m.within_limits(&r.home_q), "{name}: home inside the limits");
    }
}

#[test]
fn the_visual_meshes_load_for_every_link_within_the_budget() {
    for name in ROBOTS {
        let (robots, _) = catalogue_robot(name);
        let r = robots.get(name).unwrap();
        let blob = r.meshes.as_ref().expect("meshes");
        let meshes = vguide_shared::robot_mesh::RobotMeshes::decode(&blob.bytes).unwrap();
        let n = meshes.triangle_count();
        eprintln!(
            "{name}: {} parts, {n} triangles (of {}), {} bytes",
            meshes.parts.len(),
            blob.source_triangles,
            blob.bytes.len()
        );
        assert!(n > 1000 && n <= vguide_server::robot::mesh::TRIANGLE_BUDGET);
        for link in 1..=r.model.dof() as u32 {
            assert!(
                meshes.parts.iter().any(|p| p.link == link),
                "{name}: link {link} has no mesh"
            );
        }
        // Placed in the link frames: every vertex within 1 m of its link's origin.
        for p in &meshes.parts {
            for v in &p.positions {
                let d = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
                assert!(d < 1.0, "{name}: link {} vertex {v:?}", p.link);
            }
        }
        assert_eq!(
            r.description.meshes_url.as_deref(),
            Some(format!("/api/v1/robots/{name}/meshes").as_str())
        );
        assert!(
            r.description.shapes.iter().all(|s| s.fallback),
            "{name}: only skeleton shapes"
        );
    }
}

#[test]
fn fk_jacobian_gravity_match_pinocchio_to_1e_9() {
    for name in ROBOTS {
        let (robots, fx) = catalogue_robot(name);
        let m = &robots.get(name).unwrap().model;
        let n = m.dof();
        let mut kin = Kinematics::default();
        let mut worst = [0.0f64; 4];
        for s in &fx.samples {
            m.forward(&pad(&s.q_rad), &GRAVITY_M_PER_S2, &mut kin);
            let p = kin.world_from_tcp.translation.vector;
            worst[0] = worst[0].max((p - Vector3::from(s.tcp_position_m)).amax());
            let o = s.tcp_orientation_wxyz;
            let qe = UnitQuaternion::from_quaternion(Quaternion::new(o[0], o[1], o[2], o[3]));
            worst[1] = worst[1].max(kin.world_from_tcp.rotation.angle_to(&qe));
            for i in 0..n {
                let o = kin.world_from_link[i].translation.vector;
                let want = Vector3::from_column_slice(&s.link_position_m[3 * i..3 * i + 3]);
                worst[0] = worst[0].max((o - want).amax());
            }
            for r in 0..6 {
                for c in 0..n {
                    worst[2] = worst[2].max((kin.jacobian[(r, c)] - s.jacobian[r * n + c]).abs());
                }
            }
            for i in 0..n {
                worst[3] = worst[3].max((kin.gravity_torque[i] - s.gravity_torque_n_m[i]).abs());
            }
        }
        eprintln!(
            "{name}: max |Δp| {:.1e} m, |Δθ| {:.1e} rad, |ΔJ| {:.1e}, |Δg| {:.1e} N·m",
            worst[0], worst[1], worst[2], worst[3]
        );
        assert!(worst.iter().all(|&e| e <= 1e-9), "{name}: {worst:?}");
    }
}

/// At rest one Rapier step gives q̈ = M(q)⁻¹(τ − g(q)) with Pinocchio's M and g.
#[test]
fn simulated_dynamics_at_rest_match_pinocchio() {
    for name in ROBOTS {
        let (robots, fx) = catalogue_robot(name);
        let m = rigid(&robots.get(name).unwrap().model);
        let n = m.dof();
        let dt = 1e-3;
        let mut sim = Sim::new(&m, dt, GRAVITY_M_PER_S2);
        let mut worst = 0.0f64;
        for s in &fx.samples {
            let mm = DMatrix::from_row_slice(n, n, &s.mass_matrix_kg_m2);
            let rhs = DVector::from_vec(s.tau_n_m.clone())
                - DVector::from_vec(s.gravity_torque_n_m.clone());
            let ddq = mm.lu().solve(&rhs).unwrap();
            sim.set_state(&pad(&s.q_rad), &[0.0; 7]);
            sim.step(
                &pad(&s.tau_n_m),
                Vector3::zeros(),
                Vector3::zeros(),
                Vector3::zeros(),
            );
            let got = DVector::from_iterator(n, sim.dq().iter().take(n).map(|v| v / dt));
            worst = worst.max((got - &ddq).amax() / ddq.amax().max(1.0));
        }
        eprintln!("{name}: max relative |Δq̈| at rest {worst:.1e}");
        assert!(worst < 1e-8, "{name}: {worst}");
    }
}

/// A harness on the robot's rigid model (no friction: the controller's law exactly, as
/// control.rs), at its home configuration, with a straight guide along world y through the
/// home TCP (±10 cm, the home orientation).
fn guided(name: &str) -> (Harness, GuideSpec, Isometry3<f64>) {
    let (robots, _) = catalogue_robot(name);
    let r = robots.get(name).unwrap();
    let mut model = (*r.model).clone();
    for j in &mut model.joints {
        j.friction_n_m = 0.0;
        j.damping_n_m_s_per_rad = 0.0;
    }
    let h = Harness::with_model_at(model, Gains::default(), r.home_q);
    let home = h.snap().world_from_tcp;
    let q = *home.rotation.quaternion();
    let spec = GuideSpec::new(
        (0..3)
            .map(|i| {
                KeyPoint::new(
                    home.translation.vector + Vector3::new(0.0, -0.1 + 0.1 * i as f64, 0.0),
                    q,
                )
            })
            .collect(),
    );
    (h, spec, home)
}

#[test]
fn the_guide_feels_the_same_on_every_robot() {
    for name in ROBOTS {
        // Gravity holds the arm at home.
        let (mut h, spec, home) = guided(name);
        let s = h.run(3000);
        assert!(
            (tool_p(&s) - home.translation.vector).norm() < 1e-4,
            "{name}: drifted {} m at rest",
            (tool_p(&s) - home.translation.vector).norm()
        );
        // Lateral stiffness: 20 N across the guide gives F/K = 2 mm ± 10 %.
        let g = h.attach(&spec, 1);
        h.send(Command::SetMode(Mode::Guided));
        let rest = h.run(1000);
        h.push([20.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        let s = h.run(3000);
        let dev = (tool_p(&s) - tool_p(&rest)).x;
        assert!((dev - 0.002).abs() <= 0.0002, "{name}: 20 N gives {dev} m");
        // Orientation hold: 2 N·m about x turns the tool by τ/K_rot ± 10 %.
        h.release();
        let rest = h.run(2000);
        h.push([0.0, 0.0, 0.0, 2.0, 0.0, 0.0]);
        let s = h.run(3000);
        let angle = s
            .world_from_tcp
            .rotation
            .angle_to(&rest.world_from_tcp.rotation);
        let want = 2.0 / 3000.0;
        assert!(
            (angle - want).abs() <= 0.1 * want,
            "{name}: 2 N·m gives {angle} rad"
        );
        h.release();
        h.run(2000);
        // Free along the guide: a hand walking along it carries the tool, on the guide; a hot
        // swap to a re-parameterized version on the way steps the force by ≤ 2 N.
        let p0 = tool_p(&h.snap());
        let mut b = spec.clone();
        b.parameterization = vguide_shared::Parameterization::Chord;
        let mut worst = 0.0f64;
        let mut forces = Vec::new();
        let s = h.run_with(1500, |k, s, h| {
            if k % 10 == 0 {
                h.hand(
                    p0 + Vector3::new(0.01, 0.08 * (k as f64 / 1500.0), 0.0),
                    None,
                );
            }
            if k > 300 {
                worst = worst.max(lateral_distance(s));
            }
            if k == 1000 {
                h.attach(&b, 2);
            }
            if (990..1010).contains(&k) {
                forces.push(Vector3::new(s.force[0], s.force[1], s.force[2]));
            }
        });
        assert!(
            (tool_p(&s) - p0).y > 0.05,
            "{name}: moved {} m along",
            (tool_p(&s) - p0).y
        );
        assert!(worst < 1e-3, "{name}: lateral error {worst} m while led");
        let step = forces
            .windows(2)
            .map(|w| (w[1] - w[0]).norm())
            .fold(0.0, f64::max);
        assert!(step <= 2.0, "{name}: force step {step} N at the swap");
        assert_eq!(h.snap().guide.unwrap().version, 2);
        // Virtual stop: a hand 5 cm past the end holds the tool within 1 cm of it.
        let end = g.spline.pose(g.spline.s_max()).0;
        let from = tool_p(&h.snap());
        let target = end + Vector3::new(0.0, 0.05, 0.0);
        let mut past = 0.0f64;
        h.run_with(4000, |k, s, h| {
            if k % 10 == 0 {
                h.hand(from + (target - from) * (k as f64 / 2500.0).min(1.0), None);
            }
            past = past.max((tool_p(s) - end).y);
        });
        assert!(past < 0.01, "{name}: {past} m past the end");
        assert_eq!(h.snap().fault_count, 0, "{name}: faults");
    }
}

/// The 7-joint null-space posture puts no static wrench at the tool (J⁺ᵀ·τ_null ≈ 0) and keeps
/// the elbow near its rest posture while the tool is led along the guide.
#[test]
fn the_panda_null_space_holds_the_elbow_without_touching_the_tool() {
    let (robots, _) = catalogue_robot("panda");
    let r = robots.get("panda").unwrap();
    let m = &r.model;
    let mut kin = Kinematics::default();
    let mut q = r.home_q;
    q[2] += 0.3;
    q[0] -= 0.2;
    m.forward(&q, &GRAVITY_M_PER_S2, &mut kin);
    let dq: JointArray = [0.1, -0.2, 0.3, 0.0, 0.1, 0.0, 0.2];
    let tau = null_space_torque(
        m,
        &kin,
        &JointState {
            q: &q,
            dq: &dq,
            q_rest: &r.home_q,
        },
    );
    assert!(
        tau.norm() > 0.1,
        "a displaced elbow is pulled back: |τ| {}",
        tau.norm()
    );
    // The static wrench at the tool that these torques balance: F = (J·Jᵀ)⁻¹·J·τ_null, zero
    // up to the projector's regularisation.
    let j = kin.jacobian;
    let at_tool = (j * j.transpose()).lu().solve(&(j * tau)).unwrap();
    eprintln!(
        "|τ_null| {:.3} N·m, wrench at the tool {:.1e}",
        tau.norm(),
        at_tool.amax()
    );
    assert!(at_tool.amax() < 1e-3, "τ_null puts {at_tool} on the tool");

    // Led along the guide for 1.5 s, the elbow (joint 3's angle) stays near home.
    let (mut h, spec, _) = guided("panda");
    h.attach(&spec, 1);
    h.send(Command::SetMode(Mode::Guided));
    let p0 = tool_p(&h.run(500));
    let s: Snapshot = h.run_with(1500, |k, _, h| {
        if k % 10 == 0 {
            h.hand(
                p0 + Vector3::new(0.0, 0.08 * (k as f64 / 1500.0), 0.0),
                None,
            );
        }
    });
    let elbow = (s.q[2] - r.home_q[2]).abs();
    assert!(elbow < 0.2, "joint 3 drifted {elbow} rad from its rest");
}

#[test]
fn bad_robot_arguments_are_startup_errors_naming_the_element() {
    let fx = fixture("panda");
    let path = urdf_path(&fx);
    // An unknown tip link.
    let spec: RobotSpec = format!("p={}:no_such_link", path.display())
        .parse()
        .unwrap();
    let e = Robots::load(&[spec], &[], &[], MissingMeshes::Error)
        .unwrap_err()
        .to_string();
    assert!(e.contains("no_such_link"), "{e}");
    // A missing mesh: the URDF copied away from its meshes names the file and the link; the
    // fallbacks load it.
    let dir = tempfile::tempdir().unwrap();
    let copy = dir.path().join("panda.urdf");
    std::fs::copy(&path, &copy).unwrap();
    let spec: RobotSpec = format!("p={}", copy.display()).parse().unwrap();
    let e = Robots::load(std::slice::from_ref(&spec), &[], &[], MissingMeshes::Error)
        .unwrap_err()
        .to_string();
    assert!(e.contains("panda_link0") && e.contains("link0.dae"), "{e}");
    for fallback in [MissingMeshes::Primitive, MissingMeshes::Collision] {
        Robots::load(std::slice::from_ref(&spec), &[], &[], fallback).unwrap();
    }
    // `--robot-path` finds the package again.
    let search = robot_data().parent().unwrap().to_path_buf();
    Robots::load(
        std::slice::from_ref(&spec),
        &[],
        &[search],
        MissingMeshes::Error,
    )
    .unwrap();
    // A file that is not there.
    let spec: RobotSpec = "p=/nonexistent/x.urdf".parse().unwrap();
    let e = Robots::load(&[spec], &[], &[], MissingMeshes::Error)
        .unwrap_err()
        .to_string();
    assert!(e.contains("/nonexistent/x.urdf"), "{e}");
}
