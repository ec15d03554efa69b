//! Where the viewer's session data comes from: one interface for the live WebSocket and for
//! a recorded session replayed from its MCAP file (`replay`), so that the model, the panels
//! and the 3D view never know which (docs/architecture.md). A source yields `ServerMessage`s (the hello,
//! state frames, events) and accepts client messages.

#[cfg(target_arch = "wasm32")]
mod live;

pub mod replay;

#[cfg(target_arch = "wasm32")]
pub use live::LiveSource;

use replay::{ReplayControl, Timeline};

use vguide_shared::protocol::{ClientMessage, ServerMessage};

/// What happened at the source.
#[allow(clippy::large_enum_variant)] // consumed at once, never stored
#[derive(Clone, Debug, PartialEq)]
pub enum SourceEvent {
    /// The source opened (a live connection was established, a replay started).
    Opened,
    /// A message of the session.
    Message(ServerMessage),
    /// The source closed, and why (a live source reconnects by itself).
    Closed(String),
    /// Time jumped (a replay was sought): what was drawn over time (the plots) starts over.
    Rewound,
}

/// A source of session data.
pub trait DataSource {
    /// Keeps the source going (a live source connects and reconnects; a replay advances to
    /// `now_s`, the viewer's clock, s) and returns what happened since the last call.
    fn poll(&mut self, now_s: f64) -> Vec<SourceEvent>;

    /// Sends a client message (a live source drops it while disconnected; a replay ignores
    /// it).
    fn send(&mut self, msg: &ClientMessage);

    /// When the last message other than a state frame arrived, Unix ms (0 before the first):
    /// a latency test hook.
    fn event_arrived_unix_ms(&self) -> f64;

    /// A replay's timeline (none for a live session).
    fn timeline(&self) -> Option<Timeline> {
        None
    }

    /// What the timeline asks (a live session has none to obey).
    fn control(&mut self, _c: ReplayControl) {}
}

/// A scripted source for tests: events are queued by the test, messages sent are kept.
#[cfg(test)]
pub(crate) mod scripted {
    use super::{DataSource, SourceEvent};
    use std::cell::RefCell;
    use std::rc::Rc;
    use vguide_shared::protocol::ClientMessage;

    #[derive(Clone, Default)]
    pub struct Scripted {
        pub events: Rc<RefCell<Vec<SourceEvent>>>,
        pub sent: Rc<RefCell<Vec<ClientMessage>>>,
    }

    impl DataSource for Scripted {
        fn poll(&mut self, _now_s: f64) -> Vec<SourceEvent> {
            std::mem::take(&mut *self.events.borrow_mut())
        }
        fn send(&mut self, msg: &ClientMessage) {
            self.sent.borrow_mut().push(msg.clone());
        }
        fn event_arrived_unix_ms(&self) -> f64 {
            0.0
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::model::fixtures;
    use vguide_shared::protocol::{ServerMessage, decode_binary, encode_binary};

    /// A binary state frame (MessagePack) reads back as the message, as its JSON does.
    #[test]
    fn binary_state_frames_decode_to_the_message() {
        let mut state = fixtures::state([0.45, 0.1, 0.3]);
        state.force = [1.5, -2.25, 1e-9, 0.0, 0.0, 3.0];
        state.vm = None;
        let msg = ServerMessage::State {
            state,
            server_time_ms: 1.7e12 + 0.125,
        };
        let bin = encode_binary(&msg).unwrap();
        let json = serde_json::to_vec(&msg).unwrap();
        assert_eq!(decode_binary(&bin).unwrap(), msg);
        assert!(decode_binary(&json).is_err());
    }
}
