//! REST and WebSocket message types of vguide's public contract (docs/architecture.md §6), shared by the
//! server and the viewer. Quaternions are `[w, x, y, z]`, unit norm; twists and wrenches are
//! `[v; ω]` / `[f; τ]` in the world frame at the tool centre point; SI units.

use crate::guide::{KeyPoint, Parameterization, Pose};
use serde::{Deserialize, Serialize};

mod blend;
mod encoding;
mod export;
mod guides;
mod library;
mod plant;
mod recordings;
mod robot;
mod ws;
pub use blend::{
    BlendMode, BlendParams, BlendState, DEFAULT_HYSTERESIS_M, DEFAULT_SIGMA_M, DEFAULT_TANK_MAX_J,
    GuideSelector, GuideWeight, MAX_GUIDES, SetGuidesRequest,
};
pub use encoding::{BinaryFrameError, FrameEncoding, decode_binary, encode_binary};
pub use export::{ExportKeyPoint, GUIDE_EXPORT_FORMAT, GUIDE_EXPORT_FORMAT_VERSION, GuideExport};
pub use guides::{
    Change, CreateGuide, GuideMetrics, GuideSamplePoint, GuideSamples, GuideSource, GuideSummary,
    GuideVersion, InsertKeyPoint, RefineOrientationRequest, RefineRequest, RevertRequest,
    VersionSummary,
};
pub use library::{
    ClusterDecision, ClusterOutcome, DEFAULT_MERGE_THRESHOLD_M, FinishReply, GuideDistance,
    Library, LibraryRequest,
};
pub use plant::{BridgeCommandKind, BridgeEndpoint, BridgeStatus, PlantKind};
pub use recordings::{
    ActiveRecording, SessionRecordingInfo, SessionRecordingStatus, SessionRecordingStop,
    StartSessionRecording,
};
pub use robot::{
    Board, ReferenceSample, RobotDescription, RobotInfo, RobotJoint, RobotShape, Scenario,
    ScenarioSummary,
};
pub use ws::{ClientMessage, ServerMessage};

/// Version of the WebSocket protocol; sent in the `hello` frame.
pub const PROTOCOL_VERSION: u32 = 1;

/// Controller mode (docs/architecture.md §4).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// Gravity compensation only (the paper's One Shot teaching).
    #[default]
    Free,
    /// 6D guide.
    Guided,
    /// Position constrained to the guide, orientation free (phase 2 of Sec. 7.4).
    GuidedTranslation,
    /// Guide force scaled by β(Y), zero beyond d_max (refinement, Sec. 7.1).
    Soft,
}

impl Mode {
    /// The wire name.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Free => "free",
            Self::Guided => "guided",
            Self::GuidedTranslation => "guided_translation",
            Self::Soft => "soft",
        }
    }
}

/// Session clock.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum ClockKind {
    /// 1 kHz on a real-time thread.
    #[default]
    Realtime,
    /// Stepped on request (`POST …/step`), deterministic.
    Manual,
    /// External plants only: each state the bridge receives runs exactly one tick
    /// (deterministic, for simulators and tests).
    Lockstep,
}

/// Controller gains and limits of a session. Defaults are the paper's (Sec. 8.1).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(default, deny_unknown_fields)]
pub struct Gains {
    /// K diagonal: N/m (x, y, z), then N·m/rad (rx, ry, rz).
    #[cfg_attr(feature = "openapi", schema(min_items = 6, max_items = 6))]
    pub stiffness: [f64; 6],
    /// B diagonal: N·s/m, then N·m·s/rad.
    #[cfg_attr(feature = "openapi", schema(min_items = 6, max_items = 6))]
    pub damping: [f64; 6],
    /// K_s of the virtual stops, N/m (per metre of s).
    pub vm_stiffness: f64,
    /// B_s of the virtual mechanism, N·s/m.
    pub vm_damping: f64,
    /// d_max of the soft guide, m (L-weighted distance at which β reaches 0).
    pub d_max_m: f64,
    /// L used by the controller's pose distance (soft guide), m.
    pub lever_arm_m: f64,
    /// Saturation of the guide force |f|, N.
    pub max_force_n: f64,
    /// Saturation of the guide torque |τ|, N·m.
    pub max_torque_n_m: f64,
    /// Damping added above 90 % of a joint's speed limit, N·m·s/rad.
    pub joint_speed_damping_n_m_s_per_rad: f64,
}

impl Default for Gains {
    fn default() -> Self {
        Self {
            stiffness: [10_000.0, 10_000.0, 10_000.0, 3_000.0, 3_000.0, 3_000.0],
            damping: [150.0, 150.0, 150.0, 30.0, 30.0, 30.0],
            vm_stiffness: 5_000.0,
            vm_damping: 5.0,
            d_max_m: 0.01,
            lever_arm_m: 0.1,
            max_force_n: 200.0,
            max_torque_n_m: 20.0,
            joint_speed_damping_n_m_s_per_rad: 100.0,
        }
    }
}

