//! The session-recording tap (docs/recordings.md): every `period_ticks`-th snapshot of a
//! session goes into a bounded lock-free queue that the recording's writer thread drains. The
//! real-time core only pushes; a full queue drops the snapshot and counts it, never waits.

use super::command::Snapshot;
use crossbeam_queue::ArrayQueue;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

/// Snapshots a tap holds between two drains (0.5 s at 1 kHz, 5 s at 100 Hz).
pub const TAP_QUEUE: usize = 512;

/// A bounded queue of snapshots from the real-time core to a recording's writer.
pub struct RecordTap {
    queue: ArrayQueue<Snapshot>,
    dropped: AtomicU64,
    /// True while the core holds the tap (set by the core on attach and cleared on detach).
    attached: AtomicBool,
}

impl std::fmt::Debug for RecordTap {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RecordTap")
            .field("queued", &self.queue.len())
            .field("dropped", &self.dropped())
            .finish()
    }
}

impl Default for RecordTap {
    fn default() -> Self {
        Self {
            queue: ArrayQueue::new(TAP_QUEUE),
            dropped: AtomicU64::new(0),
            attached: AtomicBool::new(false),
        }
    }
}

impl RecordTap {
    /// Real-time side: queue a snapshot, or drop and count it when the queue is full.
    pub(super) fn push(&self, snap: &Snapshot) {
        if self.queue.push(*snap).is_err() {
            self.dropped.fetch_add(1, Ordering::Relaxed);
        }
    }

    pub(super) fn set_attached(&self, attached: bool) {
        self.attached.store(attached, Ordering::Release);
    }

    /// Whether the real-time core still holds the tap.
    pub fn attached(&self) -> bool {
        self.attached.load(Ordering::Acquire)
    }

    /// Takes the snapshots queued so far, oldest first.
    pub fn drain(&self, out: &mut Vec<Snapshot>) {
        while let Some(s) = self.queue.pop() {
            out.push(s);
        }
    }

    /// Snapshots lost to a full queue.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }
}
