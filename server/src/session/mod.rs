//! Sessions as the server sees them (docs/architecture.md, "Domain"): the real-time core's
//! handle, the operator token, the attached guide version, the teaching state and the state
//! frames. A session knows nothing of HTTP; its operations return [`SessionError`].

mod cluster;
mod error;
mod manager;
mod operator;
mod persist;
mod recording;
mod set;

pub use cluster::{Cluster, ClusterError, Placement, Whereabouts, ws_url};
pub use error::SessionError;
pub use manager::{ExternalSpec, NewSession, SessionManager};
pub use operator::{
    MAX_HAND_POSITION_M, MAX_OPERATOR_WRENCH, check_configuration, operator_action,
};
pub use persist::{Instance, LEASE_MS, Persistence, RestoreError, RestoreReport, SAVE_PERIOD};
pub use recording::Recording;
pub use set::{GuideSetState, SetMember};

use crate::auth::{AuthError, tokens_equal};
use crate::control::ActiveGuide;
use crate::robot::JointArray;
use crate::robot::catalogue::RobotEntry;
use crate::rt::{Command, ManualClock, SessionShared, Snapshot, Worker};
use crate::scenario::ScenarioDef;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use tokio::sync::broadcast;
use vguide_shared::protocol::{
    ClockKind, FrameEncoding, Gains, GuideMetrics, GuideRef, GuideVersion, Mode, OperatorState,
    PlantKind, RecordingState, ServerMessage, SessionState, VmState, encode_binary,
};
use vguide_shared::{KeyPoint, quat};

/// The Unix time, ms, unsigned (activity stamps).
pub(crate) fn unix_ms() -> u64 {
    crate::storage::now_unix_ms().max(0) as u64
}

/// On-demand records closer than this (coupled distance, m) to the previous one are rejected;
/// continuous samples closer than this to the last kept one are skipped.
pub const MIN_RECORD_SPACING_M: f64 = 0.002;
/// Most ticks one `step` call may run: 20 simulated seconds, ~0.25 s of CPU at the tick's
/// ~12 µs (issue 12 finding 8: 20 abandoned 600 000-tick steps kept two cores busy for 74 s;
/// a longer run is several calls, each cheap to abandon).
pub const MAX_STEP_TICKS: u64 = 20_000;

/// What a state frame shows of the guide set (none without a set).
fn blend_state(b: &crate::rt::BlendSnapshot) -> Option<vguide_shared::protocol::BlendState> {
    let guides: Vec<_> = b
        .guides
        .iter()
        .flatten()
        .map(|g| vguide_shared::protocol::GuideWeight {
            id: g.guide.id,
            version: g.guide.version,
            s: g.s,
            weight: g.weight,
            distance_m: g.distance_m,
        })
        .collect();
    // A single guide (`PUT …/guide`, or a one-guide `single` set) shows no `blend`.
    let is_set = guides.len() > 1 || b.params.blend != vguide_shared::protocol::BlendMode::Single;
    (is_set && !guides.is_empty()).then(|| vguide_shared::protocol::BlendState {
        params: b.params,
        followed: b.followed.min(guides.len() - 1),
        guides,
        tank_j: b.tank_j,
    })
}

/// A guide version with its built spline, as a session holds it: the version object for
/// clients and the [`ActiveGuide`] the real-time core follows. Built once per version (the
/// guides module caches them).
#[derive(Clone, Debug)]
pub struct BuiltGuide {
    pub version: Arc<GuideVersion>,
    pub active: Arc<ActiveGuide>,
}

impl BuiltGuide {
    /// `(id, version)`.
    pub fn key(&self) -> (i64, u32) {
        (self.version.id, self.version.version)
    }
}

/// The teaching state of a session (behind an async mutex: one teaching call at a time).
#[derive(Debug, Default)]
pub struct Teach {
    /// The attached guide version.
    pub guide: Option<BuiltGuide>,
    /// Follow new versions of the attached guide (false when a version was pinned).
    pub follow_latest: bool,
    pub recording: Option<Recording>,
    /// The guide set, when the session follows several guides (`guide` is then the member
    /// the operator followed when the recording started, docs/blending.md "Teaching").
    pub set: Option<GuideSetState>,
}

impl Teach {
    /// The lever arm in effect: the attached guide's, else the default.
    pub fn lever_arm_m(&self) -> f64 {
        self.guide
            .as_ref()
            .map_or(vguide_shared::guide::DEFAULT_LEVER_ARM_M, |g| {
                g.version.lever_arm_m
            })
    }
}

