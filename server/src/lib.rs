//! # vguide-server
//!
//! The robot model ([`robot`]), its Rapier simulation ([`sim`]), the 1 kHz virtual-mechanism
//! guide controller ([`control`]) and its real-time runtime ([`rt`]); sessions and the
//! teaching workflow ([`session`], [`api::teach`]), persistence ([`storage`]), scenarios
//! ([`scenario`]) and the REST + WebSocket API ([`api`]). [`serve`] runs it all.

pub mod api;
pub mod config;
pub mod control;
pub mod metrics;
pub mod robot;
pub mod rt;
mod rtprio;
pub mod scenario;
pub mod session;
pub mod sim;
pub mod storage;

pub use api::{AppInner, AppState, app};
pub use rtprio::tune_current_thread;

use anyhow::Context;
use axum::serve::ListenerExt as _;
use std::future::Future;
use std::sync::Arc;

/// Opens the database, builds the state and serves on `listener` until `shutdown` resolves;
/// then stops the real-time loops and flushes storage.
pub async fn serve(
    config: config::Config,
    listener: tokio::net::TcpListener,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> anyhow::Result<()> {
    let storage = storage::SqliteStorage::open(&config.db)
        .await
        .with_context(|| format!("opening the database {}", config.db.display()))?;
    let storage: Arc<dyn storage::Storage> = Arc::new(storage);
    let state = AppInner::new(config, storage.clone()).context("starting the real-time workers")?;
    let router = app(state.clone());
    // TCP_NODELAY on every connection: WebSocket frames are small writes that follow each
    // other (state at up to 250 Hz, then an event), and with Nagle's algorithm the kernel
    // may hold one until the previous is acknowledged, which a client's delayed ACK can put
    // off by up to 40 ms. A live-state stream wants every frame on the wire at once.
    let listener = listener.tap_io(|tcp| {
        if let Err(e) = tcp.set_nodelay(true) {
            tracing::warn!(error = %e, "could not set TCP_NODELAY");
        }
    });
    axum::serve(listener, router)
        .with_graceful_shutdown(shutdown)
        .await
        .context("serving HTTP")?;
    state.sessions.shutdown();
    storage.close().await.context("closing the database")?;
    tracing::info!("stopped");
    Ok(())
}
