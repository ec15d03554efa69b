//! Persistence of guides, their immutable versions, teaching recordings and session summaries,
//! behind one trait ([`Storage`]) with one module per backend (docs/architecture.md §9):
//! [`sqlite`] and [`postgres`]. [`open`] picks the backend from a database URL. No
//! backend-specific SQL lives outside its module.

mod notify;
pub mod postgres;
pub mod sqlite;

pub use postgres::PostgresStorage;
pub use sqlite::SqliteStorage;

use serde::Serialize;
use std::future::Future;
use std::pin::Pin;
use std::sync::Arc;
use vguide_shared::GuideSpec;
use vguide_shared::KeyPoint;
use vguide_shared::protocol::{
    Change, ClockKind, GuideSummary, GuideVersion, Mode, RecordingKind, VersionSummary,
};

/// Storage failures.
#[derive(Debug, thiserror::Error)]
pub enum StorageError {
    /// The guide does not exist.
    #[error("guide {id} not found")]
    NotFound { id: i64 },
    /// Another writer created a version first (optimistic concurrency).
    #[error("guide {id} is at version {latest}, not {expected}")]
    Conflict { id: i64, expected: u32, latest: u32 },
    /// The store cannot be reached: connection refused or lost, no pooled connection within
    /// the acquire timeout, the database shutting down. Retrying later may succeed.
    #[error("the store cannot be reached: {source}")]
    Unavailable {
        #[source]
        source: sqlx::Error,
    },
    /// The database failed.
    #[error("database error: {0}")]
    Database(#[source] sqlx::Error),
    /// A stored row could not be decoded.
    #[error("corrupt row: {0}")]
    Corrupt(String),
    /// A row to store is invalid (`field` names the column).
    #[error("invalid {field}: {reason}")]
    InvalidRow { field: &'static str, reason: String },
    /// The database URL names no backend vguide has.
    #[error("unsupported database URL `{url}`: use sqlite://PATH or postgres://USER@HOST/DB")]
    UnsupportedUrl { url: String },
}

impl From<sqlx::Error> for StorageError {
    /// Transport failures (I/O, TLS, pool timeout or closed, a crashed worker) are
    /// [`StorageError::Unavailable`]; each backend classifies its own error codes on top.
    fn from(e: sqlx::Error) -> Self {
        match e {
            sqlx::Error::Io(_)
            | sqlx::Error::Tls(_)
            | sqlx::Error::PoolTimedOut
            | sqlx::Error::PoolClosed
            | sqlx::Error::WorkerCrashed => Self::Unavailable { source: e },
            e => Self::Database(e),
        }
    }
}

impl From<sqlx::migrate::MigrateError> for StorageError {
    fn from(e: sqlx::migrate::MigrateError) -> Self {
        match e {
            sqlx::migrate::MigrateError::Execute(e) => e.into(),
            e => Self::Database(e.into()),
        }
    }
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

/// The robot of a session summary unless it says otherwise.
pub const DEFAULT_ROBOT: &str = "ur5e";

/// The persisted summary of a session (docs/architecture.md §9): enough to restart it after a
/// restart or on another instance (robot, scenario, mode, guide, arm configuration, a hash of
/// its operator token) and who runs it (owner instance, its URL, the lease). The store keeps
/// what it is given; leases and ownership are decided by the caller.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SessionRow {
    /// Session id.
    pub id: String,
    /// SHA-256 of the operator token, lowercase hex ([`token_sha256`]); never the token.
    pub token_sha256: String,
    pub clock: ClockKind,
    /// Robot name ([`DEFAULT_ROBOT`] unless another robot).
    pub robot: String,
    pub scenario: Option<String>,
    pub mode: Mode,
    pub guide_id: Option<i64>,
    /// The version running (with `follow_latest`, the latest one the session has swapped in).
    pub guide_version: Option<u32>,
    /// The session follows the guide's new versions.
    pub follow_latest: bool,
    /// Arm configuration: joint positions (rad; m for prismatic joints).
    pub q: Vec<f64>,
    /// Controller gains in effect (`None`: the defaults).
    pub gains: Option<vguide_shared::protocol::Gains>,
    /// Id of the instance that runs the session's loop.
    pub owner: Option<String>,
    /// Public base URL of that instance.
    pub owner_url: Option<String>,
    /// End of the owner's lease, Unix time, ms.
    pub lease_until_unix_ms: Option<i64>,
    /// When this summary was taken, Unix time, ms.
    pub updated_at_unix_ms: i64,
    /// The session's tick counter when the summary was taken (0 in older summaries).
    pub tick: u64,
    /// The guide set, when the session follows several guides (`guide_id` is then its first
    /// member).
    pub guide_set: Option<StoredGuideSet>,
}

/// A session's guide set as its summary keeps it (JSON; docs/blending.md "Limits").
#[derive(Clone, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct StoredGuideSet {
    pub members: Vec<StoredMember>,
    pub params: vguide_shared::protocol::BlendParams,
    #[serde(default)]
    pub library: Option<i64>,
}

/// One guide of a [`StoredGuideSet`]: the version running, and whether it follows new ones.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, serde::Deserialize)]
pub struct StoredMember {
    pub id: i64,
    pub version: u32,
    pub follow: bool,
}

/// A running server as the store knows it (docs/cluster.md): announced every second with its
/// public URL and how many sessions it runs, under a lease like a session's.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct InstanceRow {
    /// `--instance-id` (default: the advertised URL).
    pub id: String,
    /// Public base URL (`--advertise-url`), e.g. `http://10.0.0.2:8080`.
    pub url: String,
    /// Live sessions it runs (its load, for placement).
    pub sessions: u32,
    /// End of its lease, Unix time, ms: past it, the instance is taken for dead.
    pub lease_until_unix_ms: i64,
    pub updated_at_unix_ms: i64,
}

