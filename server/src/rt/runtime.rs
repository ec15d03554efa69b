//! The real-time workers: OS threads, each stepping its share of the realtime sessions.

use super::clock::RealClock;
use super::core::SessionCore;
use super::worker::{SessionInbox, Worker};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// Real-time workers: `n` OS threads, each stepping its share of the realtime sessions.
pub struct Runtime {
    workers: Vec<(SessionInbox, Arc<AtomicUsize>)>,
    threads: Vec<std::thread::JoinHandle<()>>,
    shutdown: Arc<AtomicBool>,
}

impl Runtime {
    /// Starts `n` worker threads, each able to hold `capacity` sessions.
    pub fn start(n: usize, capacity: usize) -> std::io::Result<Self> {
        let shutdown = Arc::new(AtomicBool::new(false));
        let mut workers = Vec::new();
        let mut threads = Vec::new();
        for i in 0..n.max(1) {
            let clock = RealClock::with_spin_ns(crate::rtprio::rt_spin_ns());
            let mut w = Worker::new(clock, capacity);
            workers.push((w.incoming(), w.load()));
            let stop = shutdown.clone();
            threads.push(
                std::thread::Builder::new()
                    .name(format!("vguide-rt-{i}"))
                    .spawn(move || {
                        crate::rtprio::tune_current_thread();
                        crate::rtprio::place_current_rt_thread();
                        while !stop.load(Ordering::Relaxed) {
                            w.run_period();
                        }
                    })?,
            );
        }
        Ok(Self {
            workers,
            threads,
            shutdown,
        })
    }

    /// Hands a session to the least loaded worker; gives it back if every worker is full.
    pub fn add(&self, s: Box<SessionCore>) -> Result<(), Box<SessionCore>> {
        let Some((q, _)) = self
            .workers
            .iter()
            .min_by_key(|(q, l)| l.load(Ordering::Relaxed) + q.len())
        else {
            return Err(s);
        };
        q.push(s)
    }

    /// Sessions per worker.
    pub fn loads(&self) -> Vec<usize> {
        self.workers
            .iter()
            .map(|(q, l)| l.load(Ordering::Relaxed) + q.len())
            .collect()
    }

    /// Stops the workers and joins their threads.
    pub fn shutdown(&mut self) {
        self.shutdown.store(true, Ordering::Relaxed);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

impl Drop for Runtime {
    fn drop(&mut self) {
        self.shutdown();
    }
}
