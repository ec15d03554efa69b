//! # vguide-server
//!
//! Layers, bottom up (docs/architecture.md):
//! - the 1 kHz path: the robot model ([`robot`]), its Rapier simulation ([`sim`]), the
//!   virtual-mechanism guide controller ([`control`]) and its real-time runtime ([`rt`]);
//! - the domain: sessions ([`session`]), guides and their versions ([`guides`]), the teaching
//!   workflow ([`teaching`]), scenarios ([`scenario`]), with storage ([`storage`]) below them;
//! - the REST + WebSocket API ([`api`]): routing, extraction, mapping errors to HTTP.
//!
//! [`serve`] runs it all.

pub mod api;
pub mod auth;
pub mod bridge;
pub mod compute;
pub mod config;
pub mod control;
pub mod foxglove;
pub mod guides;
pub mod library;
pub mod metrics;
pub mod net;
pub mod recorder;
pub mod robot;
pub mod rt;
pub mod rtprio;
pub mod scenario;
pub mod session;
pub mod sim;
pub mod storage;
pub mod teaching;

pub use api::{AppInner, AppState, app};
pub use rtprio::tune_current_thread;

use anyhow::Context;
use std::future::Future;

/// Opens the database, builds the state and serves on `listener` until `shutdown` resolves;
/// then stops the real-time loops and flushes storage.
pub async fn serve(
    config: config::Config,
    listener: tokio::net::TcpListener,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> anyhow::Result<()> {
    let url = config.database_url();
    let storage = storage::open(&url)
        .await
        .with_context(|| format!("opening the database {}", storage::redact(&url)))?;
    let instance = config.instance(listener.local_addr().context("the bound address")?);
    let robots = config.load_robots().context("loading the robots")?;
    let state = AppInner::new(config, robots, storage.clone(), instance)
        .context("starting the real-time workers")?;
    // Sessions from before a restart come back before the first request is answered.
    match state.persistence.restore_free().await {
        Ok(report) => state.persistence.log_report(&report),
        Err(e) => {
            tracing::error!(error = %e, "cannot read the stored sessions; starting without them")
        }
    }
    let (stop_tx, stop_rx) = tokio::sync::watch::channel(false);
    let summaries = tokio::spawn(state.persistence.clone().run(stop_rx.clone()));
    let expiry = tokio::spawn(state.persistence.clone().run_expiry(stop_rx.clone()));
    // Announced before the first request, so placement elsewhere sees this instance at once.
    if let Err(e) = state.cluster.heartbeat().await {
        tracing::warn!(error = %e, "cannot announce this instance yet");
    }
    let cluster = tokio::spawn(state.cluster.clone().run(stop_rx));
    let router = app(state.clone());
    // No TCP_NODELAY on HTTP connections: a response is written whole, and Nagle never
    // delays it. Upgraded WebSockets get it (`net::tune_websocket`, docs/architecture.md
    // §13): their frames are gated on unsent bytes, which Nagle would keep non-zero.
    let limits = state.config.net_limits();
    net::serve(
        listener,
        router,
        limits,
        state.metrics.refused.clone(),
        shutdown,
    )
    .await
    .context("serving HTTP")?;
    // Let a pass in flight finish (not abort it): its lease renewal must land before the
    // release below, or the next server would find the sessions still leased.
    let _ = stop_tx.send(true);
    for task in [summaries, expiry, cluster] {
        if let Err(e) = task.await {
            tracing::error!(error = %e, "a session background task failed");
        }
    }
    if let Err(e) = state.persistence.release_all().await {
        tracing::error!(error = %e, "cannot store the final session summaries");
    }
    state.sessions.shutdown();
    storage.close().await.context("closing the database")?;
    tracing::info!("stopped");
    Ok(())
}
