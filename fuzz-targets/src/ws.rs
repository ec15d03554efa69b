//! Target `ws_message`: a viewer's WebSocket text frame, parsed as the server parses it
//! (`server/src/api/ws.rs`) and applied to the session of the shared fixture (`fixture.rs`)
//! through the same call ([`vguide_server::api::ws::handle`]); then a few ticks.
//!
//! Checked: no panic; a parsed message serializes and parses back to itself; after the ticks,
//! the state frame viewers get has no `null` in an array (NaN) and the session has no
//! non-finite fault.

use crate::check::Finding;
use crate::fixture;
use crate::rest::{check_faults, null_in_array};
use vguide_server::api::ws;
use vguide_shared::protocol::ClientMessage;

/// Ticks run after each message, so the real-time core applies it.
const TICKS_PER_MESSAGE: u64 = 3;

pub fn run(data: &[u8]) -> Result<(), Finding> {
    // The WebSocket layer refuses text frames that are not UTF-8 (close code 1007).
    let Ok(text) = std::str::from_utf8(data) else {
        return Ok(());
    };
    let Ok(cm) = serde_json::from_str::<ClientMessage>(text) else {
        return Ok(());
    };
    let wire = serde_json::to_string(&cm).map_err(|e| Finding(format!("{cm:?}: {e}")))?;
    let back: ClientMessage = serde_json::from_str(&wire)
        .map_err(|e| Finding(format!("{cm:?} serialized as {wire} does not parse: {e}")))?;
    if back != cm {
        return Err(Finding(format!("{cm:?} came back as {back:?}")));
    }
    let f = fixture::get();
    let before = f.session.snapshot().fault_count;
    match cm {
        ClientMessage::Auth { token } => {
            let _ = f.session.access(Some(&token));
        }
        ClientMessage::Rate { rate_hz } => {
            let _ = ws::check_rate(rate_hz);
        }
        cm => {
            let _ = f.rt.block_on(ws::handle(&f.state, &f.session, cm));
            let _ = f.rt.block_on(f.session.step(TICKS_PER_MESSAGE));
        }
    }
    let frame: serde_json::Value = serde_json::from_slice(
        &f.session
            .state_frame(vguide_shared::protocol::FrameEncoding::Json),
    )
    .map_err(|e| Finding(format!("the state frame is not JSON: {e}")))?;
    // The binary frame is the same message.
    let bin = f
        .session
        .state_frame(vguide_shared::protocol::FrameEncoding::Binary);
    vguide_shared::protocol::decode_binary(&bin)
        .map_err(|e| Finding(format!("the binary state frame does not decode: {e}")))?;
    if let Some(path) = null_in_array(&frame, "") {
        return Err(Finding(format!("state frame: null (NaN?) at {path}")));
    }
    check_faults(f, before)
}
