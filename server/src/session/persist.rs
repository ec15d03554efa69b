//! Sessions survive a restart (docs/architecture.md §9, "Session summaries"): each live
//! session's summary — robot, scenario, clock, mode, gains, guide version or guide set, arm configuration,
//! the SHA-256 of its operator token — is in the store, written when the session is created
//! and renewed every [`SAVE_PERIOD`] with a lease of [`LEASE_MS`] held by this instance.
//! A server that starts restores the summaries that are free to take (its own from before a
//! restart, nobody's, or ones whose lease has run out) and keeps looking for such summaries
//! every period, so a session of a server that was killed comes back when its lease ends.
//!
//! A restored session resumes at rest where the arm was, in the same mode, on the same guide
//! version (the latest one if it followed the guide), and accepts the same operator token.
//! What does not survive: the live motion (velocities, the virtual mechanism's phase — it
//! re-projects on the first tick), an unfinished recording, the tick counter.

use super::{GuideSetState, Identity, NewSession, Session, SessionManager, SetMember};
use crate::guides::{Guides, GuidesError};
use crate::robot::catalogue::Robots;
use crate::scenario::Scenarios;
use crate::storage::{SessionRow, Storage, StorageError, StoredGuideSet, now_unix_ms};
use std::collections::HashSet;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;
use vguide_shared::protocol::MAX_GUIDES;

/// How long a summary's owner holds it without renewing, ms. Another instance (or this one
/// after a restart under a new id) takes the session over once it has run out.
pub const LEASE_MS: i64 = 5_000;
/// How often live summaries are renewed and free ones looked for.
pub const SAVE_PERIOD: Duration = Duration::from_secs(1);

/// This server as the store knows it: an id (`--instance-id`, default its advertised URL)
/// and the public base URL clients reach it at (`--advertise-url`, default `http://` + the
/// bound address).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Instance {
    pub id: String,
    pub url: String,
}

/// Why one summary could not be restored (the others still are).
#[derive(Debug, thiserror::Error)]
pub enum RestoreError {
    #[error("session {id}: robot `{robot}` is not available on this server")]
    UnknownRobot { id: String, robot: String },
    #[error("session {id}: scenario `{scenario}` is not available on this server")]
    UnknownScenario { id: String, scenario: String },
    #[error("session {id}: the stored arm configuration has {got} joints, the robot {need}")]
    Configuration { id: String, got: usize, need: usize },
    #[error("session {id}: {source}")]
    Session {
        id: String,
        source: super::SessionError,
    },
    #[error("session {id}: {source}")]
    Guide { id: String, source: GuidesError },
    #[error(transparent)]
    Storage(#[from] StorageError),
}

/// Waits for the next tick of `every`; `false` once `stop` is true (or its sender is gone).
pub(super) async fn next_period(
    every: &mut tokio::time::Interval,
    stop: &mut tokio::sync::watch::Receiver<bool>,
) -> bool {
    if *stop.borrow() {
        return false;
    }
    tokio::select! {
        _ = every.tick() => !*stop.borrow(),
        r = stop.changed() => r.is_ok() && !*stop.borrow(),
    }
}

/// What one restore pass did.
#[derive(Debug, Default, PartialEq, Eq)]
pub struct RestoreReport {
    /// Ids of the sessions restored.
    pub restored: Vec<String>,
    /// Summaries that could not be restored, with the reason (they stay in the store).
    pub failed: Vec<(String, String)>,
}

/// Keeps the session summaries of this instance in the store and restores free ones.
pub struct Persistence {
    storage: Arc<dyn Storage>,
    sessions: Arc<SessionManager>,
    guides: Arc<Guides>,
    scenarios: Scenarios,
    robots: Robots,
    instance: Instance,
    /// Whether the last store operation succeeded (transitions are logged, not every failure).
    store_up: AtomicBool,
    /// Held by a renewal pass and by a deletion, so a renewal never re-inserts the summary of
    /// a session being deleted.
    writing: tokio::sync::Mutex<()>,
    /// Summaries already reported as not restorable (warned once, not every period).
    reported: std::sync::Mutex<HashSet<String>>,
    /// Whether the server has an API token (restored sessions then cannot write guides).
    api_token_set: bool,
    /// Wakes [`Self::run`] for a renewal now ([`Self::changed`]).
    wake: tokio::sync::Notify,
}

impl Persistence {
    pub fn new(
        storage: Arc<dyn Storage>,
        sessions: Arc<SessionManager>,
        guides: Arc<Guides>,
        scenarios: Scenarios,
        robots: Robots,
        instance: Instance,
        api_token_set: bool,
    ) -> Self {
        Self {
            storage,
            sessions,
            guides,
            scenarios,
            robots,
            instance,
            store_up: AtomicBool::new(true),
            writing: tokio::sync::Mutex::new(()),
            reported: std::sync::Mutex::new(HashSet::new()),
            api_token_set,
            wake: tokio::sync::Notify::new(),
        }
    }

