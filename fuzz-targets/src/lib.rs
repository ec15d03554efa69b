//! The bodies of vguide's fuzz targets (docs/fuzzing.md). Each target takes the fuzzer's bytes
//! and returns `Err(Finding)` when an output computed from finite inputs is not finite (or an
//! invariant the server promises breaks); a panic is a finding too. The cargo-fuzz harness in
//! `fuzz/` turns a finding into a crash; `tests/replay.rs` replays the committed corpora and
//! crash reproducers on stable Rust.

mod check;
mod fixture;
pub mod guide;
pub mod rest;
pub mod urdf;
pub mod ws;

pub use check::Finding;

/// A fuzz target: its name (the cargo-fuzz binary and the corpus directory) and its body.
pub struct Target {
    pub name: &'static str,
    pub run: fn(&[u8]) -> Result<(), Finding>,
}

/// Every target, in the order `cargo xtask fuzz` runs them.
pub const TARGETS: [Target; 4] = [
    Target {
        name: "guide",
        run: guide::run,
    },
    Target {
        name: "ws_message",
        run: ws::run,
    },
    Target {
        name: "urdf",
        run: urdf::run,
    },
    Target {
        name: "rest",
        run: rest::run,
    },
];
