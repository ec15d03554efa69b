//! The server's sessions: creation (a real-time core on a worker, or a manual worker of its
//! own), lookup, removal.

use super::{Identity, Session, SessionError, Teach, Views};
use crate::bridge::{Bridge, BridgeClock, BridgeConfig};
use crate::robot::JointArray;
use crate::robot::catalogue::RobotEntry;
use crate::rt::{Command, ManualClock, Runtime, SessionCore, SessionShared, Worker};
use crate::scenario::ScenarioDef;
use std::collections::HashMap;
use std::sync::atomic::AtomicU64;
use std::sync::{Arc, Mutex, RwLock};
use tokio::sync::broadcast;
use vguide_shared::protocol::{BridgeCommandKind, ClockKind, Gains, Mode};

/// All sessions of the server.
pub struct SessionManager {
    sessions: RwLock<HashMap<String, Arc<Session>>>,
    max_sessions: usize,
    runtime: Runtime,
    /// Sessions without an operator command and without a viewer for this long end
    /// (`--session-idle-s`; `None`: never).
    idle_limit_ms: Option<u64>,
    /// Where external plants' bridge sockets listen (`--bridge-bind`).
    bridge_ip: std::net::IpAddr,
}

/// An external plant behind the bridge (docs/bridge.md).
#[derive(Clone, Copy, Debug)]
pub struct ExternalSpec {
    pub command: BridgeCommandKind,
    pub timeout_ms: u32,
    /// The bridge token (the caller hands its hex form to the client once).
    pub token: [u8; vguide_shared::bridge::TOKEN_BYTES],
}

/// How to create a session.
pub struct NewSession {
    pub clock: ClockKind,
    pub gains: Gains,
    pub mode: Mode,
    pub scenario: Option<Arc<ScenarioDef>>,
    /// Id and token hash ([`Identity::fresh`] for a new session, the stored pair on restore).
    pub identity: Identity,
    /// Where the arm starts, if not at the scenario's (or the robot's) start configuration:
    /// a restored session resumes where it was. Resets still go to the start configuration.
    pub initial_q: Option<JointArray>,
    /// The robot (its catalogue entry).
    pub robot: Arc<RobotEntry>,
    /// Whether finishing a recording may write guides (docs/architecture.md §11: created with
    /// the API token, or the server has none).
    pub guide_writer: bool,
    /// `Some`: the arm is an external plant behind the bridge, not vguide's Rapier arm.
    pub external: Option<ExternalSpec>,
    /// Not handed out by [`SessionManager::get`] until [`SessionManager::publish`] (a restore
    /// sets the session up first).
    pub hidden: bool,
}

impl SessionManager {
    /// Starts `workers` real-time worker threads.
    pub fn new(max_sessions: usize, workers: usize) -> std::io::Result<Self> {
        Ok(Self {
            sessions: RwLock::new(HashMap::new()),
            max_sessions,
            runtime: Runtime::start(workers, max_sessions)?,
            idle_limit_ms: None,
            bridge_ip: std::net::Ipv4Addr::LOCALHOST.into(),
        })
    }

    /// Where external plants' bridge sockets listen.
    pub fn with_bridge_ip(mut self, ip: std::net::IpAddr) -> Self {
        self.bridge_ip = ip;
        self
    }

    /// Ends sessions idle for `limit_s` seconds ([`Self::idle_sessions`]); 0 turns it off.
    pub fn with_idle_limit(mut self, limit_s: u64) -> Self {
        self.idle_limit_ms = (limit_s > 0).then(|| limit_s.saturating_mul(1000));
        self
    }

    /// The sessions idle past the limit at `now_ms` (Unix ms): no operator command for that
    /// long and no WebSocket viewer. The caller ends them (store first).
    pub fn idle_sessions(&self, now_ms: u64) -> Vec<(Arc<Session>, u64)> {
        let Some(limit) = self.idle_limit_ms else {
            return Vec::new();
        };
        self.list()
            .into_iter()
            .filter_map(|s| s.idle_for_ms(now_ms).map(|idle| (s, idle)))
            .filter(|(_, idle)| *idle >= limit)
            .collect()
    }

    /// Seconds until the idlest session ends, if idle expiry is on and one is idle.
    fn frees_in_s(&self, map: &HashMap<String, Arc<Session>>) -> Option<u64> {
        let limit = self.idle_limit_ms?;
        let now = super::unix_ms();
        map.values()
            .filter_map(|s| s.idle_for_ms(now))
            .max()
            .map(|idle| limit.saturating_sub(idle).div_ceil(1000).max(1))
    }

    /// A ready session (one being restored is not handed out yet).
    pub fn get(&self, id: &str) -> Result<Arc<Session>, SessionError> {
        self.sessions
            .read()
            .unwrap_or_else(|p| p.into_inner())
            .get(id)
            .filter(|s| s.ready.load(std::sync::atomic::Ordering::Acquire))
            .cloned()
            .ok_or_else(|| SessionError::NotFound { id: id.into() })
    }

    /// Hands out a session created with `hidden` (its set-up is done).
    pub fn publish(&self, s: &Session) {
        s.ready.store(true, std::sync::atomic::Ordering::Release);
    }

    /// Every session, by id.
    pub fn list(&self) -> Vec<Arc<Session>> {
        let mut v: Vec<_> = self
            .sessions
            .read()
            .unwrap_or_else(|p| p.into_inner())
            .values()
            .cloned()
            .collect();
        v.sort_by(|a, b| a.id.cmp(&b.id));
        v
    }

