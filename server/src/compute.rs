//! CPU-heavy request work (building large guides, dense sampling, metrics, refinement) runs
//! on tokio's blocking pool behind a semaphore, so it neither stalls the async workers that
//! serve `/healthz` and WebSocket frames nor piles up threads (docs/architecture.md,
//! "Request work").

use std::sync::Arc;
use tokio::sync::Semaphore;

/// A bounded gate to the blocking pool.
#[derive(Clone)]
pub struct Compute {
    permits: Arc<Semaphore>,
}

/// The blocking task panicked or was cancelled.
#[derive(Debug, Clone, thiserror::Error)]
#[error("background computation failed: {0}")]
pub struct ComputeError(pub String);

impl Compute {
    /// At most `parallel` computations at once (at least one).
    pub fn new(parallel: usize) -> Self {
        Self {
            permits: Arc::new(Semaphore::new(parallel.max(1))),
        }
    }

    /// Runs `f` on the blocking pool once a permit is free.
    pub async fn run<T, F>(&self, f: F) -> Result<T, ComputeError>
    where
        T: Send + 'static,
        F: FnOnce() -> T + Send + 'static,
    {
        let permit = self
            .permits
            .clone()
            .acquire_owned()
            .await
            .map_err(|e| ComputeError(e.to_string()))?;
        tokio::task::spawn_blocking(move || {
            let out = f();
            drop(permit);
            out
        })
        .await
        .map_err(|e| ComputeError(e.to_string()))
    }
}
