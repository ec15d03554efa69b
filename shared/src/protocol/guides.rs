//! Guide versions and the REST bodies that create and change them (`/api/v1/guides`,
//! docs/architecture.md §6). Quaternions are `[w, x, y, z]`, unit norm.

use super::GuideRef;
use crate::guide::{KeyPoint, Parameterization};
use serde::{Deserialize, Serialize};

/// Metrics of a guide against a scenario's reference (paper Sec. 8.3).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct GuideMetrics {
    /// RMS distance from guide points (every 0.5 mm) to the reference path, m.
    pub d_rmse_m: f64,
    /// RMS error of the tool angle against the scenario's rule, rad.
    pub delta_rmse_rad: f64,
    /// Largest distance to the reference path, m.
    pub d_max_m: f64,
    /// Programming time of the version, s, when it was taught.
    pub programming_time_s: Option<f64>,
    /// Number of key points.
    pub key_points: usize,
}

/// Where a created guide came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum GuideSource {
    /// Key points given over REST.
    Api,
    /// Key points recorded in a teaching session (phase 1 / One Shot).
    Recording,
}

/// What a guide version changed (stored with the version).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Change {
    /// The first version.
    Created { source: GuideSource },
    /// A new version from a phase-1 recording in a session that already had this guide.
    Recorded { key_points: usize },
    /// Key point `index` was replaced.
    KeyPointMoved { index: usize },
    /// A key point was inserted at `index`.
    KeyPointInserted { index: usize },
    /// Key point `index` was deleted.
    KeyPointDeleted { index: usize },
    /// Sec. 7.2 local refinement with a new portion.
    Refined {
        first_replaced: usize,
        last_replaced: usize,
        portion_points: usize,
        alpha_1: f64,
        alpha_2: f64,
    },
    /// Sec. 7.3 orientations taught (phase 2) or one `refine_orientation` call.
    OrientationTaught { replaced: usize, inserted: usize },
    /// The key points of `to_version`, as a new version.
    Reverted { to_version: u32 },
}

/// An immutable guide version (every guide mutation answers with one).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct GuideVersion {
    pub id: i64,
    pub name: String,
    /// 1 for the first version.
    pub version: u32,
    /// Key points; orientations `[w, x, y, z]`.
    #[cfg_attr(feature = "openapi", schema(min_items = 2, max_items = 10_000))]
    pub key_points: Vec<KeyPoint>,
    pub lever_arm_m: f64,
    pub parameterization: Parameterization,
    /// Length of the guide in s, m.
    pub s_max: f64,
    /// RFC 3339 UTC.
    pub created_at: String,
    pub change: Change,
    /// Programming time (first record → finish) for versions taught in a session, s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub programming_time_s: Option<f64>,
}

impl GuideVersion {
    /// `{ id, version }`.
    pub fn guide_ref(&self) -> GuideRef {
        GuideRef {
            id: self.id,
            version: self.version,
        }
    }

    /// The spec (key points and parameters) of this version.
    pub fn spec(&self) -> crate::GuideSpec {
        crate::GuideSpec {
            key_points: self.key_points.clone(),
            lever_arm_m: self.lever_arm_m,
            parameterization: self.parameterization,
        }
    }
}

/// One row of `GET /api/v1/guides`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct GuideSummary {
    pub id: i64,
    pub name: String,
    pub latest_version: u32,
    pub key_points: usize,
    pub s_max: f64,
    pub updated_at: String,
}

/// One row of `GET /api/v1/guides/{id}/versions`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct VersionSummary {
    pub version: u32,
    pub created_at: String,
    pub change: Change,
    pub key_points: usize,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub programming_time_s: Option<f64>,
}

/// `POST /api/v1/guides`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct CreateGuide {
    /// 1 ‥ 200 characters, no control characters.
    #[cfg_attr(feature = "openapi", schema(min_length = 1, max_length = 200))]
    pub name: String,
    /// At least 2, at most 10 000 (`guide::MAX_KEY_POINTS`); orientations `[w, x, y, z]`.
    #[cfg_attr(feature = "openapi", schema(min_items = 2, max_items = 10_000))]
    pub key_points: Vec<KeyPoint>,
    #[serde(default)]
    pub lever_arm_m: Option<f64>,
    #[serde(default)]
    pub parameterization: Option<Parameterization>,
}

/// `POST /api/v1/guides/{id}/key_points`: insert so that the new key point gets `index`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct InsertKeyPoint {
    /// Where the new key point goes: 0 ‥ the guide's key point count.
    #[cfg_attr(feature = "openapi", schema(maximum = 10_000))]
    pub index: usize,
    pub key_point: KeyPoint,
}

/// `POST /api/v1/guides/{id}/refine` (Sec. 7.2).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct RefineRequest {
    /// The new portion X'_1 … X'_2, in recording order.
    pub portion: Vec<KeyPoint>,
    /// α_1 (default 3).
    #[serde(default)]
    pub alpha_1: Option<f64>,
    /// α_2 (default 3).
    #[serde(default)]
    pub alpha_2: Option<f64>,
}

/// `POST /api/v1/guides/{id}/refine_orientation` (Sec. 7.3).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct RefineOrientationRequest {
    /// Guide parameter where the orientation was taught, m.
    pub s: f64,
    /// Taught orientation `[w, x, y, z]`.
    #[cfg_attr(feature = "openapi", schema(min_items = 4, max_items = 4))]
    pub orientation: [f64; 4],
    /// Replace the closest key point within this distance in s, else insert (default 0.01 m).
    #[serde(default)]
    pub insert_threshold_m: Option<f64>,
}

/// `POST /api/v1/guides/{id}/revert`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct RevertRequest {
    #[cfg_attr(feature = "openapi", schema(minimum = 1))]
    pub version: u32,
}

/// One sample of `GET /api/v1/guides/{id}/samples`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct GuideSamplePoint {
    pub s: f64,
    pub t: f64,
    #[cfg_attr(feature = "openapi", schema(min_items = 3, max_items = 3))]
    pub position: [f64; 3],
    /// `[w, x, y, z]`.
    #[cfg_attr(feature = "openapi", schema(min_items = 4, max_items = 4))]
    pub orientation: [f64; 4],
    /// J_s = [dp/ds; ω/ds].
    #[cfg_attr(feature = "openapi", schema(min_items = 6, max_items = 6))]
    pub jacobian: [f64; 6],
}

/// `GET /api/v1/guides/{id}/samples` response.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct GuideSamples {
    pub id: i64,
    pub version: u32,
    pub s_max: f64,
    pub samples: Vec<GuideSamplePoint>,
}
