//! CPU-heavy request work (building large guides, dense sampling and the serialization of
//! its large responses, metrics, refinement) runs on a small pool of its own threads behind
//! a semaphore, so it neither stalls the async workers that serve `/healthz` and WebSocket
//! frames nor piles up threads (docs/architecture.md, "Request work").
//!
//! The pool's threads run at a lower CPU priority (`nice` +[`COMPUTE_NICE`]): when the
//! machine is short of CPU, the control loop's workers and the async runtime go first and a
//! heavy request takes longer, which is the order a robot needs (issue 12, finding 9).

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::{Arc, Mutex, mpsc};
use tokio::sync::{Semaphore, oneshot};

/// How much lower than the rest of the server the pool's threads run: at nice 10 a thread
/// gets about a tenth of the CPU share of a nice-0 thread it competes with (the kernel's
/// weight table, 110 vs 1024).
pub const COMPUTE_NICE: i32 = 10;

type Job = Box<dyn FnOnce() + Send>;

/// A bounded gate to the compute threads. Clones share the pool; the threads end when the
/// last clone is dropped.
#[derive(Clone)]
pub struct Compute {
    permits: Arc<Semaphore>,
    jobs: mpsc::Sender<Job>,
}

/// The computation panicked, or the pool is gone.
#[derive(Debug, Clone, thiserror::Error)]
#[error("background computation failed: {0}")]
pub struct ComputeError(pub String);

impl Compute {
    /// `parallel` threads (at least one), so at most that many computations at once.
    pub fn new(parallel: usize) -> Self {
        let parallel = parallel.max(1);
        let (jobs, rx) = mpsc::channel::<Job>();
        let rx = Arc::new(Mutex::new(rx));
        for i in 0..parallel {
            let rx = rx.clone();
            let spawned = std::thread::Builder::new()
                .name(format!("vguide-compute-{i}"))
                .spawn(move || worker(&rx));
            if let Err(e) = spawned {
                // Fewer threads only means less parallelism; with none, `run` reports it.
                tracing::error!(error = %e, "could not start a compute thread");
            }
        }
        Self {
            permits: Arc::new(Semaphore::new(parallel)),
            jobs,
        }
    }

    /// Runs `f` on a compute thread once a permit is free. A panic in `f` is an error here,
    /// not a lost thread.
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
        let (tx, rx) = oneshot::channel();
        let job: Job = Box::new(move || {
            let out = catch_unwind(AssertUnwindSafe(f));
            drop(permit);
            // The receiver is gone when the request was abandoned: nothing to deliver.
            let _ = tx.send(out);
        });
        self.jobs
            .send(job)
            .map_err(|_| ComputeError("no compute thread is running".into()))?;
        match rx.await {
            Ok(Ok(v)) => Ok(v),
            Ok(Err(panic)) => Err(ComputeError(panic_message(panic.as_ref()))),
            Err(_) => Err(ComputeError("the compute thread stopped".into())),
        }
    }
}

/// One compute thread: lowers its own priority, then runs jobs until the pool is dropped.
fn worker(rx: &Mutex<mpsc::Receiver<Job>>) {
    lower_priority();
    loop {
        // Only idle threads wait on this lock; a job runs after it is released.
        let job = match rx.lock().unwrap_or_else(|p| p.into_inner()).recv() {
            Ok(job) => job,
            Err(_) => return,
        };
        job();
    }
}

/// Best effort: a failure is logged and the thread runs at normal priority.
fn lower_priority() {
    if let Err(e) = crate::rtprio::set_current_thread_nice(COMPUTE_NICE) {
        tracing::warn!(error = %e, "compute thread keeps normal priority");
    }
}

fn panic_message(p: &(dyn std::any::Any + Send)) -> String {
    let msg = p
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| p.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown payload".into());
    format!("panicked: {msg}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn runs_work_and_reports_panics() {
        let c = Compute::new(2);
        assert_eq!(c.run(|| 6 * 7).await.unwrap(), 42);
        let e = c.run(|| -> u8 { panic!("boom") }).await.unwrap_err();
        assert!(e.0.contains("boom"), "{e}");
        // The pool survives a panic.
        assert_eq!(c.run(|| 1).await.unwrap(), 1);
    }

    #[cfg(target_os = "linux")]
    #[tokio::test]
    async fn threads_run_at_lower_priority() {
        let c = Compute::new(1);
        let nice = c.run(crate::rtprio::current_thread_nice).await.unwrap();
        assert_eq!(nice, COMPUTE_NICE);
    }
}
