//! Session recordings (docs/recordings.md): a session's snapshots, guide versions and events
//! as an MCAP file that Foxglove, the `mcap` tools and vguide's replay can open. Knows nothing
//! of HTTP; returns [`RecorderError`].
//!
//! The 1 kHz loop only pushes every n-th snapshot into a bounded tap ([`crate::rt::RecordTap`]);
//! a writer thread per recording ([`writer`]) drains it and does all the file I/O. Files live in
//! one folder with a JSON listing entry beside each ([`store`]).

pub mod channels;
pub mod store;
pub mod writer;

use crate::rt::{Command, RecordTap};
use crate::session::Session;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use store::RecordingFiles;
use vguide_shared::protocol::{
    SessionRecordingInfo, SessionRecordingStatus, StartSessionRecording,
};

/// Default snapshots per second.
pub const DEFAULT_RATE_HZ: f64 = 100.0;

/// A recording operation failed.
#[derive(Debug, thiserror::Error)]
pub enum RecorderError {
    #[error("session {session} is already recording ({recording}): stop it first")]
    AlreadyRecording { session: String, recording: String },
    #[error("session {session} is not recording")]
    NotRecording { session: String },
    #[error("recording {id} not found")]
    NotFound { id: String },
    #[error("recording {id} is still being written: stop it first")]
    InProgress { id: String },
    #[error("{field}: {reason}")]
    Invalid { field: &'static str, reason: String },
    #[error(
        "the recordings folder holds {used_mb} MB of its {budget_mb} MB budget \
         (--recordings-budget-mb): delete recordings first"
    )]
    BudgetExhausted { used_mb: u64, budget_mb: u64 },
    #[error("recordings folder {dir}: {message}")]
    Io { dir: String, message: String },
}

struct Active {
    recording_id: String,
    live: Arc<writer::Live>,
}

impl Active {
    fn finished(&self) -> bool {
        self.live.done.borrow().is_some()
    }
}

/// The server's session recordings.
pub struct Recorders {
    dir: PathBuf,
    max_duration_s: f64,
    budget_bytes: u64,
    /// By session id.
    active: Mutex<HashMap<String, Active>>,
}

impl Recorders {
    /// Recordings in `dir` (created on the first recording), at most `max_duration_s` of
    /// session time each and `budget_mb` for all.
    pub fn new(dir: PathBuf, max_duration_s: u64, budget_mb: u64) -> Self {
        Self {
            dir,
            max_duration_s: max_duration_s.max(1) as f64,
            budget_bytes: budget_mb.saturating_mul(1 << 20),
            active: Mutex::new(HashMap::new()),
        }
    }