impl Gains {
    /// Checks every value; returns the offending field.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        let pos = |field: &'static str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err((field, format!("must be a finite number > 0, got {v}")))
            }
        };
        let nonneg = |field: &'static str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err((field, format!("must be a finite number ≥ 0, got {v}")))
            }
        };
        for v in self.stiffness {
            nonneg("gains.stiffness", v)?;
        }
        for v in self.damping {
            nonneg("gains.damping", v)?;
        }
        nonneg("gains.vm_stiffness", self.vm_stiffness)?;
        pos("gains.vm_damping", self.vm_damping)?;
        pos("gains.d_max_m", self.d_max_m)?;
        pos("gains.lever_arm_m", self.lever_arm_m)?;
        pos("gains.max_force_n", self.max_force_n)?;
        pos("gains.max_torque_n_m", self.max_torque_n_m)?;
        nonneg(
            "gains.joint_speed_damping_n_m_s_per_rad",
            self.joint_speed_damping_n_m_s_per_rad,
        )
    }
}

/// The operator's hand: a pose the tool is pulled towards by a spring (docs/architecture.md §4).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct HandPose {
    /// Hand position, world, m.
    #[cfg_attr(feature = "openapi", schema(min_items = 3, max_items = 3))]
    pub position: [f64; 3],
    /// Hand orientation `[w, x, y, z]`; when absent only the position is pulled.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[cfg_attr(feature = "openapi", schema(min_items = 4, max_items = 4))]
    pub orientation: Option<[f64; 4]>,
}

/// `PUT …/operator`: `{ "wrench": [6] }`, `{ "hand_pose": {…} }` or `{}` (release).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct OperatorInput {
    /// A direct wrench at the TCP `[f; τ]`, world, N and N·m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[cfg_attr(feature = "openapi", schema(min_items = 6, max_items = 6))]
    pub wrench: Option<[f64; 6]>,
    /// A hand pose (spring).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hand_pose: Option<HandPose>,
}

/// `{ id, version }` of a guide version.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct GuideRef {
    pub id: i64,
    pub version: u32,
}

/// The virtual mechanism's state.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct VmState {
    /// s_vm, m.
    pub s: f64,
    /// ṡ_vm, m/s.
    pub s_dot: f64,
    /// X_vm position, world, m.
    #[cfg_attr(feature = "openapi", schema(min_items = 3, max_items = 3))]
    pub position: [f64; 3],
    /// X_vm orientation `[w, x, y, z]`.
    #[cfg_attr(feature = "openapi", schema(min_items = 4, max_items = 4))]
    pub orientation: [f64; 4],
}

/// The operator's current action.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct OperatorState {
    /// Wrench the operator applies at the TCP `[f; τ]`, N, N·m.
    #[cfg_attr(feature = "openapi", schema(min_items = 6, max_items = 6))]
    pub wrench: [f64; 6],
    /// The hand pose, when a hand is holding the tool.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hand_pose: Option<HandPose>,
}

/// p50 / p99 / max of a histogram, µs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct Percentiles {
    pub p50: f64,
    pub p99: f64,
    pub max: f64,
}

/// Real-time statistics of a session.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct TickStats {
    pub ticks: u64,
    /// Ticks that started more than one period after their deadline.
    pub missed_deadlines: u64,
    /// Duration of a tick (commands, kinematics, controller, simulation step), µs.
    pub tick_us: Percentiles,
    /// Start of a tick after its deadline, µs.
    pub lateness_us: Percentiles,
}

/// What went wrong in the control loop.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum FaultKind {
    /// A command carried NaN/inf and was ignored.
    NonFiniteCommand,
    /// The controller produced a non-finite value; the tick fell back to gravity compensation.
    NonFiniteOutput,
    /// The simulation state became non-finite; the arm was reset to its last finite state.
    NonFiniteState,
    /// A guide could not be attached (e.g. no pose to project).
    GuideRejected,
    /// The command queue was full and a command was dropped.
    CommandQueueFull,
    /// External plant: no state for `bridge_timeout_ms`; commands carry `hold`.
    BridgeTimeout,
    /// External plant: states resumed after a timeout (not a fault: the recovery event).
    BridgeResumed,
}

/// A fault event.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct Fault {
    pub tick: u64,
    pub kind: FaultKind,
}

/// A pose on the wire.
pub type WirePose = Pose;