    pub fn instance(&self) -> &Instance {
        &self.instance
    }

    /// A session's summary changed (mode, guide, gains, configuration): store it now rather
    /// than at the next period, so an instance that dies right after acknowledging the change
    /// does not take it along (docs/cluster.md, "When an instance dies").
    pub fn changed(&self) {
        self.wake.notify_one();
    }

    /// The summary of a live session as this instance holds it, leased until
    /// `lease_until_unix_ms`.
    pub fn summary(&self, s: &Session, now_ms: i64, lease_until_unix_ms: i64) -> SessionRow {
        let snap = s.snapshot();
        let (gains, follow_latest) = s.gains_and_follow();
        // The attached guide from the session, not the core's snapshot: a summary saved right
        // after an attach (a restore, a new version followed) must not miss it.
        let guide = s.attached_guide();
        SessionRow {
            id: s.id.clone(),
            token_sha256: s.token_sha256().to_string(),
            clock: s.clock,
            robot: s.robot.name.clone(),
            scenario: s.scenario.as_ref().map(|sc| sc.name.clone()),
            mode: snap.mode,
            guide_id: guide.map(|g| g.id),
            guide_version: guide.map(|g| g.version),
            follow_latest: follow_latest && guide.is_some(),
            q: snap.q[..s.robot.model.dof()].to_vec(),
            gains: Some(gains),
            owner: Some(self.instance.id.clone()),
            owner_url: Some(self.instance.url.clone()),
            lease_until_unix_ms: Some(lease_until_unix_ms),
            updated_at_unix_ms: now_ms,
            tick: snap.tick,
            guide_set: s.stored_set(),
        }
    }

    /// Stores a session's summary now (at creation), unconditionally: a new id is nobody
    /// else's.
    ///
    /// Sessions of external plants are not stored (docs/bridge.md "Restarts"): their robot's
    /// link ends with the server, and a new session gives the driver a new endpoint.
    pub async fn save(&self, s: &Session) -> Result<(), StorageError> {
        if s.bridge.is_some() {
            return Ok(());
        }
        let now = now_unix_ms();
        let row = self.summary(s, now, now + LEASE_MS);
        let r = self.storage.upsert_session(&row).await;
        self.note(&r);
        r
    }

    /// Deletes a session: its summary first, then the live session. With the store down
    /// nothing is deleted (the error says so) rather than the session coming back at the next
    /// restart.
    pub async fn delete(&self, id: &str) -> Result<(), StorageError> {
        let _writing = self.writing.lock().await;
        let r = self.storage.delete_session(id).await.map(|_| ());
        self.note(&r);
        r?;
        self.sessions.remove(id);
        Ok(())
    }

    /// Renews the lease of every live session; a session whose summary another instance has
    /// taken over (this one was cut off from the store longer than a lease) is stopped here,
    /// so one session never runs twice. Returns how many were renewed.
    pub async fn renew_all(&self) -> Result<usize, StorageError> {
        let _writing = self.writing.lock().await;
        let now = now_unix_ms();
        let mut renewed = 0;
        for s in self
            .sessions
            .list()
            .into_iter()
            .filter(|s| s.bridge.is_none())
        {
            let row = self.summary(&s, now, now + LEASE_MS);
            match self.storage.claim_session(&row).await {
                Ok(true) => renewed += 1,
                Ok(false) => {
                    tracing::warn!(session = %s.id, "another instance took this session over; stopping it here");
                    self.sessions.remove(&s.id);
                }
                Err(e) => {
                    let r = Err(e);
                    self.note(&r);
                    return r;
                }
            }
        }
        self.note::<()>(&Ok(()));
        Ok(renewed)
    }

