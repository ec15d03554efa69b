//! `GET /api/v1/guides/{id}/versions/{version}/export`: a guide version as dense samples plus
//! its key points, so another controller can follow the same path without vguide
//! (docs/export.md). Quaternions `[w, x, y, z]`.

use super::GuideSamplePoint;
use crate::guide::Parameterization;
use serde::{Deserialize, Serialize};

/// The `format` tag of [`GuideExport`].
pub const GUIDE_EXPORT_FORMAT: &str = "vguide.guide_export";
/// The `format_version` of [`GuideExport`]; raised when a field changes meaning.
pub const GUIDE_EXPORT_FORMAT_VERSION: u32 = 1;

/// A key point as exported: where it sits on the path (s, t) and the path's tangent there.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct ExportKeyPoint {
    /// 0-based index in the version's key points.
    pub index: usize,
    /// Path parameter of the key point, m (s of key point 0 is 0, of the last s_max).
    pub s: f64,
    /// Spline parameter of the key point (= `index`: the knots are uniform in t).
    pub t: f64,
    /// Position in the robot base frame, m.
    #[cfg_attr(feature = "openapi", schema(min_items = 3, max_items = 3))]
    pub position: [f64; 3],
    /// Orientation world_from_tool, `[w, x, y, z]`.
    #[cfg_attr(feature = "openapi", schema(min_items = 4, max_items = 4))]
    pub orientation: [f64; 4],
    /// J_s = [dp/ds; ω/ds] at the key point (m/m and rad/m).
    #[cfg_attr(feature = "openapi", schema(min_items = 6, max_items = 6))]
    pub jacobian: [f64; 6],
}

/// A guide version for other controllers (the JSON form of the export; the CSV form has the
/// same rows, docs/export.md).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct GuideExport {
    /// Always `vguide.guide_export`.
    pub format: String,
    /// 1.
    pub format_version: u32,
    pub id: i64,
    pub version: u32,
    pub name: String,
    /// How s is measured along the path: `arc_length` (|J_s|_L = 1) or `chord`.
    pub parameterization: Parameterization,
    /// L of the pose metric √(|dp|² + L²|dθ|²), m.
    pub lever_arm_m: f64,
    /// Length of the guide in s, m.
    pub s_max: f64,
    /// Spacing of `samples` in s, m (the last interval may be shorter: s_max is always the
    /// last sample).
    pub step_m: f64,
    /// Always `wxyz`: every quaternion here is `[w, x, y, z]`.
    pub quaternion_order: String,
    pub key_points: Vec<ExportKeyPoint>,
    /// X_vm(s) and J_s(s) at s = 0, step_m, 2·step_m, …, s_max.
    pub samples: Vec<GuideSamplePoint>,
}