/// The session state snapshot (REST `GET /api/v1/sessions/{id}` and the WS `state` frames).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct SessionState {
    pub id: String,
    pub mode: Mode,
    pub clock: ClockKind,
    pub guide: Option<GuideRef>,
    pub tick: u64,
    pub time_s: f64,
    /// The session's robot (`GET /api/v1/robots/{name}`).
    #[serde(default)]
    pub robot: String,
    /// Joint angles, rad (one per joint of the robot: 6 or 7).
    pub q: Vec<f64>,
    /// Joint speeds, rad/s.
    pub dq: Vec<f64>,
    /// TCP pose, world_from_tool.
    pub tool: WirePose,
    /// TCP twist `[v; ω]`, world.
    #[cfg_attr(feature = "openapi", schema(min_items = 6, max_items = 6))]
    pub tool_twist: [f64; 6],
    pub vm: Option<VmState>,
    /// The guide's wrench on the tool `[f; τ]`, world, N, N·m.
    #[cfg_attr(feature = "openapi", schema(min_items = 6, max_items = 6))]
    pub force: [f64; 6],
    /// Soft-guide scale β ∈ [0, 1] (1 outside `soft` mode when guided, 0 in `free`).
    pub beta: f64,
    /// True while `guided`/`guided_translation` is still bringing the tool to the guide, with
    /// the approach's capped force (≤ 30 N, ≤ 3 N·m, ≤ 0.25 m/s; docs/architecture.md §4).
    #[serde(default)]
    pub approaching: bool,
    pub operator: OperatorState,
    pub stats: TickStats,
    /// Faults since the session started (most recent last, at most 16 kept).
    pub faults: Vec<Fault>,
    /// Total faults since the session started.
    pub fault_count: u64,
    /// world_from_link of the moving links, one per joint (for drawing the arm).
    pub links: Vec<WirePose>,
    /// The recording in progress, if any.
    pub recording: Option<RecordingState>,
    /// Metrics of the session's guide against its scenario, if the session has one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub metrics: Option<GuideMetrics>,
    /// The session's plant.
    #[serde(default)]
    pub plant: PlantKind,
    /// The bridge of an external plant: its client, counters and hold state.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bridge: Option<BridgeStatus>,
    /// The MCAP session recording in progress, if any (docs/recordings.md).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub session_recording: Option<ActiveRecording>,
    /// The guides the session follows and their weights (docs/blending.md); absent without
    /// a guide.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub blend: Option<BlendState>,
}

/// What a recording is for (paper Sec. 7.4).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum RecordingKind {
    /// Phase 1 / One Shot: each record adds the tool pose as a key point (`free` mode).
    KeyPoints,
    /// Phase 2: each record teaches the orientation at s_vm (`guided_translation`).
    Orientation,
    /// Refinement: a new portion recorded off the guide (`soft`).
    Portion,
}

/// A recording in progress.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct RecordingState {
    pub kind: RecordingKind,
    /// Recorded poses (for `orientation`, the tool pose at each record).
    pub points: Vec<KeyPoint>,
    /// s_vm at each record (`orientation` recordings).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub s: Vec<f64>,
    /// Session time of the first record, s.
    pub started_at_s: Option<f64>,
    /// Continuous sampling period, s (none: on demand).
    pub sample_period_s: Option<f64>,
    /// True while continuous samples are being taken (stopped by `…/record/stop`, by the
    /// operator letting go, or by finish/cancel; `record` with a period starts it again).
    /// Sampled poses are decimated into key points at finish (docs/guide-math.md).
    #[serde(default)]
    pub sampling: bool,
}

/// `POST …/record` body (all optional).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct RecordRequest {
    /// Overrides the kind that the mode implies.
    #[serde(default)]
    pub kind: Option<RecordingKind>,
    /// Start continuous sampling at this period (s) instead of recording one pose.
    #[serde(default)]
    pub sample_period_s: Option<f64>,
}

/// `POST …/record/finish` body (all optional).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct FinishRequest {
    /// Name of a new guide (phase 1 without a session guide).
    #[serde(default)]
    pub name: Option<String>,
    /// Parameterization of a new guide.
    #[serde(default)]
    pub parameterization: Option<Parameterization>,
    /// Lever arm of a new guide, m.
    #[serde(default)]
    pub lever_arm_m: Option<f64>,
    /// α_1 = α_2 of a refinement (default 3).
    #[serde(default)]
    pub alpha: Option<f64>,
    /// Sec. 7.3 insertion threshold, m (default 0.01).
    #[serde(default)]
    pub insert_threshold_m: Option<f64>,
    /// Start a new guide even if the session has one.
    #[serde(default)]
    pub new_guide: bool,
    /// Cluster the demonstration into this library (docs/blending.md "Libraries"): it
    /// refines the library's nearest guide, or becomes a new guide of the library.
    #[serde(default)]
    pub library: Option<i64>,
}

