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

/// Wall-clock time on `Instant` with `thread::sleep`, optionally spinning the last
/// `spin_ns` before each deadline (`--rt-spin-us`).
pub struct RealClock {
    epoch: Instant,
    spin_ns: u64,
}

impl Default for RealClock {
    fn default() -> Self {
        Self::with_spin_ns(0)
    }
}

impl RealClock {
    /// A clock that sleeps until `spin_ns` before a deadline, then spins to it.
    pub fn with_spin_ns(spin_ns: u64) -> Self {
        Self {
            epoch: Instant::now(),
            spin_ns,
        }
    }
}

impl Clock for RealClock {
    fn now_ns(&self) -> u64 {
        self.epoch.elapsed().as_nanos() as u64
    }

    fn sleep_until_ns(&mut self, deadline_ns: u64) {
        let now = self.now_ns();
        let wake_ns = deadline_ns.saturating_sub(self.spin_ns);
        if wake_ns > now {
            std::thread::sleep(Duration::from_nanos(wake_ns - now));
        }
        if self.spin_ns > 0 {
            while self.now_ns() < deadline_ns {
                std::hint::spin_loop();
            }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_spinning_real_clock_returns_at_the_deadline_not_before() {
        for spin_ns in [0, 200_000, 5_000_000] {
            let mut clock = RealClock::with_spin_ns(spin_ns);
            let deadline_ns = clock.now_ns() + 1_000_000;
            clock.sleep_until_ns(deadline_ns);
            assert!(
                clock.now_ns() >= deadline_ns,
                "spin {spin_ns} ns woke early"
            );
        }
    }
}
