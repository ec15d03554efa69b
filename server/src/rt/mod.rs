//! The 1 kHz runtime (docs/architecture.md, "The 1 kHz path"): a session's real-time core,
//! the clocks, and the workers that step sessions at absolute deadlines.
//!
//! Per tick a session runs three named stages ([`SessionCore::tick`]): **drain** its bounded
//! lock-free command queue, **control** (kinematics, the operator model, the guide controller
//! and one simulation step), and **publish** a fixed-size [`Snapshot`] with `try_lock` (a reader
//! holding the lock costs one skipped publication, never a wait). Nothing here allocates, logs
//! or does I/O per tick; the one exception is inside Rapier's `step` (see `sim.rs`), which
//! allocates small work vectors.
//!
//! One file per type family: [`command`] (commands and the snapshot), [`shared`] (the lock-free
//! meeting point), [`tap`] (the recording queue), [`core`] (the tick), [`histogram`], [`clock`], [`worker`], [`runtime`].

pub mod clock;
pub mod command;
pub mod core;
pub mod histogram;
pub mod plant;
pub mod runtime;
pub mod shared;
pub mod tap;
pub mod worker;

pub use clock::{Clock, ManualClock, RealClock};
pub use command::{BlendSnapshot, Command, Snapshot};
pub use core::SessionCore;
pub use histogram::{Histogram, SessionTiming};
pub use plant::{ExternalCommand, ExternalPlant, Plant};
pub use runtime::Runtime;
pub use shared::{SessionShared, TICK_BUCKETS_US, TimingCounters};
pub use tap::{RecordTap, TAP_QUEUE};
pub use worker::{SessionInbox, Worker};

/// Control period, s.
pub const DT_S: f64 = 1e-3;
/// Control period, ns.
pub const PERIOD_NS: u64 = 1_000_000;
/// Commands a session queue holds.
pub const COMMAND_QUEUE: usize = 256;
/// Continuous-recording samples a session buffers between two drains (65 s at 1 kHz).
pub const SAMPLE_QUEUE: usize = 65_536;
/// Faults kept in the snapshot.
pub const FAULTS_KEPT: usize = 16;
