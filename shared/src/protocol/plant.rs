//! What a session's plant is: vguide's own Rapier arm, or an external robot or simulator
//! behind the UDP bridge (docs/bridge.md). The bridge's datagrams are in [`crate::bridge`].

use serde::{Deserialize, Serialize};

/// The plant a session controls.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum PlantKind {
    /// vguide's simulated arm (Rapier multibody).
    #[default]
    Rapier,
    /// A robot driver or simulator streaming its state over the bridge.
    External,
}

/// What the bridge commands an external plant.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum BridgeCommandKind {
    /// Joint torques, N·m: the guide's wrench through Jᵀ, gravity compensation, the
    /// null-space posture and friction handling, as for the Rapier arm.
    #[default]
    JointTorque,
    /// The guide's wrench at the tool, world `[f; τ]`: the robot compensates its own gravity.
    Wrench,
}

/// `POST /api/v1/sessions` response, external plants: where and how to connect the bridge.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct BridgeEndpoint {
    /// `udp://HOST:PORT` (`--bridge-bind`).
    pub endpoint: String,
    /// 64 hex digits; the first state datagram carries it (as 32 bytes), afterwards only
    /// that source address is accepted. Returned once.
    pub token: String,
    pub command: BridgeCommandKind,
    /// No state for this long → `hold` commands and a `bridge_timeout` fault.
    pub timeout_ms: u32,
}

/// The bridge's counters and link state, in the session state of an external plant.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct BridgeStatus {
    pub command: BridgeCommandKind,
    /// The accepted client, `IP:PORT` (none before the first valid token).
    pub client: Option<String>,
    /// True while no state arrived for `timeout_ms`: commands carry `hold`.
    pub hold: bool,
    /// Datagrams received, valid or not.
    pub received: u64,
    /// States used by a tick.
    pub accepted: u64,
    /// Commands sent.
    pub commands: u64,
    /// Commands the socket refused to send.
    pub send_errors: u64,
    /// States never seen (gaps in seq).
    pub lost: u64,
    /// States superseded by a newer one before a tick used them (realtime clock).
    pub late: u64,
    /// States with a seq already used.
    pub duplicated: u64,
    /// States older than one already used.
    pub reordered: u64,
    /// Datagrams that are no state (length, magic, joint count) or carry a non-finite number.
    pub malformed: u64,
    /// States of another protocol version.
    pub wrong_version: u64,
    /// States with a wrong token, or from an address other than the accepted one without a
    /// valid token.
    pub rejected: u64,
    /// Times the link timed out (each also a `bridge_timeout` fault).
    pub timeouts: u64,
    /// The last accepted seq.
    pub last_seq: u64,
}
