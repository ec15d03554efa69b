//! A worker steps a set of sessions at absolute 1 kHz deadlines.

use super::PERIOD_NS;
use super::clock::Clock;
use super::core::SessionCore;
use crossbeam_queue::ArrayQueue;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

/// Steps a set of sessions at absolute 1 kHz deadlines. The same code runs on a real-time
/// thread with [`RealClock`](super::RealClock) and on request with [`ManualClock`](super::ManualClock).
pub struct Worker<C: Clock> {
    clock: C,
    sessions: Vec<Box<SessionCore>>,
    incoming: SessionInbox,
    next_deadline_ns: u64,
    load: Arc<AtomicUsize>,
}

impl<C: Clock> Worker<C> {
    /// A worker that can hold up to `capacity` sessions (reserved up front).
    pub fn new(clock: C, capacity: usize) -> Self {
        let next = clock.now_ns();
        Self {
            clock,
            sessions: Vec::with_capacity(capacity),
            incoming: Arc::new(ArrayQueue::new(capacity.max(1))),
            next_deadline_ns: next,
            load: Arc::new(AtomicUsize::new(0)),
        }
    }

    /// Queue through which sessions join this worker.
    pub fn incoming(&self) -> SessionInbox {
        self.incoming.clone()
    }

    /// Number of sessions (shared with the runtime for placement).
    pub fn load(&self) -> Arc<AtomicUsize> {
        self.load.clone()
    }

    /// Adds a session directly (manual workers).
    pub fn push(&mut self, s: Box<SessionCore>) {
        self.sessions.push(s);
        self.load.store(self.sessions.len(), Ordering::Relaxed);
    }

    pub fn sessions(&self) -> &[Box<SessionCore>] {
        &self.sessions
    }

    pub fn sessions_mut(&mut self) -> &mut [Box<SessionCore>] {
        &mut self.sessions
    }

    /// Waits for the next deadline and ticks every session once.
    ///
    /// A tick that starts more than one period after its deadline is a missed deadline. A
    /// worker more than 10 periods behind drops the backlog and re-anchors its deadlines
    /// (simulated time then runs slower than wall time, rather than bursting).
    pub fn run_period(&mut self) {
        self.clock.sleep_until_ns(self.next_deadline_ns);
        while self.sessions.len() < self.sessions.capacity() {
            let Some(s) = self.incoming.pop() else { break };
            self.sessions.push(s);
        }
        let deadline = self.next_deadline_ns;
        let mut i = 0;
        while i < self.sessions.len() {
            if self.sessions[i].shared.stop.load(Ordering::Acquire) {
                let s = self.sessions.swap_remove(i);
                let shared = s.shared.clone();
                drop(s);
                shared.stopped.store(true, Ordering::Release);
                continue;
            }
            // Lateness on the worker's clock; duration always on the wall clock (a manual
            // clock does not advance during a tick).
            let start = self.clock.now_ns();
            let t0 = Instant::now();
            let s = &mut self.sessions[i];
            s.tick();
            let tick_ns = t0.elapsed().as_nanos() as u64;
            s.record_timing(tick_ns, start.saturating_sub(deadline));
            i += 1;
        }
        self.load.store(self.sessions.len(), Ordering::Relaxed);
        self.next_deadline_ns += PERIOD_NS;
        let now = self.clock.now_ns();
        if now > self.next_deadline_ns + 10 * PERIOD_NS {
            self.next_deadline_ns = now;
        }
    }
}

/// Where new sessions enter a worker.
pub type SessionInbox = Arc<ArrayQueue<Box<SessionCore>>>;