    pub fn len(&self) -> usize {
        self.sessions
            .read()
            .unwrap_or_else(|p| p.into_inner())
            .len()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Creates a session at rest in its start configuration.
    pub fn create(&self, new: NewSession) -> Result<Arc<Session>, SessionError> {
        let mut map = self.sessions.write().unwrap_or_else(|p| p.into_inner());
        if map.contains_key(&new.identity.id) {
            return Err(SessionError::AlreadyRunning {
                id: new.identity.id,
            });
        }
        if map.len() >= self.max_sessions {
            return Err(SessionError::TooManySessions {
                max: self.max_sessions,
                frees_in_s: self.frees_in_s(&map),
            });
        }
        if let Some(sc) = &new.scenario
            && sc.robot != new.robot.name
        {
            return Err(SessionError::invalid(
                "scenario",
                format!(
                    "scenario `{}` is laid out for robot `{}` (its board is in that arm's \
                     workspace), not `{}`",
                    sc.name, sc.robot, new.robot.name
                ),
            ));
        }
        let start_q = new
            .scenario
            .as_ref()
            .map_or(new.robot.home_q, |s| s.start_q);
        let q0 = new.initial_q.unwrap_or(start_q);
        let shared = SessionShared::new();
        let model = new.robot.model.clone();
        let core = Box::new(match &new.external {
            None => SessionCore::new(model, new.gains, q0, shared.clone()),
            Some(x) => SessionCore::new_external(model, new.gains, q0, shared.clone(), x.command),
        });
        shared
            .send(Command::SetMode(new.mode))
            .map_err(|_| SessionError::QueueFull)?;
        let (manual, bridge) = self.place(core, new.clock, new.external)?;
        let (events, _) = broadcast::channel(256);
        let session = Arc::new(Session {
            ready: std::sync::atomic::AtomicBool::new(!new.hidden),
            id: new.identity.id,
            token_sha256: new.identity.token_sha256,
            clock: new.clock,
            shared,
            manual,
            teach: tokio::sync::Mutex::new(Teach::default()),
            views: Mutex::new(Views {
                gains: new.gains,
                ..Views::default()
            }),
            revision: AtomicU64::new(0),
            frame_cache: [Mutex::new(None), Mutex::new(None)],
            events,
            scenario: new.scenario,
            guide_writer: new.guide_writer,
            last_active_unix_ms: std::sync::atomic::AtomicU64::new(super::unix_ms()),
            start_q,
            robot: new.robot,
            bridge,
        });
        map.insert(session.id.clone(), session.clone());
        Ok(session)
    }

    /// Where a new core runs: a manual worker of its own, a real-time worker, or (external
    /// plants) a bridge thread of its own.
    #[allow(clippy::type_complexity)]
    fn place(
        &self,
        core: Box<SessionCore>,
        clock: ClockKind,
        external: Option<ExternalSpec>,
    ) -> Result<(Option<Arc<Mutex<Worker<ManualClock>>>>, Option<Bridge>), SessionError> {
        let bridge_clock = match (clock, external.is_some()) {
            (ClockKind::Manual, false) => {
                let mut w = Worker::new(ManualClock::default(), 1);
                w.push(core);
                return Ok((Some(Arc::new(Mutex::new(w))), None));
            }
            (ClockKind::Realtime, false) => {
                self.runtime
                    .add(core)
                    .map_err(|_| SessionError::RuntimeFull)?;
                return Ok((None, None));
            }
            (ClockKind::Lockstep, false) => {
                return Err(SessionError::invalid(
                    "clock",
                    "`lockstep` ticks on the states of an external plant: it needs \
                     `plant: external`",
                ));
            }
            (ClockKind::Manual, true) => {
                return Err(SessionError::invalid(
                    "clock",
                    "an external plant runs on `realtime` or `lockstep`, not `manual`",
                ));
            }
            (ClockKind::Realtime, true) => BridgeClock::Realtime,
            (ClockKind::Lockstep, true) => BridgeClock::Lockstep,
        };
        let x = external.expect("matched above");
        let bridge = Bridge::spawn(
            core,
            BridgeConfig {
                bind_ip: self.bridge_ip,
                clock: bridge_clock,
                command: x.command,
                timeout_ms: x.timeout_ms,
                token: x.token,
            },
        )
        .map_err(|e| SessionError::BridgeUnavailable(e.to_string()))?;
        Ok((None, Some(bridge)))
    }

    /// Removes a session and stops its real-time core.
    pub fn remove(&self, id: &str) -> Option<Arc<Session>> {
        let s = self
            .sessions
            .write()
            .unwrap_or_else(|p| p.into_inner())
            .remove(id)?;
        s.shared.request_stop();
        Some(s)
    }

    /// Sessions whose attached guide, or a guide of whose set, is guide `id` (the caller
    /// checks whether they follow new versions).
    pub fn with_guide(&self, id: i64) -> Vec<Arc<Session>> {
        self.list()
            .into_iter()
            .filter(|s| s.uses_guide(id))
            .collect()
    }

    /// Sessions per real-time worker.
    pub fn worker_loads(&self) -> Vec<usize> {
        self.runtime.loads()
    }

    /// Stops every session and the workers.
    pub fn shutdown(&self) {
        for s in self.list() {
            s.shared.request_stop();
        }
    }
}