    /// At shutdown: stores the final summaries with the lease ended, so whoever starts next
    /// (this server again, or another instance) restores them at once.
    pub async fn release_all(&self) -> Result<(), StorageError> {
        let _writing = self.writing.lock().await;
        let now = now_unix_ms();
        for s in self
            .sessions
            .list()
            .into_iter()
            .filter(|s| s.bridge.is_none())
        {
            // Ended a millisecond ago: free to take by whoever starts next, even within the
            // same millisecond.
            let row = self.summary(&s, now, now - 1);
            self.storage.claim_session(&row).await?;
        }
        Ok(())
    }

    /// Restores every stored summary that is free to take and not running here.
    pub async fn restore_free(&self) -> Result<RestoreReport, StorageError> {
        let now = now_unix_ms();
        let running: HashSet<String> = self.sessions.list().iter().map(|s| s.id.clone()).collect();
        let mut report = RestoreReport::default();
        for row in self.storage.list_sessions().await? {
            let free = row.owner.is_none()
                || row.owner.as_deref() == Some(self.instance.id.as_str())
                || row.lease_until_unix_ms.is_none_or(|t| t < now);
            if !free || running.contains(&row.id) {
                continue;
            }
            match self.restore(&row, now).await {
                Ok(Some(id)) => report.restored.push(id),
                Ok(None) => {}
                Err(RestoreError::Storage(e)) => return Err(e),
                Err(e) => report.failed.push((row.id.clone(), e.to_string())),
            }
        }
        Ok(report)
    }

    /// Claims one summary and starts its session; `None` if another instance claimed it first.
    async fn restore(&self, row: &SessionRow, now_ms: i64) -> Result<Option<String>, RestoreError> {
        let id = row.id.clone();
        let Some(robot) = self.robots.get(&row.robot) else {
            return Err(RestoreError::UnknownRobot {
                id,
                robot: row.robot.clone(),
            });
        };
        let scenario = match &row.scenario {
            Some(name) => {
                Some(
                    self.scenarios
                        .get(name)
                        .ok_or_else(|| RestoreError::UnknownScenario {
                            id: id.clone(),
                            scenario: name.clone(),
                        })?,
                )
            }
            None => None,
        };
        if row.q.len() != robot.model.dof() {
            return Err(RestoreError::Configuration {
                id: id.clone(),
                got: row.q.len(),
                need: robot.model.dof(),
            });
        }
        let q = crate::robot::pad(&row.q);
        let mut claim = row.clone();
        claim.owner = Some(self.instance.id.clone());
        claim.owner_url = Some(self.instance.url.clone());
        claim.lease_until_unix_ms = Some(now_ms + LEASE_MS);
        claim.updated_at_unix_ms = now_ms;
        if !self.storage.claim_session(&claim).await? {
            return Ok(None);
        }
        let guide = match row.guide_id {
            Some(gid) => {
                let version = if row.follow_latest {
                    None
                } else {
                    row.guide_version
                };
                match self.guides.load(gid, version).await {
                    Ok(g) => Some(g),
                    Err(GuidesError::Storage(e)) => return Err(e.into()),
                    Err(e) => {
                        // The guide (or the version) was deleted meanwhile: the session comes
                        // back without it rather than not at all.
                        tracing::warn!(session = %id, guide = gid, error = %e, "restoring without its guide");
                        None
                    }
                }
            }
            None => None,
        };
        let session_err = |source| RestoreError::Session {
            id: id.clone(),
            source,
        };
        let s = self
            .sessions
            .create(NewSession {
                clock: row.clock,
                gains: row.gains.unwrap_or_default(),
                mode: row.mode,
                scenario,
                identity: Identity {
                    id: id.clone(),
                    token_sha256: row.token_sha256.clone(),
                },
                initial_q: Some(q),
                robot,
                // Not stored: with an API token set, a restored session teaches without
                // writing guides (docs/architecture.md §9).
                guide_writer: !self.api_token_set,
                // External plants are never stored ([`Self::save`]).
                external: None,
                // Its clients know its id: not handed out half set up (no guide yet).
                hidden: true,
            })
            .map_err(session_err)?;
        let set = match &row.guide_set {
            Some(stored) => self.load_set(&id, stored).await?,
            None => None,
        };
        let set_up = async {
            let mut teach = s.teach.lock().await;
            if let Some(set) = set {
                s.attach_set(&mut teach, set)?;
            } else if let Some(g) = guide {
                s.attach(&mut teach, Some(g), row.follow_latest)?;
            }
            drop(teach);
            s.settle().await
        };
        if let Err(e) = set_up.await {
            // Not left behind half set up (and hidden): the summary stays for a later pass.
            self.sessions.remove(&id);
            return Err(session_err(e));
        }
        self.sessions.publish(&s);
        tracing::info!(session = %id, "session restored from its stored summary");
        Ok(Some(id))
    }

