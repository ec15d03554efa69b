//! The robots and scenarios of a server, as `GET /api/v1/robot[s]`, the WS `hello` and
//! `GET /api/v1/scenarios` describe them. Quaternions `[w, x, y, z]`.

use super::WirePose;
use serde::{Deserialize, Serialize};

/// A primitive shape of the robot, in its link frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct RobotShape {
    /// 0 = fixed base (world), i = moving link i (1 ‥ n), matching `SessionState.links[i − 1]`.
    pub link: usize,
    /// Pose of the shape in the link frame.
    pub origin: WirePose,
    /// `box`, `cylinder` (along local z) or `sphere`.
    pub shape: String,
    /// Box: full sizes; cylinder: [radius, length, 0]; sphere: [radius, 0, 0], m.
    #[cfg_attr(feature = "openapi", schema(min_items = 3, max_items = 3))]
    pub size_m: [f64; 3],
    /// Linear RGBA.
    pub rgba: [f32; 4],
    /// A stand-in for meshes (the link's kinematic skeleton): not drawn once the meshes of
    /// `RobotDescription.meshes_url` are loaded.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub fallback: bool,
}

/// `GET /api/v1/robot` (the default robot) and the WS `hello`: what the viewer needs to
/// draw the session's arm.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct RobotDescription {
    /// The robot's name in the server's catalogue (`GET /api/v1/robots`).
    pub name: String,
    /// Joints of the chain (6 or 7): the length of `q` and `dq` in the state frames.
    #[serde(default = "six")]
    pub dof: usize,
    pub joint_names: Vec<String>,
    pub shapes: Vec<RobotShape>,
    /// TCP in the last link frame.
    pub tcp_in_last_link: WirePose,
    /// Where the robot's visual meshes are (`vguide_shared::robot_mesh` binary, ETag-cached),
    /// if it has any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub meshes_url: Option<String>,
}

fn six() -> usize {
    6
}

/// One joint of a robot's chain, as `GET /api/v1/robots` lists it. Limits a URDF leaves
/// open (a continuous joint, no effort or velocity limit) are `null`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct RobotJoint {
    pub name: String,
    pub lower_rad: Option<f64>,
    pub upper_rad: Option<f64>,
    pub velocity_rad_per_s: Option<f64>,
    pub effort_n_m: Option<f64>,
    /// The plant model's reflected rotor inertia, kg·m² (docs/robots.md), so an external
    /// simulator can model the same arm.
    #[serde(default)]
    pub armature_kg_m2: f64,
    /// Viscous joint damping, N·m·s/rad.
    #[serde(default)]
    pub damping_n_m_s_per_rad: f64,
    /// Coulomb joint friction, N·m.
    #[serde(default)]
    pub friction_n_m: f64,
}

/// `GET /api/v1/robots[/{name}]`: a robot of the server's catalogue.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct RobotInfo {
    /// The name sessions ask for (`POST /api/v1/sessions {"robot": …}`).
    pub name: String,
    /// Joints of the chain: 6 or 7.
    pub dof: usize,
    /// The URDF root link (the world frame).
    pub base_link: String,
    /// The tool link.
    pub tip_link: String,
    pub joints: Vec<RobotJoint>,
    /// Where sessions without a scenario start, rad (`--robot-home`, else the documented
    /// default search, docs/robots.md).
    pub home_q: Vec<f64>,
    /// The joints off the chain and the value each is held at (rad or m).
    pub locked_joints: Vec<(String, f64)>,
    /// Whether this is the server's default robot.
    pub default: bool,
}

/// A built-in task with its reference path (paper Sec. 8).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct Scenario {
    pub name: String,
    pub description: String,
    /// Reference path samples, ≤ 5 mm apart.
    pub reference: Vec<ReferenceSample>,
    /// The board the part sits on: centre, size and orientation (`[w, x, y, z]`).
    pub board: Board,
    /// Where sessions of this scenario start, rad.
    pub start_q: Vec<f64>,
    /// The robots the task is laid out for (the board is placed in their workspace).
    #[serde(default)]
    pub robots: Vec<String>,
}

/// A reference sample: position, unit tangent and the ideal tool orientation `[w, x, y, z]`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct ReferenceSample {
    #[cfg_attr(feature = "openapi", schema(min_items = 3, max_items = 3))]
    pub position: [f64; 3],
    #[cfg_attr(feature = "openapi", schema(min_items = 3, max_items = 3))]
    pub tangent: [f64; 3],
    #[cfg_attr(feature = "openapi", schema(min_items = 4, max_items = 4))]
    pub orientation: [f64; 4],
}

/// A box-shaped board (viewer drawing).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct Board {
    #[cfg_attr(feature = "openapi", schema(min_items = 3, max_items = 3))]
    pub center: [f64; 3],
    #[cfg_attr(feature = "openapi", schema(min_items = 3, max_items = 3))]
    pub size_m: [f64; 3],
    #[cfg_attr(feature = "openapi", schema(min_items = 4, max_items = 4))]
    pub orientation: [f64; 4],
}

/// One row of `GET /api/v1/scenarios`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct ScenarioSummary {
    pub name: String,
    pub description: String,
}
