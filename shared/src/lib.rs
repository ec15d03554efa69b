//! # vguide-shared
//!
//! The math of vguide's 6D virtual guides (Restrepo, Raiola et al., *Towards an Intuitive and
//! Iterative 6D Virtual Guide Programming Framework for Assisted Human-Robot Comanipulation*,
//! Robotica 2020 — "the paper"), the guide model and its validation, and the REST/WS message
//! types shared by the server and the WASM viewer. All f64, SI units, quaternions `[w, x, y, z]`
//! on the wire. Compiles to `wasm32-unknown-unknown`; no tokio, axum, rapier, egui or wgpu.
//!
//! - [`akima`]: Akima 1970 position spline (Sec. 4).
//! - [`pchip`]: monotone map g: s → t for the `chord` parameterization (Eq. 30).
//! - [`quat`], [`squad`]: quaternion log/exp/slerp, SQUAD with Eq. (22) intermediates (Sec. 5).
//! - [`xspline`]: the coupled 6D XSpline, J_s, projection (Sec. 6, Eqs. 43–46).
//! - [`edit`]: key point edits, Sec. 7.2 and 7.3 refinements.
//! - [`decimate`]: continuous recordings into key points (Ramer–Douglas–Peucker on poses).
//! - [`guide`]: serde model and validation with typed errors.
//! - [`robot_mesh`]: the robot's visual meshes on the wire (binary).
//! - [`bridge`]: the external-plant bridge's UDP datagrams and a blocking client.

pub mod akima;
mod arclen;
pub mod bridge;
pub mod decimate;
pub mod edit;
pub mod guide;
mod lookup;
pub mod pchip;
pub mod protocol;
pub mod quat;
pub mod robot_mesh;
pub mod squad;
pub mod xspline;

pub use edit::{
    OrientationEdit, RefineReport, refine_orientation, refine_positions, teach_orientations,
};
pub use guide::{GuideError, GuideSpec, KeyPoint, Parameterization, Pose};
pub use protocol::GuideRef;
pub use xspline::{GuideSample, Projection, XSpline};