/// One session.
pub struct Session {
    pub id: String,
    /// False while a restored session is still being set up (guide attached, first state
    /// settled): [`SessionManager::get`] does not hand it out until [`SessionManager::publish`].
    pub(crate) ready: std::sync::atomic::AtomicBool,
    /// SHA-256 of the operator token, lowercase hex: all the server keeps of it, in memory and
    /// in the store (so a restored session accepts the same token).
    token_sha256: String,
    pub clock: ClockKind,
    pub shared: Arc<SessionShared>,
    manual: Option<Arc<Mutex<Worker<ManualClock>>>>,
    pub teach: tokio::sync::Mutex<Teach>,
    /// What frames show of `teach` (kept in step by the teaching calls).
    views: Mutex<Views>,
    revision: AtomicU64,
    /// The last state frame in each encoding: (tick, revision, bytes), JSON then binary.
    frame_cache: [Mutex<Option<(u64, u64, bytes::Bytes)>>; 2],
    pub events: broadcast::Sender<ServerMessage>,
    pub scenario: Option<Arc<ScenarioDef>>,
    /// Whether its recordings may write guides ([`NewSession::guide_writer`]).
    pub guide_writer: bool,
    /// When the operator last did something (Unix ms): idle expiry (docs/architecture.md §9).
    pub last_active_unix_ms: AtomicU64,
    /// Where resets go: the scenario's start, else the robot's home.
    pub start_q: JointArray,
    /// The session's robot.
    pub robot: Arc<RobotEntry>,
    /// The bridge of an external plant (none: vguide's Rapier arm).
    pub bridge: Option<crate::bridge::Bridge>,
}

#[derive(Default)]
struct Views {
    recording: Option<RecordingState>,
    metrics: Option<GuideMetrics>,
    /// Mirrors of what the persisted summary needs without waiting for `teach` or the core.
    follow_latest: bool,
    gains: Gains,
    /// The guide version last attached (the core's snapshot shows it a tick or more later).
    guide: Option<GuideRef>,
    /// The guide set, if the session has one, as the summary stores it.
    stored_set: Option<crate::storage::StoredGuideSet>,
    /// The MCAP recording in progress (set by [`crate::recorder`]).
    session_recording: Option<vguide_shared::protocol::ActiveRecording>,
}

/// Who a session is: its id and the hash of its operator token ([`Identity::fresh`] makes a
/// new one and hands out the token once; a restored session keeps the stored pair).
#[derive(Clone, Debug)]
pub struct Identity {
    pub id: String,
    pub token_sha256: String,
}

impl Identity {
    /// A new random id and operator token; the token is returned once, never stored.
    pub fn fresh() -> (Self, String) {
        let token = crate::auth::random_hex(32);
        let me = Self {
            id: crate::auth::random_hex(16),
            token_sha256: crate::storage::token_sha256(&token),
        };
        (me, token)
    }
}

/// What a token allows on a session's WebSocket.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Access {
    Operator,
    Observer,
}

impl Session {
    /// The operator check: the session's token, else 401-like (none) or 403-like (wrong).
    pub fn authorize(&self, bearer: Option<&str>) -> Result<(), AuthError> {
        match bearer {
            None => Err(AuthError::MissingOperatorToken),
            Some(t) if self.token_matches(t) => {
                self.touch();
                Ok(())
            }
            Some(_) => Err(AuthError::WrongOperatorToken),
        }
    }

    /// Notes operator activity now (every authorized call, every operator WebSocket message).
    pub fn touch(&self) {
        self.last_active_unix_ms.store(unix_ms(), Ordering::Relaxed);
    }

    /// How long the session has been idle at `now_ms`; `None` while a WebSocket viewer is
    /// connected (someone is watching: not idle).
    pub fn idle_for_ms(&self, now_ms: u64) -> Option<u64> {
        if self.events.receiver_count() > 0 {
            return None;
        }
        Some(now_ms.saturating_sub(self.last_active_unix_ms.load(Ordering::Relaxed)))
    }

    /// Access level of a token (for WebSockets, where observers are allowed).
    pub fn access(&self, token: Option<&str>) -> Access {
        match token {
            Some(t) if self.token_matches(t) => Access::Operator,
            _ => Access::Observer,
        }
    }

    /// Constant-time comparison of the token's hash with the session's.
    fn token_matches(&self, token: &str) -> bool {
        tokens_equal(&crate::storage::token_sha256(token), &self.token_sha256)
    }

    /// SHA-256 of the operator token (what the persisted summary keeps).
    pub fn token_sha256(&self) -> &str {
        &self.token_sha256
    }

    /// Changes the controller gains (validated by the caller) and remembers them for the
    /// persisted summary.
    pub async fn set_gains(&self, gains: Gains) -> Result<(), SessionError> {
        self.command(Command::SetGains(gains)).await?;
        self.views.lock().unwrap_or_else(|p| p.into_inner()).gains = gains;
        Ok(())
    }

