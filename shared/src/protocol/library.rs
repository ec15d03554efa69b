//! Libraries of guides (`/api/v1/libraries`): named sets of guides for one task, into which
//! new demonstrations are clustered (docs/blending.md "Libraries").

use super::GuideVersion;
use serde::{Deserialize, Serialize};

/// Default merge threshold, m: a demonstration whose mean distance to a library guide is
/// under it refines that guide; over it, it becomes a new guide of the library.
pub const DEFAULT_MERGE_THRESHOLD_M: f64 = 0.02;

fn default_merge_threshold_m() -> f64 {
    DEFAULT_MERGE_THRESHOLD_M
}

/// `POST /api/v1/libraries` and `PUT /api/v1/libraries/{id}`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct LibraryRequest {
    /// 1 to 200 characters.
    pub name: String,
    /// Ids of existing guides, distinct (at most 64).
    #[serde(default)]
    pub guides: Vec<i64>,
    /// Mean L-weighted distance under which a demonstration refines the nearest guide, m
    /// (> 0).
    #[serde(default = "default_merge_threshold_m")]
    pub merge_threshold_m: f64,
}

/// A library.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct Library {
    pub id: i64,
    pub name: String,
    /// Its guides, in the order they joined (guides deleted since are left out).
    pub guides: Vec<i64>,
    pub merge_threshold_m: f64,
    /// RFC 3339.
    pub created_at: String,
    pub updated_at: String,
}

/// What clustering a demonstration decided.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum ClusterDecision {
    /// The nearest guide got a refined version from the demonstration.
    Merged,
    /// The demonstration became a new guide of the library.
    NewGuide,
}

/// The distance of a demonstration to one library guide.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct GuideDistance {
    pub id: i64,
    pub version: u32,
    /// Mean over the demonstration's points of the L-weighted distance to their projection
    /// onto the guide, m.
    pub distance_m: f64,
}

/// How a finished demonstration was clustered into a library, and why.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct ClusterOutcome {
    pub library: i64,
    pub decision: ClusterDecision,
    pub merge_threshold_m: f64,
    /// To every guide of the library, nearest first.
    pub distances: Vec<GuideDistance>,
    /// The decision in words (the nearest distance against the threshold).
    pub reason: String,
}

/// `POST …/record/finish` answer: the version made, and with `library` how the
/// demonstration was clustered.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct FinishReply {
    #[serde(flatten)]
    pub version: GuideVersion,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cluster: Option<ClusterOutcome>,
}
