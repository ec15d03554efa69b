//! The lock-free meeting point of a session's real-time core and the rest of the server.

use super::command::{Command, Snapshot};
use super::{COMMAND_QUEUE, SAMPLE_QUEUE};
use crate::control::ActiveGuide;
use crossbeam_queue::ArrayQueue;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use vguide_shared::KeyPoint;

/// Upper bounds of the Prometheus tick-duration buckets, µs.
pub const TICK_BUCKETS_US: [f64; 9] = [5.0, 10.0, 15.0, 20.0, 50.0, 100.0, 200.0, 500.0, 1000.0];

/// Cumulative timing counters of a session, read by `/metrics`.
#[derive(Clone, Copy, Debug, Default)]
pub struct TimingCounters {
    pub ticks: u64,
    pub missed: u64,
    /// Per bucket of [`TICK_BUCKETS_US`] (non-cumulative), the last one +Inf.
    pub buckets: [u64; TICK_BUCKETS_US.len() + 1],
    pub sum_ns: u64,
}

/// The lock-free meeting point of a session's real-time core and the rest of the server.
pub struct SessionShared {
    /// Timing counters written by the core with relaxed atomics (single writer).
    pub(super) tick_buckets: [AtomicU64; TICK_BUCKETS_US.len() + 1],
    pub(super) tick_sum_ns: AtomicU64,
    pub(super) ticks: AtomicU64,
    pub(super) missed: AtomicU64,
    pub(super) commands: ArrayQueue<Command>,
    pub(super) snapshot: Mutex<Snapshot>,
    pub(super) samples: ArrayQueue<KeyPoint>,
    pub(super) retired: ArrayQueue<Arc<ActiveGuide>>,
    pub(super) stop: AtomicBool,
    pub(super) stopped: AtomicBool,
    pub(super) dropped_samples: AtomicU64,
}

impl SessionShared {
    pub fn new() -> Arc<Self> {
        Arc::new(Self {
            tick_buckets: std::array::from_fn(|_| AtomicU64::new(0)),
            tick_sum_ns: AtomicU64::new(0),
            ticks: AtomicU64::new(0),
            missed: AtomicU64::new(0),
            commands: ArrayQueue::new(COMMAND_QUEUE),
            snapshot: Mutex::new(Snapshot::default()),
            samples: ArrayQueue::new(SAMPLE_QUEUE),
            retired: ArrayQueue::new(2 * vguide_shared::protocol::MAX_GUIDES + 8),
            stop: AtomicBool::new(false),
            stopped: AtomicBool::new(false),
            dropped_samples: AtomicU64::new(0),
        })
    }

    /// Queues a command for the next tick; gives it back when the queue is full.
    #[allow(clippy::result_large_err)]
    pub fn send(&self, cmd: Command) -> Result<(), Command> {
        self.drop_retired();
        self.commands.push(cmd)
    }

    /// The latest snapshot.
    pub fn snapshot(&self) -> Snapshot {
        self.drop_retired();
        *self.snapshot.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Takes the continuous-recording samples buffered so far.
    pub fn drain_samples(&self, out: &mut Vec<KeyPoint>) {
        while let Some(s) = self.samples.pop() {
            out.push(s);
        }
    }

    /// Cumulative timing counters.
    pub fn timing_counters(&self) -> TimingCounters {
        TimingCounters {
            ticks: self.ticks.load(Ordering::Relaxed),
            missed: self.missed.load(Ordering::Relaxed),
            buckets: std::array::from_fn(|i| self.tick_buckets[i].load(Ordering::Relaxed)),
            sum_ns: self.tick_sum_ns.load(Ordering::Relaxed),
        }
    }

    /// Samples lost because the buffer was full.
    pub fn dropped_samples(&self) -> u64 {
        self.dropped_samples.load(Ordering::Relaxed)
    }

    /// Asks the worker to drop the session at its next tick.
    pub fn request_stop(&self) {
        self.stop.store(true, Ordering::Release);
    }

    /// Whether a stop was requested (loops that own a core check it between ticks).
    pub fn stop_requested(&self) -> bool {
        self.stop.load(Ordering::Acquire)
    }

    /// Marks the core as let go of (by the loop that owned it).
    pub fn mark_stopped(&self) {
        self.stopped.store(true, Ordering::Release);
    }

    /// True once the worker has let go of the session.
    pub fn is_stopped(&self) -> bool {
        self.stopped.load(Ordering::Acquire)
    }

    /// Old guides replaced by a hot swap are dropped here, off the real-time thread.
    pub(super) fn drop_retired(&self) {
        while self.retired.pop().is_some() {}
    }
}
