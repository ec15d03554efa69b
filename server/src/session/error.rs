//! What can go wrong with a session, in domain terms (the API maps these to HTTP once, in
//! `api/error.rs`).

/// A session operation failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SessionError {
    /// No session with this id on this server.
    #[error("session {id} not found")]
    NotFound { id: String },
    /// The real-time core's command queue is full (it drains 1 kHz; retry).
    #[error("the session's command queue is full; retry")]
    QueueFull,
    /// `step` on a session that runs in real time.
    #[error("only sessions with `clock: manual` can be stepped; this one runs on its own clock")]
    NotManual,
    /// An operation only vguide's simulated arm allows (a reset) on an external robot.
    #[error(
        "the arm of this session is an external robot (`plant: external`): {action} is up to its driver"
    )]
    ExternalPlant { action: &'static str },
    /// The external plant's bridge socket could not be opened.
    #[error("the bridge socket could not be opened: {0}")]
    BridgeUnavailable(String),
    /// An input value is out of range; `field` names it.
    #[error("{field}: {reason}")]
    InvalidInput { field: String, reason: String },
    /// The session table is full; `frees_in_s` is when the idlest session will have been idle
    /// long enough to end (none when every session is in use or idle expiry is off).
    #[error("the server holds at most {max} sessions; delete one first{}", match frees_in_s {
        Some(s) => format!(" or retry in {s} s, when an idle session ends"),
        None => String::new(),
    })]
    TooManySessions { max: usize, frees_in_s: Option<u64> },
    /// Every real-time worker is full.
    #[error("no real-time worker has room")]
    RuntimeFull,
    /// A session with this id already runs here (a restore raced another).
    #[error("session {id} already runs on this server")]
    AlreadyRunning { id: String },
    /// The blocking task that stepped a manual session failed.
    #[error("stepping the session failed: {0}")]
    StepFailed(String),
}

impl SessionError {
    /// An out-of-range input naming its field.
    pub fn invalid(field: impl Into<String>, reason: impl Into<String>) -> Self {
        Self::InvalidInput {
            field: field.into(),
            reason: reason.into(),
        }
    }
}