/// A library of guides as stored (docs/blending.md "Libraries").
#[derive(Clone, Debug, PartialEq)]
pub struct LibraryRow {
    pub id: i64,
    pub name: String,
    /// Guide ids in the order they joined (as stored: a deleted guide is still listed).
    pub guides: Vec<i64>,
    pub merge_threshold_m: f64,
    /// RFC 3339.
    pub created_at: String,
    pub updated_at: String,
}

/// What a library write stores (validated by the caller).
#[derive(Clone, Copy, Debug)]
pub struct NewLibrary<'a> {
    pub name: &'a str,
    pub guides: &'a [i64],
    pub merge_threshold_m: f64,
}

/// Columns of `libraries`, as both backends read them.
pub(crate) const LIBRARY_COLUMNS: &str =
    "id, name, guide_ids, merge_threshold_m, created_at, updated_at";

/// Columns of `instances`, in the order both backends bind them.
pub(crate) const INSTANCE_COLUMNS: &str =
    "id, url, sessions, lease_until_unix_ms, updated_at_unix_ms";
/// `ON CONFLICT (id) DO UPDATE SET …` of an instance row.
pub(crate) const INSTANCE_UPDATE: &str = "url = excluded.url, sessions = excluded.sessions, \
    lease_until_unix_ms = excluded.lease_until_unix_ms, \
    updated_at_unix_ms = excluded.updated_at_unix_ms";

/// What a store tells its instances about guide versions committed anywhere (Postgres
/// `LISTEN/NOTIFY`, docs/cluster.md).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VersionEvent {
    /// Version `version` of guide `id` was committed (by any instance).
    Committed { id: i64, version: u32 },
    /// The notification link was lost and is back: notifications may have been missed, so
    /// re-read the latest version of every guide followed.
    Resync,
}

impl SessionRow {
    /// Checks what both backends must refuse alike: a token hash that is not 64 lowercase hex
    /// digits, a non-finite joint position, a version without a guide or below 1.
    pub fn validate(&self) -> Result<(), StorageError> {
        let invalid = |field, reason: &str| {
            Err(StorageError::InvalidRow {
                field,
                reason: reason.to_string(),
            })
        };
        if self.id.is_empty() {
            return invalid("id", "empty");
        }
        if self.token_sha256.len() != 64
            || !self
                .token_sha256
                .bytes()
                .all(|b| b.is_ascii_digit() || (b'a'..=b'f').contains(&b))
        {
            return invalid("token_sha256", "not 64 lowercase hex digits");
        }
        if let Some(i) = self.q.iter().position(|v| !v.is_finite()) {
            return Err(StorageError::InvalidRow {
                field: "q",
                reason: format!("q[{i}] is not finite"),
            });
        }
        match (self.guide_id, self.guide_version) {
            (None, Some(_)) => return invalid("guide_version", "a version without a guide"),
            (_, Some(0)) => return invalid("guide_version", "versions start at 1"),
            (_, Some(v)) if v > i32::MAX as u32 => return invalid("guide_version", "too large"),
            _ => {}
        }
        Ok(())
    }
}

/// SHA-256 of an operator token, lowercase hex: what [`SessionRow::token_sha256`] holds.
pub fn token_sha256(token: &str) -> String {
    sha256_hex(token.as_bytes())
}

/// SHA-256 of `bytes`, lowercase hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::Digest;
    let digest = sha2::Sha256::digest(bytes);
    let mut hex = String::with_capacity(64);
    for b in digest {
        hex.push_str(&format!("{b:02x}"));
    }
    hex
}