    /// The recordings folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    fn io(&self, e: impl std::fmt::Display) -> RecorderError {
        RecorderError::Io {
            dir: self.dir.display().to_string(),
            message: e.to_string(),
        }
    }

    fn active(&self) -> std::sync::MutexGuard<'_, HashMap<String, Active>> {
        self.active.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Starts recording `session`.
    pub async fn start(
        &self,
        session: Arc<Session>,
        req: &StartSessionRecording,
    ) -> Result<SessionRecordingInfo, RecorderError> {
        let rate_hz = req.rate_hz.unwrap_or(DEFAULT_RATE_HZ);
        if !(rate_hz.is_finite() && (1.0..=1000.0).contains(&rate_hz)) {
            return Err(RecorderError::Invalid {
                field: "rate_hz",
                reason: format!("must be within 1 ‥ 1000 Hz, got {rate_hz}"),
            });
        }
        let period_ticks = (1000.0 / rate_hz).round().max(1.0) as u32;
        if let Some(a) = self.active().get(&session.id)
            && !a.finished()
        {
            return Err(RecorderError::AlreadyRecording {
                session: session.id.clone(),
                recording: a.recording_id.clone(),
            });
        }
        let dir = self.dir.clone();
        let used = tokio::task::spawn_blocking(move || {
            std::fs::create_dir_all(&dir).map(|_| store::used_bytes(&dir))
        })
        .await
        .map_err(|e| self.io(e))?
        .map_err(|e| self.io(e))?;
        if used >= self.budget_bytes {
            return Err(RecorderError::BudgetExhausted {
                used_mb: used >> 20,
                budget_mb: self.budget_bytes >> 20,
            });
        }
        let guide = session
            .teach
            .lock()
            .await
            .guide
            .as_ref()
            .map(|g| g.version.clone());
        let snap = session.snapshot();
        let id = store::new_id();
        let files = RecordingFiles::new(&self.dir, &id);
        let start_unix_ns = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as u64);
        let info = SessionRecordingInfo {
            id: id.clone(),
            session_id: session.id.clone(),
            robot: session.robot.name.clone(),
            guide_versions: snap.guide.into_iter().collect(),
            rate_hz: 1000.0 / period_ticks as f64,
            started_at: crate::storage::now_rfc3339(),
            duration_s: 0.0,
            first_tick: snap.tick,
            size_bytes: 0,
            messages: 0,
            dropped: 0,
            status: SessionRecordingStatus::Recording,
            stop_reason: None,
            error: None,
            url: format!("/api/v1/recordings/{id}"),
        };
        let (sidecar, entry) = (files.sidecar.clone(), info.clone());
        tokio::task::spawn_blocking(move || store::write_sidecar(&sidecar, &entry))
            .await
            .map_err(|e| self.io(e))?
            .map_err(|e| self.io(e))?;
        let tap = Arc::new(RecordTap::default());
        let events = session.events.subscribe();
        let job = writer::Job {
            session: session.clone(),
            tap: tap.clone(),
            guide,
            files,
            max_duration_s: self.max_duration_s,
            others_bytes: used,
            budget_bytes: self.budget_bytes,
            start_unix_ns,
            t0_s: snap.time_s,
            start: snap,
        };
        let live = writer::spawn(job, events, info.clone()).map_err(|e| self.io(e))?;
        let active = Active {
            recording_id: id,
            live: live.clone(),
        };
        self.active().insert(session.id.clone(), active);
        session.set_session_recording(Some(vguide_shared::protocol::ActiveRecording {
            id: info.id.clone(),
            first_tick: info.first_tick,
            rate_hz: info.rate_hz,
        }));
        if session
            .send(Command::StartRecording { tap, period_ticks })
            .is_err()
        {
            // The session's command queue is full: end the recording at once.
            live.stop.store(true, std::sync::atomic::Ordering::Release);
        }
        Ok(info)
    }

    /// Stops the recording of session `session_id` and waits for its file to be closed.
    pub async fn stop(&self, session_id: &str) -> Result<SessionRecordingInfo, RecorderError> {
        let active = self.active().remove(session_id);
        let Some(a) = active.filter(|a| !a.finished()) else {
            return Err(RecorderError::NotRecording {
                session: session_id.to_string(),
            });
        };
        a.live
            .stop
            .store(true, std::sync::atomic::Ordering::Release);
        let mut done = a.live.done.clone();
        let info = done
            .wait_for(Option::is_some)
            .await
            .map_err(|e| self.io(e))?
            .clone()
            .ok_or_else(|| self.io("the writer ended without a listing"))?;
        Ok(info)
    }

    /// The recording in progress for a session, if any.
    pub fn current(&self, session_id: &str) -> Option<SessionRecordingInfo> {
        let active = self.active();
        let a = active.get(session_id).filter(|a| !a.finished())?;
        Some(
            a.live
                .info
                .lock()
                .unwrap_or_else(|p| p.into_inner())
                .clone(),
        )
    }

    /// Every recording in the folder, oldest first; running ones as they are now.
    pub async fn list(&self) -> Result<Vec<SessionRecordingInfo>, RecorderError> {
        let live: HashMap<String, SessionRecordingInfo> = self
            .active()
            .values()
            .filter(|a| !a.finished())
            .map(|a| {
                let info = a
                    .live
                    .info
                    .lock()
                    .unwrap_or_else(|p| p.into_inner())
                    .clone();
                (a.recording_id.clone(), info)
            })
            .collect();
        let dir = self.dir.clone();
        let ids: Vec<String> = live.keys().cloned().collect();
        let mut all = tokio::task::spawn_blocking(move || {
            store::list(&dir, &|id| ids.iter().any(|r| r == id))
        })
        .await
        .map_err(|e| self.io(e))?
        .map_err(|e| self.io(e))?;
        for info in &mut all {
            if let Some(l) = live.get(&info.id) {
                *info = l.clone();
            }
        }
        Ok(all)
    }

    /// A recording's listing entry and the path of its file.
    pub async fn get(&self, id: &str) -> Result<(SessionRecordingInfo, PathBuf), RecorderError> {
        let not_found = || RecorderError::NotFound { id: id.to_string() };
        if !store::valid_id(id) {
            return Err(not_found());
        }
        let info = self
            .list()
            .await?
            .into_iter()
            .find(|i| i.id == id)
            .ok_or_else(not_found)?;
        Ok((info, RecordingFiles::new(&self.dir, id).mcap))
    }

    /// Deletes a finished recording (its file and listing entry).
    pub async fn delete(&self, id: &str) -> Result<(), RecorderError> {
        let (info, _) = self.get(id).await?;
        if info.status == SessionRecordingStatus::Recording {
            return Err(RecorderError::InProgress { id: id.to_string() });
        }
        let files = RecordingFiles::new(&self.dir, id);
        tokio::task::spawn_blocking(move || {
            for p in [&files.mcap, &files.sidecar] {
                match std::fs::remove_file(p) {
                    Err(e) if e.kind() != std::io::ErrorKind::NotFound => return Err(e),
                    _ => {}
                }
            }
            Ok(())
        })
        .await
        .map_err(|e| self.io(e))?
        .map_err(|e| self.io(e))
    }
}
