//! What can go wrong while teaching, in domain terms (mapped to HTTP once, in `api/error.rs`).

use crate::guides::GuidesError;
use crate::session::SessionError;
use crate::storage::StorageError;
use vguide_shared::protocol::RecordingKind;

/// A teaching call failed. Every rejection leaves the recording as it was.
#[derive(Debug, thiserror::Error)]
pub enum TeachError {
    /// `record` in `guided`, where nothing can be taught.
    #[error(
        "in `guided` mode the guide holds position and orientation: record key points in \
         `free`, orientations in `guided_translation`, a new portion in `soft`"
    )]
    WrongMode,
    /// A recording of another kind is in progress.
    #[error("a {kind:?} recording is in progress; finish or cancel it first")]
    RecordingInProgress { kind: RecordingKind },
    /// The guide cannot change under a recording.
    #[error("finish or cancel the recording before changing the guide")]
    GuideChangeDuringRecording,
    /// Orientations and portions need a guide attached.
    #[error("teaching orientations or recording a portion needs a guide attached to the session")]
    NoGuide,
    /// The virtual mechanism is not running (no guide in the real-time core yet).
    #[error("the virtual mechanism is not running (no guide attached)")]
    NoVirtualMechanism,
    /// The tool has not moved since the last record.
    #[error(
        "the tool is within {spacing_mm} mm of the previous key point; move it before recording again"
    )]
    TooClose { spacing_mm: f64 },
    /// Finish or cancel without a recording.
    #[error("nothing was recorded: press record first")]
    NoRecording,
    /// Stop sampling when nothing is being sampled.
    #[error("no continuous sampling is running")]
    NotSampling,
    /// Finish with an empty recording.
    #[error("the recording is empty")]
    EmptyRecording,
    /// A guide needs at least two key points.
    #[error("a guide needs at least {need} key points, {got} recorded")]
    TooFewKeyPoints { got: usize, need: usize },
    /// An input is out of range; `field` names it.
    #[error("{field}: {reason}")]
    InvalidInput { field: &'static str, reason: String },
    /// Building or storing the guide version failed.
    /// Finishing would write a guide, and the session may not (docs/architecture.md §11).
    #[error(transparent)]
    Access(#[from] crate::auth::AuthError),
    #[error(transparent)]
    Guides(#[from] GuidesError),
    /// The library of a `finish {library}` (docs/blending.md "Libraries").
    #[error(transparent)]
    Library(#[from] crate::library::LibraryError),
    /// The session refused a command.
    #[error(transparent)]
    Session(#[from] SessionError),
    /// Storing the recording failed.
    #[error(transparent)]
    Storage(#[from] StorageError),
}