    /// The gains in effect and whether the session follows its guide's new versions.
    pub fn gains_and_follow(&self) -> (Gains, bool) {
        let v = self.views.lock().unwrap_or_else(|p| p.into_inner());
        (v.gains, v.follow_latest)
    }

    /// The guide version last attached, as soon as it is sent to the core.
    pub fn attached_guide(&self) -> Option<GuideRef> {
        self.views.lock().unwrap_or_else(|p| p.into_inner()).guide
    }

    /// Queues a command for the real-time core.
    pub fn send(&self, cmd: Command) -> Result<(), SessionError> {
        self.shared.send(cmd).map_err(|_| SessionError::QueueFull)
    }

    pub fn snapshot(&self) -> Snapshot {
        self.shared.snapshot()
    }

    /// Steps a manual-clock session by `ticks` (off the async threads).
    pub async fn step(&self, ticks: u64) -> Result<Snapshot, SessionError> {
        let Some(worker) = self.manual.clone() else {
            return Err(SessionError::NotManual);
        };
        if ticks == 0 || ticks > MAX_STEP_TICKS {
            return Err(SessionError::invalid(
                "ticks",
                format!("must be within 1 ‥ {MAX_STEP_TICKS}"),
            ));
        }
        let snap = tokio::task::spawn_blocking(move || {
            let mut w = worker.lock().unwrap_or_else(|p| p.into_inner());
            for _ in 0..ticks {
                w.run_period();
            }
            *w.sessions()[0].last()
        })
        .await
        .map_err(|e| SessionError::StepFailed(e.to_string()))?;
        self.absorb_samples().await;
        Ok(snap)
    }

    /// Lets queued commands take effect before answering: a manual session runs one tick, a
    /// real-time one is waited for (≤ 100 ms) until it has run them. A lockstep session ticks
    /// only when its plant sends a state (docs/bridge.md "Clocking"): its commands take effect
    /// at the next one, and nothing is waited for.
    pub async fn settle(&self) -> Result<(), SessionError> {
        match self.clock {
            ClockKind::Manual => {
                self.step(1).await?;
                return Ok(());
            }
            ClockKind::Lockstep => return Ok(()),
            ClockKind::Realtime => {}
        }
        // A real-time core drains its commands at the start of a tick: once two more ticks
        // are published, what was queued before shows in the snapshot (what answers and the
        // stored summary read). Bounded, in case the loop is stalled or stopping.
        let t0 = self.snapshot().tick;
        let deadline = tokio::time::Instant::now() + std::time::Duration::from_millis(100);
        while self.snapshot().tick < t0 + 2 && tokio::time::Instant::now() < deadline {
            tokio::time::sleep(std::time::Duration::from_millis(1)).await;
        }
        Ok(())
    }

    /// Queues a command and lets it take effect ([`Self::settle`]).
    pub async fn command(&self, cmd: Command) -> Result<(), SessionError> {
        self.send(cmd)?;
        self.settle().await
    }

    /// The current state, continuous-recording samples absorbed first.
    pub async fn current_state(&self) -> SessionState {
        self.absorb_samples().await;
        self.state(&self.snapshot())
    }

    /// Moves continuous-recording samples from the real-time queue into the recording.
    pub async fn absorb_samples(&self) {
        let mut buf = Vec::new();
        self.shared.drain_samples(&mut buf);
        if buf.is_empty() {
            return;
        }
        let time_s = self.snapshot().time_s;
        let mut teach = self.teach.lock().await;
        let lever = teach.lever_arm_m();
        if let Some(rec) = teach.recording.as_mut() {
            rec.extend_samples(&buf, lever, time_s);
        }
        self.publish_recording(&teach);
    }

    /// Updates what frames show of the recording and tells WebSocket clients.
    pub fn publish_recording(&self, teach: &Teach) {
        let view = teach.recording.as_ref().map(Recording::view);
        self.views
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .recording = view.clone();
        self.revision.fetch_add(1, Ordering::Relaxed);
        let _ = self
            .events
            .send(ServerMessage::RecordingChanged { recording: view });
    }

    /// Recomputes the scenario metrics (paper Sec. 8.3) shown in frames for `guide` (none
    /// without a scenario or a guide).
    pub fn refresh_metrics(&self, guide: Option<&BuiltGuide>) {
        let m = match (&self.scenario, guide) {
            (Some(sc), Some(g)) => Some(sc.metrics(&g.active.spline, g.version.programming_time_s)),
            _ => None,
        };
        self.views.lock().unwrap_or_else(|p| p.into_inner()).metrics = m;
        self.revision.fetch_add(1, Ordering::Relaxed);
    }

