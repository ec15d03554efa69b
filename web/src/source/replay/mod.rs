//! Replaying a session recording (`/?recording=ID`, docs/recordings.md "Replay"): the MCAP
//! file is downloaded once, decoded ([`decode()`]) and played ([`Player`]) through the same
//! [`DataSource`](super::DataSource) interface as the live session, so the scene, the plots and
//! the panels are the live ones; the timeline panel drives it with [`ReplayControl`]s.

pub mod decode;
mod player;
#[cfg(target_arch = "wasm32")]
mod remote;

pub use decode::{DecodeError, Recording, decode};
pub use player::Player;
#[cfg(target_arch = "wasm32")]
pub use remote::ReplaySource;

use std::sync::Arc;

/// The speeds offered, × real time.
pub const SPEEDS: [f64; 5] = [0.25, 0.5, 1.0, 2.0, 4.0];

/// What the timeline asks of a replay.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ReplayControl {
    Play,
    Pause,
    /// × real time, clamped to [`SPEEDS`]' range.
    Speed(f64),
    /// To this time, s since the recording started.
    Seek(f64),
    /// This many frames forward (negative: back); pauses.
    Step(i64),
}

/// An event on the timeline.
#[derive(Clone, Debug, PartialEq)]
pub struct TimelineMark {
    pub t_s: f64,
    pub kind: String,
    pub label: String,
}

/// What the timeline panel shows of a replay.
#[derive(Clone, Debug, PartialEq)]
pub struct Timeline {
    /// The recording's id.
    pub recording: String,
    /// The recording could not be loaded, and why.
    pub error: Option<String>,
    /// Downloaded and decoded.
    pub loaded: bool,
    /// s since the recording started.
    pub position_s: f64,
    pub duration_s: f64,
    pub playing: bool,
    /// × real time.
    pub speed: f64,
    /// The frame shown (index) and how many there are.
    pub frame: usize,
    pub frames: usize,
    pub marks: Arc<[TimelineMark]>,
    /// The file ends before its footer (the server stopped while recording).
    pub truncated: bool,
    /// Download and decoding time, ms, and the file's size, bytes.
    pub load_ms: f64,
    pub bytes: usize,
}

impl Timeline {
    /// A replay still loading, or failed to (`error`).
    pub fn loading(recording: &str, error: Option<String>) -> Self {
        Self {
            recording: recording.into(),
            error,
            loaded: false,
            position_s: 0.0,
            duration_s: 0.0,
            playing: false,
            speed: 1.0,
            frame: 0,
            frames: 0,
            marks: Arc::from(Vec::new()),
            truncated: false,
            load_ms: 0.0,
            bytes: 0,
        }
    }
}

#[cfg(test)]
mod tests;
