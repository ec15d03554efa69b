//! Target `urdf`: a URDF loaded as `--robot` loads one (`server/src/robot/catalogue.rs`,
//! without mesh files), then described for the viewer, its kinematics evaluated, its default
//! home searched (one input in eight: the search is 4000 configurations) and its Rapier
//! multibody built and stepped.
//!
//! Checked: no panic; for a URDF whose numbers are all finite (no `nan`/`inf` in the text),
//! every number of the loaded model (but the limits, infinite by design for continuous joints
//! and unstated efforts), of the kinematics and of the stepped simulation is finite.

use crate::check::{Finding, finite, finite_iso, finite_v3};
use crate::rest::null_in_array;
use nalgebra::Vector3;
use vguide_server::robot::urdf::{UrdfSource, load};
use vguide_server::robot::{JointArray, Kinematics, MAX_DOF, RobotModel, catalogue, home};
use vguide_server::sim::Sim;

const GRAVITY_M_PER_S2: Vector3<f64> = Vector3::new(0.0, 0.0, -9.81);

pub fn run(data: &[u8]) -> Result<(), Finding> {
    let Ok(text) = std::str::from_utf8(data) else {
        return Ok(());
    };
    let Ok(model) = load(&UrdfSource {
        urdf: text,
        tip_link: None,
        tcp_offset_m: [0.0; 3],
        meshes: None,
    }) else {
        return Ok(());
    };
    let description = catalogue::describe("fuzz", &model);
    let json = serde_json::to_value(&description).map_err(|e| Finding(e.to_string()))?;
    let lower = text.to_ascii_lowercase();
    if lower.contains("nan") || lower.contains("inf") {
        return Ok(());
    }
    if let Some(path) = null_in_array(&json, "") {
        return Err(Finding(format!("robot description: null (NaN?) at {path}")));
    }
    check_model(&model)?;
    let q = mid_range(&model);
    let mut kin = Kinematics::default();
    model.forward(&q, &GRAVITY_M_PER_S2, &mut kin);
    finite_iso("world_from_tcp", &kin.world_from_tcp)?;
    finite("jacobian", kin.jacobian.iter())?;
    finite("gravity_torque", kin.gravity_torque.iter())?;
    if data.len().is_multiple_of(8) {
        let home_q = home::default_home(&model);
        finite("default_home", home_q.iter())?;
    }
    let mut sim = Sim::new(&model, 1e-3, GRAVITY_M_PER_S2);
    sim.set_state(&q, &[0.0; MAX_DOF]);
    for _ in 0..2 {
        sim.step(
            &kin.gravity_torque.into(),
            Vector3::zeros(),
            Vector3::zeros(),
            Vector3::zeros(),
        );
    }
    finite("sim q", sim.q().iter())?;
    finite("sim dq", sim.dq().iter())
}

fn check_model(m: &RobotModel) -> Result<(), Finding> {
    for j in &m.joints {
        let what = format!("joint `{}`", j.name);
        finite_iso(&format!("{what} parent_from_joint"), &j.parent_from_joint)?;
        finite_v3(&format!("{what} axis"), &j.axis)?;
        finite(
            &format!("{what} armature, damping, friction"),
            [j.armature_kg_m2, j.damping_n_m_s_per_rad, j.friction_n_m].iter(),
        )?;
    }
    for (i, b) in m.bodies.iter().enumerate() {
        finite(&format!("body {i} mass"), [b.mass_kg].iter())?;
        finite_v3(&format!("body {i} com"), &b.com_m)?;
        finite(&format!("body {i} inertia"), b.inertia_kg_m2.iter())?;
    }
    finite_iso("last_from_tip", &m.last_from_tip)?;
    finite_iso("tip_from_tcp", &m.tip_from_tcp)
}

/// The middle of each joint's range (0 for continuous joints).
fn mid_range(m: &RobotModel) -> JointArray {
    std::array::from_fn(|i| {
        m.joints.get(i).map_or(0.0, |j| {
            let mid = 0.5 * (j.lower_rad + j.upper_rad);
            if mid.is_finite() { mid } else { 0.0 }
        })
    })
}