    /// Attaches (or hot-swaps to) a guide version; `follow` makes the session follow new
    /// versions of that guide. Tells WebSocket clients and refreshes the metrics.
    pub fn attach(
        &self,
        teach: &mut Teach,
        guide: Option<BuiltGuide>,
        follow: bool,
    ) -> Result<(), SessionError> {
        self.send(Command::SetGuide(guide.as_ref().map(|g| g.active.clone())))?;
        teach.follow_latest = follow && guide.is_some();
        teach.set = None;
        {
            let mut v = self.views.lock().unwrap_or_else(|p| p.into_inner());
            v.stored_set = None;
            v.follow_latest = teach.follow_latest;
            v.guide = guide.as_ref().map(|g| g.active.guide);
        }
        let _ = self.events.send(ServerMessage::GuideChanged {
            guide: guide.as_ref().map(|g| (*g.version).clone()),
        });
        self.refresh_metrics(guide.as_ref());
        teach.guide = guide;
        Ok(())
    }

    /// Shows (or clears) the MCAP recording in progress in the state frames.
    pub fn set_session_recording(&self, r: Option<vguide_shared::protocol::ActiveRecording>) {
        self.views
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .session_recording = r;
        self.revision.fetch_add(1, Ordering::Relaxed);
    }

    /// The session state (REST and WebSocket frames share it) from a real-time snapshot.
    pub fn state(&self, snap: &Snapshot) -> SessionState {
        let views = self.views.lock().unwrap_or_else(|p| p.into_inner());
        let tool = snap.tool_pose();
        let n = self.robot.model.dof();
        SessionState {
            id: self.id.clone(),
            mode: snap.mode,
            clock: self.clock,
            guide: snap.guide,
            tick: snap.tick,
            time_s: snap.time_s,
            robot: self.robot.name.clone(),
            q: snap.q[..n].to_vec(),
            dq: snap.dq[..n].to_vec(),
            tool,
            tool_twist: snap.tool_twist,
            vm: snap.vm.map(|vm| VmState {
                s: vm.s,
                s_dot: vm.s_dot,
                position: vm.position.into(),
                orientation: quat::to_wxyz(&vm.orientation),
            }),
            force: snap.force,
            beta: snap.beta,
            approaching: snap.approaching,
            operator: OperatorState {
                wrench: snap.operator_wrench,
                hand_pose: snap.hand,
            },
            stats: snap.stats,
            faults: snap.fault_list(),
            fault_count: snap.fault_count,
            links: snap.world_from_link[..n]
                .iter()
                .map(|t| KeyPoint::new(t.translation.vector, *t.rotation.quaternion()))
                .collect(),
            recording: views.recording.clone(),
            metrics: views.metrics,
            plant: if self.bridge.is_some() {
                PlantKind::External
            } else {
                PlantKind::Rapier
            },
            bridge: self.bridge.as_ref().map(crate::bridge::Bridge::status),
            session_recording: views.session_recording.clone(),
            blend: blend_state(&snap.blend),
        }
    }

    /// The current state as a WebSocket `state` frame in `encoding` (JSON text, or MessagePack
    /// for `binary`: docs/architecture.md §6), serialized once per tick and encoding and
    /// shared by every viewer of the session.
    pub fn state_frame(&self, encoding: FrameEncoding) -> bytes::Bytes {
        let snap = self.snapshot();
        let rev = self.revision.load(Ordering::Relaxed);
        let slot = &self.frame_cache[encoding as usize];
        let mut cache = slot.lock().unwrap_or_else(|p| p.into_inner());
        if let Some((tick, r, frame)) = cache.as_ref()
            && *tick == snap.tick
            && *r == rev
        {
            return frame.clone();
        }
        let server_time_ms = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0.0, |d| d.as_secs_f64() * 1e3);
        let msg = ServerMessage::State {
            state: self.state(&snap),
            server_time_ms,
        };
        let frame = match encoding {
            FrameEncoding::Json => serde_json::to_vec(&msg).map_err(|e| e.to_string()),
            FrameEncoding::Binary => encode_binary(&msg).map_err(|e| e.to_string()),
        };
        let frame = bytes::Bytes::from(frame.unwrap_or_else(|e| {
            // Never expected (the state is plain data); the viewer shows the error.
            let err = ServerMessage::Error {
                code: "internal".into(),
                message: e,
            };
            match encoding {
                FrameEncoding::Json => serde_json::to_vec(&err).unwrap_or_default(),
                FrameEncoding::Binary => encode_binary(&err).unwrap_or_default(),
            }
        }));
        *cache = Some((snap.tick, rev, frame.clone()));
        frame
    }

    /// Current mode (from the real-time core).
    pub fn mode(&self) -> Mode {
        self.snapshot().mode
    }

    /// The guide attached in the real-time core.
    pub fn rt_guide(&self) -> Option<GuideRef> {
        self.snapshot().guide
    }
}