/// `POST /api/v1/sessions`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct CreateSession {
    #[serde(default)]
    pub guide_id: Option<i64>,
    /// Version of `guide_id` (latest if absent).
    #[serde(default)]
    pub version: Option<u32>,
    #[serde(default)]
    pub clock: Option<ClockKind>,
    #[serde(default)]
    pub gains: Option<Gains>,
    #[serde(default)]
    pub mode: Option<Mode>,
    /// A built-in scenario (e.g. `contour`): sets the start pose and enables metrics.
    #[serde(default)]
    pub scenario: Option<String>,
    /// The robot (`GET /api/v1/robots`); the server's default (`ur5e`) if absent.
    #[serde(default)]
    pub robot: Option<String>,
    /// `rapier` (default) or `external`: the arm is a robot driver or simulator behind the
    /// UDP bridge (docs/bridge.md); the response then carries `bridge`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plant: Option<PlantKind>,
    /// External plants: what the bridge commands (`joint_torque` default).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub command: Option<BridgeCommandKind>,
    /// External plants: no state for this long gives `hold` commands (default 20, 1 ‥ 1000).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bridge_timeout_ms: Option<u32>,
    /// Several servers on one store (docs/cluster.md): the id of the instance to run the
    /// session on (`GET /api/v1/instances`); the least loaded live one if absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub instance: Option<String>,
}

/// `POST /api/v1/sessions` response.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct SessionCreated {
    pub id: String,
    /// Bearer token for every mutating call on this session and WS control messages.
    pub operator_token: String,
    pub state: SessionState,
    /// External plants: the bridge endpoint and its token (returned once).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bridge: Option<BridgeEndpoint>,
    /// The session's WebSocket on the instance that runs it
    /// (`ws://HOST:PORT/api/v1/sessions/ID/ws`).
    #[serde(default)]
    pub ws_url: String,
    /// Id of the instance that runs it.
    #[serde(default)]
    pub instance: String,
}

/// `POST …/step`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct StepRequest {
    /// 1 ‥ 20 000 ticks of 1 ms (longer runs take several calls).
    #[cfg_attr(feature = "openapi", schema(minimum = 1, maximum = 20_000))]
    pub ticks: u64,
}

/// `PUT …/mode`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct ModeRequest {
    pub mode: Mode,
}

/// `PUT …/guide`: attach or hot-swap (`guide_id` null detaches).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct AttachGuide {
    pub guide_id: Option<i64>,
    #[serde(default)]
    pub version: Option<u32>,
}

/// `POST …/reset`: put the arm at rest in a configuration (default: the scenario's or home).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct ResetRequest {
    /// One angle per joint of the session's robot, rad.
    #[serde(default)]
    pub q: Option<Vec<f64>>,
}

// ---------------------------------------------------------------------------------------------
// Reply types the viewer reads that had no shared type before (added with the viewer's typed
// REST client, `web/src/api/`). Wire formats are those the server already sends.
// ---------------------------------------------------------------------------------------------

/// One row of `GET /api/v1/sessions`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct SessionInfo {
    pub id: String,
    pub clock: ClockKind,
    pub mode: Mode,
    /// The session's guide version, if any.
    pub guide: Option<GuideRef>,
    /// Ticks run (for a session on another instance: as of its last summary, ≤ 1 s old).
    pub tick: u64,
    /// The session's scenario (`GET /api/v1/scenarios/{name}`), if any.
    pub scenario: Option<String>,
    /// Id of the instance that runs the session (docs/cluster.md).
    #[serde(default)]
    pub instance: String,
    /// The session's WebSocket on that instance: where a viewer connects.
    #[serde(default)]
    pub ws_url: String,
}

/// One row of `GET /api/v1/instances`: a live server of the cluster.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct InstanceInfo {
    /// `--instance-id` (default: its advertised URL).
    pub id: String,
    /// Its public base URL (`--advertise-url`).
    pub url: String,
    /// Live sessions it runs (as of its last heartbeat, ≤ 1 s old; exact for the instance
    /// that answers).
    pub sessions: u32,
    /// Whether it is the instance that answered.
    pub this: bool,
}

/// The body of every REST error: `{ "error": { "code", "message", "details"? } }`, as far as
/// a client reads it (`details`, a JSON object that names the offending field, is left out;
/// the server's `ErrorBody` documents it).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ErrorReply {
    pub error: ErrorReplyDetail,
}

/// `{ code, message }` of an [`ErrorReply`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ErrorReplyDetail {
    /// Machine-readable, e.g. `stale_version`, `invalid_field`.
    pub code: String,
    /// For people.
    pub message: String,
}
