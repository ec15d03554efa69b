//! How WebSocket state frames are encoded (docs/architecture.md §6, "Frame encodings").
//!
//! `?encoding=json` (the default) sends every message as a JSON text frame. With
//! `?encoding=binary` the `state` messages — nearly all the traffic — are binary frames holding
//! the same message as MessagePack (maps with the JSON's field names, so any MessagePack
//! library decodes it to the JSON's structure; quaternions `[w, x, y, z]` as everywhere);
//! every other message stays a JSON text frame.

use super::ServerMessage;
use serde::{Deserialize, Serialize};

/// A viewer's frame encoding (`?encoding=`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum FrameEncoding {
    /// JSON text frames.
    #[default]
    Json,
    /// `state` frames as MessagePack binary frames, the rest JSON.
    Binary,
}

/// Why a binary frame could not be read.
#[derive(Debug, thiserror::Error)]
#[error("bad MessagePack frame: {0}")]
pub struct BinaryFrameError(String);

/// A message as a binary frame: MessagePack, maps with field names.
pub fn encode_binary(msg: &ServerMessage) -> Result<Vec<u8>, BinaryFrameError> {
    rmp_serde::to_vec_named(msg).map_err(|e| BinaryFrameError(e.to_string()))
}

/// A binary frame's message.
pub fn decode_binary(bytes: &[u8]) -> Result<ServerMessage, BinaryFrameError> {
    rmp_serde::from_slice(bytes).map_err(|e| BinaryFrameError(e.to_string()))
}
