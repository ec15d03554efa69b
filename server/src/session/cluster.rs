//! Many instances on one store (docs/cluster.md). Each instance announces itself in the store
//! every [`SAVE_PERIOD`] (id, public URL, live sessions) under a lease of [`LEASE_MS`]; from
//! those rows and the session summaries it knows where every session of the cluster runs, where
//! a new one should go (the least loaded live instance), which browser origins are the
//! cluster's own, and it hot-swaps guide versions committed on other instances into the
//! sessions here that follow them ([`VersionEvent`]). HTTP forwarding lives in the API layer
//! (`api/forward.rs`); this module knows nothing of HTTP.

use super::persist::next_period;
use super::{Instance, LEASE_MS, SAVE_PERIOD, SessionManager};
use crate::guides::Guides;
use crate::storage::{InstanceRow, SessionRow, Storage, StorageError, VersionEvent, now_unix_ms};
use std::sync::{Arc, RwLock};

/// An instance whose lease ended this long ago is removed from the store, ms.
pub const FORGET_AFTER_MS: i64 = 10 * 60 * 1000;

/// How long after its owner's lease ended a session counts as moving (another instance
/// restarts it within a restore period); later, a summary nobody restored is stuck (a robot or
/// scenario no live instance has) and the session is reported unknown, ms.
pub const MOVING_MS: i64 = 3_000;

/// Where a session that does not run on this instance is.
#[derive(Clone, Debug, PartialEq)]
pub enum Whereabouts {
    /// Another live instance runs it.
    Remote(Box<SessionRow>),
    /// Its owner's lease just ended: another instance is about to restart it.
    Moving { retry_after_s: u32 },
    /// Not in the store (or stuck there).
    Unknown,
}

/// Where a new session runs.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Placement {
    /// On this instance.
    Here,
    /// On another live instance.
    On(InstanceRow),
}

/// Why a placement was refused.
#[derive(Debug, thiserror::Error)]
pub enum ClusterError {
    #[error("no live instance `{id}` (live: {live})")]
    UnknownInstance { id: String, live: String },
}

/// This instance's view of the cluster.
pub struct Cluster {
    storage: Arc<dyn Storage>,
    sessions: Arc<SessionManager>,
    guides: Arc<Guides>,
    instance: Instance,
    /// The other instances' rows as of the last heartbeat (live or not; filtered on read).
    others: RwLock<Vec<InstanceRow>>,
}

/// `ws://…` (or `wss://…`) for an `http://…` (`https://…`) base URL, with the session's
/// WebSocket path.
pub fn ws_url(base_url: &str, session_id: &str) -> String {
    let base = base_url.trim_end_matches('/');
    let ws = if let Some(rest) = base.strip_prefix("https://") {
        format!("wss://{rest}")
    } else if let Some(rest) = base.strip_prefix("http://") {
        format!("ws://{rest}")
    } else {
        base.to_string()
    };
    format!("{ws}/api/v1/sessions/{session_id}/ws")
}

/// A lease that has not ended at `now_ms`.
fn live(lease_until_unix_ms: Option<i64>, now_ms: i64) -> bool {
    lease_until_unix_ms.is_some_and(|t| t >= now_ms)
}

impl Cluster {
    pub fn new(
        storage: Arc<dyn Storage>,
        sessions: Arc<SessionManager>,
        guides: Arc<Guides>,
        instance: Instance,
    ) -> Self {
        Self {
            storage,
            sessions,
            guides,
            instance,
            others: RwLock::new(Vec::new()),
        }
    }

    pub fn instance(&self) -> &Instance {
        &self.instance
    }

    /// This instance's row now.
    fn own_row(&self, now_ms: i64) -> InstanceRow {
        InstanceRow {
            id: self.instance.id.clone(),
            url: self.instance.url.clone(),
            sessions: u32::try_from(self.sessions.len()).unwrap_or(u32::MAX),
            lease_until_unix_ms: now_ms + LEASE_MS,
            updated_at_unix_ms: now_ms,
        }
    }

    /// Renews this instance's row and re-reads the others'.
    pub async fn heartbeat(&self) -> Result<(), StorageError> {
        let now = now_unix_ms();
        self.storage.upsert_instance(&self.own_row(now)).await?;
        let rows = self.storage.list_instances().await?;
        let mut others = Vec::new();
        for r in rows.into_iter().filter(|r| r.id != self.instance.id) {
            // Rows of instances killed long ago (a graceful stop removes its own row).
            if r.lease_until_unix_ms < now - FORGET_AFTER_MS {
                self.storage.delete_instance(&r.id).await?;
            } else {
                others.push(r);
            }
        }
        *self.others.write().unwrap_or_else(|p| p.into_inner()) = others;
        Ok(())
    }

    /// Every live instance, this one first (with its current load).
    pub fn live_instances(&self) -> Vec<InstanceRow> {
        let now = now_unix_ms();
        let mut all = vec![self.own_row(now)];
        let others = self.others.read().unwrap_or_else(|p| p.into_inner());
        all.extend(
            others
                .iter()
                .filter(|r| live(Some(r.lease_until_unix_ms), now))
                .cloned(),
        );
        all
    }

    /// Where a new session runs: on `requested` (an instance id) if given, else on the least
    /// loaded live instance (this one on a tie, so a lone instance never forwards).
    pub fn place(&self, requested: Option<&str>) -> Result<Placement, ClusterError> {
        let live = self.live_instances();
        if let Some(id) = requested {
            return match live.iter().position(|r| r.id == id) {
                Some(0) => Ok(Placement::Here),
                Some(i) => Ok(Placement::On(live[i].clone())),
                None => Err(ClusterError::UnknownInstance {
                    id: id.to_string(),
                    live: live
                        .iter()
                        .map(|r| r.id.as_str())
                        .collect::<Vec<_>>()
                        .join(", "),
                }),
            };
        }
        let mut best = 0;
        for (i, r) in live.iter().enumerate().skip(1) {
            if r.sessions < live[best].sessions {
                best = i;
            }
        }
        Ok(if best == 0 {
            Placement::Here
        } else {
            Placement::On(live[best].clone())
        })
    }