/// Unix time of now, ms.
pub fn now_unix_ms() -> i64 {
    (time::OffsetDateTime::now_utc().unix_timestamp_nanos() / 1_000_000) as i64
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
    /// The number of a guide's latest version (None if the guide does not exist): one
    /// integer, so a reader can find the built spline in the cache without loading and
    /// parsing the key points.
    fn latest_version_number(&self, id: i64) -> Fut<'_, Option<u32>>;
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
    /// Inserts or replaces the summary of session `row.id` ([`SessionRow::validate`] first).
    fn upsert_session<'a>(&'a self, row: &'a SessionRow) -> Fut<'a, ()>;
    /// Writes the summary only if the stored one is free to take: none yet, no owner, the
    /// same owner (a lease renewal), or a lease that ended before `row.updated_at_unix_ms`
    /// (taking over a dead instance's session). Atomic: of two instances claiming one
    /// expired session, one wins. Whether the row was written.
    fn claim_session<'a>(&'a self, row: &'a SessionRow) -> Fut<'a, bool>;
    /// One session summary.
    fn session<'a>(&'a self, id: &'a str) -> Fut<'a, Option<SessionRow>>;
    /// All session summaries, by id.
    fn list_sessions(&self) -> Fut<'_, Vec<SessionRow>>;
    /// Deletes a session summary; false if there was none.
    fn delete_session<'a>(&'a self, id: &'a str) -> Fut<'a, bool>;
    /// A round trip to the store: `Unavailable` when it cannot be reached.
    fn ping(&self) -> Fut<'_, ()>;
    /// Announces (or renews) an instance.
    fn upsert_instance<'a>(&'a self, row: &'a InstanceRow) -> Fut<'a, ()>;
    /// Every instance row, live or not (ordered by id).
    fn list_instances(&self) -> Fut<'_, Vec<InstanceRow>>;
    /// Forgets an instance (at its graceful shutdown).
    fn delete_instance<'a>(&'a self, id: &'a str) -> Fut<'a, ()>;
    /// Guide versions committed by any instance, as they are committed; `None` for a store
    /// that only one instance uses (SQLite: the instance's own commits notify its sessions
    /// directly). Called once per server.
    fn version_events(&self) -> Option<tokio::sync::mpsc::Receiver<VersionEvent>> {
        None
    }
    /// Flushes and closes (SQLite checkpoints its WAL).
    /// Stores a new library.
    fn create_library<'a>(&'a self, l: NewLibrary<'a>) -> Fut<'a, LibraryRow>;
    fn library(&self, id: i64) -> Fut<'_, Option<LibraryRow>>;
    /// Every library, by id.
    fn list_libraries(&self) -> Fut<'_, Vec<LibraryRow>>;
    /// Replaces a library's name, guides and threshold (last writer wins); `None` if there
    /// is no such library.
    fn update_library<'a>(&'a self, id: i64, l: NewLibrary<'a>) -> Fut<'a, Option<LibraryRow>>;
    /// Whether there was such a library.
    fn delete_library(&self, id: i64) -> Fut<'_, bool>;
    fn close(&self) -> Fut<'_, ()>;
}

/// An RFC 3339 UTC timestamp, truncated to the millisecond.
pub fn rfc3339(t: time::OffsetDateTime) -> String {
    let t = truncate_to_ms(t);
    t.format(&time::format_description::well_known::Rfc3339)
        .unwrap_or_else(|_| t.unix_timestamp().to_string())
}

/// RFC 3339 UTC timestamp of now, millisecond precision.
pub fn now_rfc3339() -> String {
    rfc3339(time::OffsetDateTime::now_utc())
}

/// `t` without its sub-millisecond part.
pub(crate) fn truncate_to_ms(t: time::OffsetDateTime) -> time::OffsetDateTime {
    t.replace_nanosecond(t.millisecond() as u32 * 1_000_000)
        .unwrap_or(t)
}

/// Opens the storage a database URL names: `sqlite://PATH` (created if missing),
/// `sqlite::memory:`, or `postgres://USER[:PASSWORD]@HOST[:PORT]/DB` (also `postgresql://`).
/// Runs that backend's migrations.
pub async fn open(url: &str) -> Result<Arc<dyn Storage>, StorageError> {
    if url.starts_with("sqlite:") {
        return Ok(Arc::new(SqliteStorage::connect_url(url).await?));
    }
    if url.starts_with("postgres://") || url.starts_with("postgresql://") {
        return Ok(Arc::new(PostgresStorage::connect_url(url).await?));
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

/// The stored name of a clock.
pub(crate) fn clock_name(c: ClockKind) -> &'static str {
    match c {
        ClockKind::Realtime => "realtime",
        ClockKind::Manual => "manual",
        ClockKind::Lockstep => "lockstep",
    }
}

/// A stored clock name.
pub(crate) fn clock(s: &str) -> Result<ClockKind, StorageError> {
    match s {
        "realtime" => Ok(ClockKind::Realtime),
        "manual" => Ok(ClockKind::Manual),
        "lockstep" => Ok(ClockKind::Lockstep),
        other => Err(StorageError::Corrupt(format!("clock {other}"))),
    }
}

/// A stored mode name ([`Mode::as_str`]).
pub(crate) fn mode(s: &str) -> Result<Mode, StorageError> {
    [
        Mode::Free,
        Mode::Guided,
        Mode::GuidedTranslation,
        Mode::Soft,
    ]
    .into_iter()
    .find(|m| m.as_str() == s)
    .ok_or_else(|| StorageError::Corrupt(format!("mode {s}")))
}

/// A stored guide version number.
pub(crate) fn version_number(v: i64) -> Result<u32, StorageError> {
    u32::try_from(v).map_err(|_| StorageError::Corrupt(format!("version {v}")))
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

    #[test]
    fn token_hash_is_sha256_hex() {
        // SHA-256("abc"), FIPS 180-2 appendix B.1.
        assert_eq!(
            super::token_sha256("abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
    }
}
