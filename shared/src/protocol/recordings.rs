//! Session recordings as MCAP files (docs/recordings.md): `POST /api/v1/sessions/{id}/recordings`
//! starts one, `…/recordings/stop` ends it, `GET /api/v1/recordings[/{id}]` lists and downloads.

use super::GuideRef;
use serde::{Deserialize, Serialize};

/// `POST /api/v1/sessions/{id}/recordings`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct StartSessionRecording {
    /// Snapshots per second of session time, 1 ‥ 1000 (default 100). The recording takes every
    /// round(1000 / rate_hz)-th tick; `rate_hz` in the answer is the rate that gives.
    #[serde(default)]
    #[cfg_attr(feature = "openapi", schema(minimum = 1, maximum = 1000))]
    pub rate_hz: Option<f64>,
}

/// Where a recording is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum SessionRecordingStatus {
    /// Being written.
    Recording,
    /// Finished and closed (summary and indexes written).
    Complete,
    /// The server stopped while writing it: readable up to its last complete chunk.
    Interrupted,
}

/// Why a recording ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum SessionRecordingStop {
    /// `POST …/recordings/stop`.
    Requested,
    /// It reached `--max-recording-s` of session time.
    MaxDuration,
    /// The recordings folder reached `--recordings-budget-mb`.
    Budget,
    /// The session ended.
    SessionEnded,
    /// Writing the file failed (the message is in `error`).
    WriteFailed,
}

/// A session recording, as `GET /api/v1/recordings` lists it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct SessionRecordingInfo {
    pub id: String,
    pub session_id: String,
    pub robot: String,
    /// Every guide version the session followed while recording, in order.
    pub guide_versions: Vec<GuideRef>,
    /// Snapshots per second of session time.
    pub rate_hz: f64,
    /// Wall-clock start, RFC 3339 UTC.
    pub started_at: String,
    /// Session time covered, s.
    pub duration_s: f64,
    /// Session tick of the first snapshot.
    pub first_tick: u64,
    pub size_bytes: u64,
    /// Snapshots written.
    pub messages: u64,
    /// Snapshots the real-time loop dropped because the writer fell behind.
    pub dropped: u64,
    pub status: SessionRecordingStatus,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stop_reason: Option<SessionRecordingStop>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    /// `GET` this for the MCAP file.
    pub url: String,
}

/// `SessionState.session_recording`: the MCAP recording in progress on a session.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct ActiveRecording {
    /// `GET /api/v1/recordings/{id}` once it has stopped.
    pub id: String,
    /// Session tick at its start.
    pub first_tick: u64,
    pub rate_hz: f64,
}