    /// Where a session that does not run here is, as far as the store knows.
    pub async fn whereabouts(&self, session_id: &str) -> Result<Whereabouts, StorageError> {
        let Some(row) = self.storage.session(session_id).await? else {
            return Ok(Whereabouts::Unknown);
        };
        let now = now_unix_ms();
        if self.is_remote(&row, now) {
            return Ok(Whereabouts::Remote(Box::new(row)));
        }
        let ended = row.lease_until_unix_ms.unwrap_or(i64::MIN);
        if now.saturating_sub(ended) <= MOVING_MS {
            return Ok(Whereabouts::Moving { retry_after_s: 1 });
        }
        Ok(Whereabouts::Unknown)
    }

    fn is_remote(&self, row: &SessionRow, now_ms: i64) -> bool {
        row.owner.as_deref().is_some_and(|o| o != self.instance.id)
            && row.owner_url.is_some()
            && live(row.lease_until_unix_ms, now_ms)
    }

    /// Summaries of the sessions other live instances run.
    pub async fn remote_sessions(&self) -> Result<Vec<SessionRow>, StorageError> {
        let now = now_unix_ms();
        let rows = self.storage.list_sessions().await?;
        Ok(rows
            .into_iter()
            .filter(|r| self.is_remote(r, now))
            .collect())
    }

    /// Whether `origin` (`http(s)://host[:port]`) is a live instance's public URL: a viewer
    /// served by one instance may open the WebSocket of a session on another.
    pub fn is_cluster_origin(&self, origin: &str) -> bool {
        let origin = origin.trim_end_matches('/');
        self.live_instances()
            .iter()
            .any(|r| r.url.trim_end_matches('/') == origin)
    }

    /// Whether `ip` is the host of a live instance's URL (a literal IP, or a name that
    /// resolves to it is not looked up: instances advertise addresses).
    pub fn is_instance_address(&self, ip: std::net::IpAddr) -> bool {
        self.live_instances().iter().any(|r| {
            let host = r
                .url
                .split("://")
                .nth(1)
                .unwrap_or(&r.url)
                .split('/')
                .next()
                .unwrap_or("");
            host.parse::<std::net::SocketAddr>()
                .map(|a| a.ip())
                .or_else(|_| host.trim_matches(['[', ']']).parse::<std::net::IpAddr>())
                .is_ok_and(|a| a == ip)
        })
    }

    /// Hot-swaps a version committed anywhere into this instance's followers of its guide.
    pub async fn on_version_event(&self, ev: VersionEvent) {
        let followed: Vec<i64> = match ev {
            VersionEvent::Committed { id, .. } => vec![id],
            VersionEvent::Resync => {
                let mut ids: Vec<i64> = self
                    .sessions
                    .list()
                    .iter()
                    .filter_map(|s| s.attached_guide().map(|g| g.id))
                    .collect();
                ids.sort_unstable();
                ids.dedup();
                ids
            }
        };
        for id in followed {
            let followers = self.sessions.with_guide(id);
            let oldest_here = followers
                .iter()
                .filter_map(|s| s.attached_guide().map(|g| g.version))
                .min();
            let Some(oldest_here) = oldest_here else {
                continue;
            };
            let version = match ev {
                VersionEvent::Committed { version, .. } if version <= oldest_here => continue,
                VersionEvent::Committed { version, .. } => Some(version),
                VersionEvent::Resync => None,
            };
            match self.guides.load(id, version).await {
                Ok(built) => self.guides.notify_followers(&built, None).await,
                Err(e) => {
                    tracing::warn!(guide = id, error = %e, "cannot load a version committed elsewhere")
                }
            }
        }
    }

    /// The background task: a heartbeat every [`SAVE_PERIOD`], and the store's version events
    /// as they come, until `stop` turns true; then this instance's row is removed.
    pub async fn run(self: Arc<Self>, mut stop: tokio::sync::watch::Receiver<bool>) {
        let mut events = self.storage.version_events();
        let mut every = tokio::time::interval(SAVE_PERIOD);
        every.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        let mut store_up = true;
        loop {
            let ev = async {
                match events.as_mut() {
                    Some(rx) => rx.recv().await,
                    None => std::future::pending().await,
                }
            };
            tokio::select! {
                go = next_period(&mut every, &mut stop) => {
                    if !go {
                        break;
                    }
                    let r = self.heartbeat().await;
                    if r.is_ok() != store_up {
                        store_up = r.is_ok();
                        if let Err(e) = r {
                            tracing::warn!(error = %e, "cannot announce this instance");
                        }
                    }
                }
                Some(ev) = ev => self.on_version_event(ev).await,
            }
        }
        if let Err(e) = self.storage.delete_instance(&self.instance.id).await {
            tracing::warn!(error = %e, "cannot remove this instance's row");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::ws_url;

    #[test]
    fn ws_urls() {
        assert_eq!(
            ws_url("http://127.0.0.1:8080/", "abc"),
            "ws://127.0.0.1:8080/api/v1/sessions/abc/ws"
        );
        assert_eq!(
            ws_url("https://cell-2.lab", "abc"),
            "wss://cell-2.lab/api/v1/sessions/abc/ws"
        );
    }
}
