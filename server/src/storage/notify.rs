//! Guide versions committed on any instance reach every instance (docs/cluster.md, "Guide
//! edits"): [`super::postgres`] sends `pg_notify(CHANNEL, "<guide id>:<version>")` inside the
//! transaction that appends a version, so the notification goes out when (and only when) the
//! commit lands; [`listen`] holds one `LISTEN` connection per instance and turns what arrives
//! into [`VersionEvent`]s. Notifications sent while the link was down are lost: when it is
//! back, a [`VersionEvent::Resync`] tells the instance to re-read what it follows.

use super::VersionEvent;
use sqlx::postgres::{PgListener, PgPool};
use std::time::Duration;
use tokio::sync::mpsc::Sender;

/// The notification channel.
pub const CHANNEL: &str = "vguide_guide_versions";
/// How long to wait before reconnecting a lost link.
const RETRY: Duration = Duration::from_millis(500);

/// The payload of a committed version: the guide id and the version, nothing more.
pub fn payload(id: i64, version: u32) -> String {
    format!("{id}:{version}")
}

/// Parses a [`payload`]; `None` for anything else (ignored, and logged by the caller).
pub fn parse_payload(s: &str) -> Option<(i64, u32)> {
    let (id, version) = s.split_once(':')?;
    Some((id.parse().ok()?, version.parse().ok()?))
}

/// Listens until every receiver is gone. Connects (retrying while the store is down), then
/// forwards notifications; a lost connection is retried and, once back, followed by a
/// [`VersionEvent::Resync`].
pub async fn listen(pool: PgPool, tx: Sender<VersionEvent>) {
    let mut first = true;
    loop {
        let mut listener = match connect(&pool).await {
            Ok(l) => l,
            Err(e) => {
                if tx.is_closed() {
                    return;
                }
                tracing::debug!(error = %e, "guide version notifications: cannot listen yet");
                tokio::time::sleep(RETRY).await;
                continue;
            }
        };
        if !first {
            tracing::info!("guide version notifications are back; re-reading followed guides");
            if tx.send(VersionEvent::Resync).await.is_err() {
                return;
            }
        }
        first = false;
        loop {
            match listener.try_recv().await {
                Ok(Some(n)) => match parse_payload(n.payload()) {
                    Some((id, version)) => {
                        if tx
                            .send(VersionEvent::Committed { id, version })
                            .await
                            .is_err()
                        {
                            return;
                        }
                    }
                    None => tracing::warn!(payload = n.payload(), "unknown guide notification"),
                },
                // The connection was lost (sqlx reconnects on the next call; start over so
                // the Resync is sent once it is back).
                Ok(None) | Err(_) => {
                    tracing::warn!("guide version notifications lost their connection");
                    break;
                }
            }
        }
        tokio::time::sleep(RETRY).await;
    }
}

async fn connect(pool: &PgPool) -> Result<PgListener, sqlx::Error> {
    let mut l = PgListener::connect_with(pool).await?;
    l.listen(CHANNEL).await?;
    Ok(l)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn payload_round_trips() {
        assert_eq!(parse_payload(&payload(42, 7)), Some((42, 7)));
        assert_eq!(parse_payload("42"), None);
        assert_eq!(parse_payload("x:1"), None);
        assert_eq!(parse_payload("1:-1"), None);
    }
}
