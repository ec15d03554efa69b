//! Persistence of guides, their immutable versions and teaching recordings, behind one trait
//! ([`Storage`]) with one module per backend (docs/architecture.md, "Storage"). [`open`] picks
//! the backend from a database URL. No backend-specific SQL lives outside its module.

pub mod sqlite;

pub use sqlite::SqliteStorage;

use serde::Serialize;
use std::future::Future;
use std::pin::Pin;
use std::sync::Arc;
use vguide_shared::GuideSpec;
use vguide_shared::KeyPoint;
use vguide_shared::protocol::{Change, GuideSummary, GuideVersion, RecordingKind, VersionSummary};

/// Storage failures.
#[derive(Debug, thiserror::Error)]
pub enum StorageError {
    /// The guide does not exist.
    #[error("guide {id} not found")]
    NotFound { id: i64 },
    /// Another writer created a version first (optimistic concurrency).
    #[error("guide {id} is at version {latest}, not {expected}")]
    Conflict { id: i64, expected: u32, latest: u32 },
    /// The database failed.
    #[error("database error: {0}")]
    Database(#[from] sqlx::Error),
    /// A stored row could not be decoded.
    #[error("corrupt row: {0}")]
    Corrupt(String),
    /// The database URL names no backend vguide has.
    #[error("unsupported database URL `{url}`: use sqlite://PATH")]
    UnsupportedUrl { url: String },
}

/// A boxed future of a storage call.
pub type Fut<'a, T> = Pin<Box<dyn Future<Output = Result<T, StorageError>> + Send + 'a>>;

/// A version to store: a validated spec and what changed.
#[derive(Clone, Debug)]
pub struct NewVersion {
    pub spec: GuideSpec,
    pub s_max: f64,
    pub change: Change,
    pub programming_time_s: Option<f64>,
}

/// A finished or cancelled recording.
#[derive(Clone, Debug, Serialize)]
pub struct RecordingRow {
    pub session_id: String,
    pub kind: RecordingKind,
    pub points: Vec<KeyPoint>,
    pub s: Vec<f64>,
    pub started_at_s: Option<f64>,
    pub finished_at_s: Option<f64>,
    pub finished: bool,
    pub guide: Option<(i64, u32)>,
}

/// What the server needs from a database.
pub trait Storage: Send + Sync {
    /// Creates a guide with its version 1.
    fn create_guide<'a>(&'a self, name: &'a str, v: NewVersion) -> Fut<'a, GuideVersion>;
    /// Appends version `base + 1`; `Conflict` unless the latest version is `base`.
    fn append_version(&self, id: i64, base: u32, v: NewVersion) -> Fut<'_, GuideVersion>;
    /// The latest version of a guide.
    fn latest(&self, id: i64) -> Fut<'_, Option<GuideVersion>>;
    /// One version of a guide.
    fn version(&self, id: i64, version: u32) -> Fut<'_, Option<GuideVersion>>;
    /// All guides, by id.
    fn list_guides(&self) -> Fut<'_, Vec<GuideSummary>>;
    /// All versions of a guide (None if the guide does not exist).
    fn list_versions(&self, id: i64) -> Fut<'_, Option<Vec<VersionSummary>>>;
    /// Deletes a guide and its versions; false if it did not exist.
    fn delete_guide(&self, id: i64) -> Fut<'_, bool>;
    /// Stores a recording; returns its id.
    fn save_recording(&self, r: RecordingRow) -> Fut<'_, i64>;
    /// Number of stored recordings (metrics, tests).
    fn count_recordings(&self) -> Fut<'_, i64>;
    /// Flushes and closes (checkpoints the WAL).
    fn close(&self) -> Fut<'_, ()>;
}

/// RFC 3339 UTC timestamp of now, millisecond precision.
pub fn now_rfc3339() -> String {
    let now = time::OffsetDateTime::now_utc();
    let now = now
        .replace_nanosecond(now.millisecond() as u32 * 1_000_000)
        .unwrap_or(now);
    now.format(&time::format_description::well_known::Rfc3339)
        .unwrap_or_else(|_| now.unix_timestamp().to_string())
}

/// Opens the storage a database URL names: `sqlite://PATH` (created if missing) or
/// `sqlite::memory:`. Runs that backend's migrations.
pub async fn open(url: &str) -> Result<Arc<dyn Storage>, StorageError> {
    if url.starts_with("sqlite:") {
        return Ok(Arc::new(SqliteStorage::connect_url(url).await?));
    }
    Err(StorageError::UnsupportedUrl { url: redact(url) })
}

/// A database URL without its password, for messages.
pub fn redact(url: &str) -> String {
    match (url.find("://"), url.rfind('@')) {
        (Some(scheme), Some(at)) if at > scheme => {
            let creds = &url[scheme + 3..at];
            match creds.find(':') {
                Some(colon) => format!(
                    "{}{}:***{}",
                    &url[..scheme + 3],
                    &creds[..colon],
                    &url[at..]
                ),
                None => url.to_string(),
            }
        }
        _ => url.to_string(),
    }
}

/// Converts a stored row into a version object.
pub(crate) fn to_version(
    id: i64,
    name: String,
    version: u32,
    created_at: String,
    v: NewVersion,
) -> GuideVersion {
    GuideVersion {
        id,
        name,
        version,
        key_points: v.spec.key_points,
        lever_arm_m: v.spec.lever_arm_m,
        parameterization: v.spec.parameterization,
        s_max: v.s_max,
        created_at,
        change: v.change,
        programming_time_s: v.programming_time_s,
    }
}

/// JSON text of a stored column.
pub(crate) fn json<T: Serialize>(v: &T) -> Result<String, StorageError> {
    serde_json::to_string(v).map_err(|e| StorageError::Corrupt(e.to_string()))
}

/// A stored JSON column.
pub(crate) fn parse<T: serde::de::DeserializeOwned>(s: &str) -> Result<T, StorageError> {
    serde_json::from_str(s).map_err(|e| StorageError::Corrupt(e.to_string()))
}

/// A stored parameterization name.
pub(crate) fn param(s: &str) -> Result<vguide_shared::Parameterization, StorageError> {
    match s {
        "chord" => Ok(vguide_shared::Parameterization::Chord),
        "arc_length" => Ok(vguide_shared::Parameterization::ArcLength),
        other => Err(StorageError::Corrupt(format!("parameterization {other}"))),
    }
}

/// The stored name of a recording kind.
pub(crate) fn kind_name(k: RecordingKind) -> &'static str {
    match k {
        RecordingKind::KeyPoints => "key_points",
        RecordingKind::Orientation => "orientation",
        RecordingKind::Portion => "portion",
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn redacts_passwords() {
        assert_eq!(
            super::redact("postgres://u:secret@h:5432/db"),
            "postgres://u:***@h:5432/db"
        );
        assert_eq!(super::redact("sqlite://./x.db"), "sqlite://./x.db");
    }
}
