//! Time sources of a worker: the wall clock, and a manual clock for deterministic tests
//! (copper-rs `RobotClock::mock` style).

use std::time::{Duration, Instant};

/// Time source of a worker: real, or manual (advanced only by the worker itself).
pub trait Clock: Send + 'static {
    /// Nanoseconds since the clock's epoch.
    fn now_ns(&self) -> u64;
    /// Blocks (real) or jumps (manual) until `deadline_ns`.
    fn sleep_until_ns(&mut self, deadline_ns: u64);
}

/// Wall-clock time on `Instant` with `thread::sleep`.
pub struct RealClock {
    epoch: Instant,
}

impl Default for RealClock {
    fn default() -> Self {
        Self {
            epoch: Instant::now(),
        }
    }
}

impl Clock for RealClock {
    fn now_ns(&self) -> u64 {
        self.epoch.elapsed().as_nanos() as u64
    }

    fn sleep_until_ns(&mut self, deadline_ns: u64) {
        let now = self.now_ns();
        if deadline_ns > now {
            std::thread::sleep(Duration::from_nanos(deadline_ns - now));
        }
    }
}

/// Deterministic time: sleeping jumps to the deadline (copper-rs `RobotClock::mock` style).
#[derive(Default)]
pub struct ManualClock {
    now_ns: u64,
}

impl Clock for ManualClock {
    fn now_ns(&self) -> u64 {
        self.now_ns
    }

    fn sleep_until_ns(&mut self, deadline_ns: u64) {
        self.now_ns = self.now_ns.max(deadline_ns);
    }
}
