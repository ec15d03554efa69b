//! What the user asked for. The panels and the 3D view draw the [`Model`](crate::model::Model)
//! and return actions; the app applies them after drawing (`app::AppState::apply`), so no
//! panel mutates the model or talks to the server itself (docs/architecture.md).

use crate::source::replay::ReplayControl;
use crate::view3d::GizmoKind;
use vguide_shared::KeyPoint;
use vguide_shared::protocol::{ClientMessage, Gains};

#[derive(Clone, Debug, PartialEq)]
pub enum Action {
    /// Watch a session from the server's list (as an observer).
    WatchSession(String),
    /// Create a realtime session (on this guide and scenario, if given) and control it; its
    /// id and token go in the page's URL.
    CreateSession {
        guide_id: Option<i64>,
        scenario: Option<String>,
    },
    /// Leave the session for the session picker.
    PickSession,
    /// Close the alert banner.
    DismissAlert,
    /// A message to the session over the data source (mode, record, hand, release, …).
    Send(ClientMessage),
    /// Select a key point (`None`: deselect).
    Select(Option<usize>),
    /// Preview the guide with key point `index` replaced (a gizmo drag in progress).
    PreviewKeyPoint { index: usize, key_point: KeyPoint },
    /// Replace key point `index` of the shown version (one edit, one new version).
    MoveKeyPoint { index: usize, key_point: KeyPoint },
    /// Insert a key point so that it gets `index`.
    InsertKeyPoint { index: usize, key_point: KeyPoint },
    /// Delete key point `index` (and deselect).
    DeleteKeyPoint { index: usize },
    /// Revert the guide to an earlier version (as a new version).
    RevertTo { version: u32 },
    /// Revert to the version before this viewer's last edit.
    Undo,
    /// Revert to the version an undo left.
    Redo,
    /// Move or rotate with the gizmo.
    SetGizmoKind(GizmoKind),
    /// Send these gains to the session.
    ApplyGains(Gains),
    /// Put the arm back at rest.
    ResetArm,
    /// Start recording the session as MCAP (docs/recordings.md).
    StartSessionRecording,
    /// Stop the session's MCAP recording.
    StopSessionRecording,
    /// Edit this guide of the session's set (its key points become the shown ones).
    EditMember { id: i64 },
    /// Play, pause, seek or step the replay.
    Replay(ReplayControl),
}
