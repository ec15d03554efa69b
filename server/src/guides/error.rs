//! What can go wrong with guides, in domain terms (mapped to HTTP once, in `api/error.rs`).

use crate::storage::StorageError;
use vguide_shared::GuideError;

/// A guide operation failed.
#[derive(Debug, thiserror::Error)]
pub enum GuidesError {
    /// No guide with this id.
    #[error("guide {id} not found")]
    NotFound { id: i64 },
    /// The guide exists but not this version.
    #[error("guide {id} has no version {version}")]
    VersionNotFound { id: i64, version: u32 },
    /// The edit was based on a version that is no longer the latest.
    #[error("guide {id} is at version {latest}, not base_version {expected}")]
    Conflict { id: i64, expected: u32, latest: u32 },
    /// The key points (or an edit of them) are invalid; [`GuideError::field`] names the field.
    #[error(transparent)]
    Invalid(#[from] GuideError),
    /// An input other than the key points is invalid; `field` names it.
    #[error("{field}: {reason}")]
    InvalidInput { field: String, reason: String },
    /// Live sessions have the guide attached: deleting it would pull it from under them.
    #[error("guide {id} is attached to live sessions {}: detach or end them first", sessions.join(", "))]
    InUse { id: i64, sessions: Vec<String> },
    /// The store failed.
    #[error(transparent)]
    Storage(StorageError),
    /// CPU work on the blocking pool failed (a panic in guide math).
    #[error("guide computation failed: {0}")]
    Compute(String),
}

impl GuidesError {
    /// An invalid input naming its field.
    pub fn invalid(field: impl Into<String>, reason: impl Into<String>) -> Self {
        Self::InvalidInput {
            field: field.into(),
            reason: reason.into(),
        }
    }
}

impl From<StorageError> for GuidesError {
    fn from(e: StorageError) -> Self {
        match e {
            StorageError::NotFound { id } => Self::NotFound { id },
            StorageError::Conflict {
                id,
                expected,
                latest,
            } => Self::Conflict {
                id,
                expected,
                latest,
            },
            other => Self::Storage(other),
        }
    }
}
