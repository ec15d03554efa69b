//! The WebSocket messages (docs/architecture.md §6): server → client frames and events,
//! client → server control. JSON with a `type` tag; quaternions `[w, x, y, z]`.

use super::{
    BlendParams, ClusterOutcome, Fault, FinishRequest, GuideRef, GuideVersion, HandPose, Mode,
    RecordRequest, RecordingState, RobotDescription, SessionState,
};
use serde::{Deserialize, Serialize};

/// Server → client WebSocket messages (JSON, `type` tag).
#[allow(clippy::large_enum_variant)] // built once per frame and serialized at once
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum ServerMessage {
    /// First frame after the upgrade.
    Hello {
        protocol_version: u32,
        session: String,
        /// True when the connection presented the operator token.
        can_control: bool,
        rate_hz: f64,
        robot: RobotDescription,
        /// The session's guide version, if any.
        guide: Option<GuideVersion>,
        /// The session's scenario (`GET /api/v1/scenarios/{name}`), if any.
        #[serde(default)]
        scenario: Option<String>,
    },
    /// A state snapshot; `server_time_ms` is the Unix time (ms) at which it was serialized.
    State {
        state: SessionState,
        server_time_ms: f64,
    },
    /// The session's guide changed (new version, hot swap or detach).
    GuideChanged { guide: Option<GuideVersion> },
    /// The session's guide set changed (attached, a member's new version, a new member):
    /// every guide of the set and the blend (docs/blending.md).
    GuideSetChanged {
        guides: Vec<GuideVersion>,
        params: BlendParams,
        /// The library the set was attached from (`PUT …/guides {"library"}`), if any.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        library: Option<i64>,
    },
    /// A demonstration finished into a library was clustered (docs/blending.md
    /// "Libraries"): `guide` is the version it made (a refinement or a new guide).
    Clustered {
        guide: GuideRef,
        cluster: ClusterOutcome,
    },
    /// The recording changed (a record, a finish or a cancel).
    RecordingChanged { recording: Option<RecordingState> },
    /// The controller mode changed.
    ModeChanged { mode: Mode },
    /// A fault in the control loop.
    Fault { fault: Fault },
    /// A client message was rejected.
    Error { code: String, message: String },
}

/// Client → server WebSocket messages (JSON, `type` tag). All but `rate` and `auth` need the
/// operator token (query `?token=` or an `auth` message).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum ClientMessage {
    /// Present the operator token.
    Auth { token: String },
    /// Change the frame rate (1 ‥ 250 Hz).
    Rate { rate_hz: f64 },
    /// Hand pose (drag).
    Hand { hand_pose: HandPose },
    /// A direct wrench.
    Wrench { wrench: [f64; 6] },
    /// Let go of the tool.
    Release,
    /// The record button.
    Record {
        #[serde(default)]
        request: Option<RecordRequest>,
    },
    /// Finish the recording.
    Finish {
        #[serde(default)]
        request: Option<FinishRequest>,
    },
    /// Cancel the recording.
    Cancel,
    /// Stop continuous sampling, keeping the recording (finish or record again later).
    StopSampling,
    /// Change mode.
    Mode { mode: Mode },
}