    /// A stored guide set's members loaded again (following ones at their latest version);
    /// members deleted since are left out, and a set left with none is no set (the session
    /// comes back with its single guide, if that still exists).
    async fn load_set(
        &self,
        id: &str,
        stored: &StoredGuideSet,
    ) -> Result<Option<GuideSetState>, RestoreError> {
        let mut members = Vec::with_capacity(stored.members.len());
        for m in stored.members.iter().take(MAX_GUIDES) {
            let version = (!m.follow).then_some(m.version);
            match self.guides.load(m.id, version).await {
                Ok(guide) => members.push(SetMember {
                    guide,
                    follow: m.follow,
                }),
                Err(GuidesError::Storage(e)) => return Err(e.into()),
                Err(e) => {
                    tracing::warn!(session = %id, guide = m.id, error = %e, "restoring the set without this guide");
                }
            }
        }
        Ok((!members.is_empty()).then_some(GuideSetState {
            members,
            params: stored.params,
            library: stored.library,
        }))
    }

    /// The background task: every [`SAVE_PERIOD`], renew this instance's leases and restore
    /// free summaries. Store failures are logged once per outage; the loops keep running
    /// until `stop` turns true. A pass is never cut short (an aborted write could still land
    /// after [`Self::release_all`] and leave a live lease behind), so stop it through `stop`
    /// and await the task before releasing.
    pub async fn run(self: Arc<Self>, mut stop: tokio::sync::watch::Receiver<bool>) {
        let mut every = tokio::time::interval(SAVE_PERIOD);
        every.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        loop {
            tokio::select! {
                go = next_period(&mut every, &mut stop) => if !go {
                    return;
                },
                _ = self.wake.notified() => {}
            }
            if self.renew_all().await.is_err() {
                continue;
            }
            match self.restore_free().await {
                Ok(r) => self.log_report(&r),
                Err(e) => self.note::<()>(&Err(e)),
            }
        }
    }

    /// Ends the sessions idle past `--session-idle-s` (docs/architecture.md §9), store first
    /// like a DELETE: one the store cannot forget now is retried next period. Returns how
    /// many ended.
    pub async fn expire_idle(&self) -> usize {
        let mut ended = 0;
        for (s, idle_ms) in self.sessions.idle_sessions(super::unix_ms()) {
            match self.delete(&s.id).await {
                Ok(()) => {
                    ended += 1;
                    tracing::info!(session = %s.id, idle_s = idle_ms / 1000, "session ended: no operator command and no viewer");
                }
                Err(e) => {
                    tracing::warn!(session = %s.id, error = %e, "idle session not ended yet: the store did not take the deletion")
                }
            }
        }
        ended
    }

    /// [`Self::expire_idle`] once a second, until `stop` turns true (as [`Self::run`]).
    pub async fn run_expiry(self: Arc<Self>, mut stop: tokio::sync::watch::Receiver<bool>) {
        let mut every = tokio::time::interval(std::time::Duration::from_secs(1));
        every.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        while next_period(&mut every, &mut stop).await {
            self.expire_idle().await;
        }
    }

    /// Logs what a restore pass did (nothing when it did nothing).
    pub fn log_report(&self, r: &RestoreReport) {
        if !r.restored.is_empty() {
            tracing::info!(count = r.restored.len(), "sessions restored");
        }
        let mut reported = self.reported.lock().unwrap_or_else(|p| p.into_inner());
        for (id, why) in &r.failed {
            if !reported.insert(id.clone()) {
                continue;
            }
            tracing::warn!(session = %id, reason = %why, "a stored session cannot be restored here");
        }
    }

    /// Logs the store going down or coming back (once per transition).
    fn note<T>(&self, r: &Result<T, StorageError>) {
        let up = r.is_ok();
        if self.store_up.swap(up, Ordering::Relaxed) != up {
            match r {
                Ok(_) => tracing::info!("the store is reachable again; session summaries resume"),
                Err(e) => tracing::error!(error = %e, "cannot store session summaries"),
            }
        }
    }
}
