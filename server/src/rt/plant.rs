//! What a session's tick controls: vguide's Rapier arm, or an external plant whose state the
//! bridge delivers and whose command the bridge sends (docs/bridge.md).

use crate::robot::{JointArray, MAX_DOF};
use crate::sim::Sim;
use nalgebra::{Vector3, Vector6};
use vguide_shared::protocol::BridgeCommandKind;

/// The arm a session's core controls.
pub enum Plant {
    Rapier(Box<Sim>),
    External(Box<ExternalPlant>),
}

/// An external robot as the core sees it: the last state the bridge delivered, and the
/// command the last tick computed for it.
#[derive(Clone, Debug)]
pub struct ExternalPlant {
    pub command_kind: BridgeCommandKind,
    pub q: JointArray,
    pub dq: JointArray,
    /// A force/torque sensor's wrench at the tool, world `[f; τ]`, if the robot sends one.
    pub measured_wrench: Option<Vector6<f64>>,
    /// The seq of the state in `q`, `dq`.
    pub seq: u64,
    /// No state for the bridge timeout: the tick commands zero guide force (gravity only).
    pub hold: bool,
    /// A state has arrived since the session began.
    pub connected: bool,
    /// What the last tick computed.
    pub out: ExternalCommand,
}

/// The last tick's command for an external plant (encoded by the bridge).
#[derive(Clone, Copy, Debug, Default)]
pub struct ExternalCommand {
    pub seq_echo: u64,
    /// Joint torques, N·m (joint-torque commands).
    pub tau: JointArray,
    /// The guide's wrench at the tool, world (wrench commands).
    pub guide_wrench: Vector6<f64>,
    /// The virtual hand's wrench at the tool, world.
    pub hand_wrench: Vector6<f64>,
    /// Where the wrenches act, world, m.
    pub tool_point_m: Vector3<f64>,
    pub guided: bool,
    pub hold: bool,
}

impl ExternalPlant {
    /// At rest in `q0` until the first state arrives.
    pub fn new(command_kind: BridgeCommandKind, q0: JointArray) -> Self {
        Self {
            command_kind,
            q: q0,
            dq: [0.0; MAX_DOF],
            measured_wrench: None,
            seq: 0,
            hold: false,
            connected: false,
            out: ExternalCommand::default(),
        }
    }
}

impl Plant {
    pub fn q(&self) -> JointArray {
        match self {
            Plant::Rapier(s) => s.q(),
            Plant::External(e) => e.q,
        }
    }

    pub fn dq(&self) -> JointArray {
        match self {
            Plant::Rapier(s) => s.dq(),
            Plant::External(e) => e.dq,
        }
    }

    /// Puts a simulated arm in a state; an external robot is where it is (its state comes
    /// from the bridge; resets are refused before they reach the core).
    pub fn set_state(&mut self, q: &JointArray, dq: &JointArray) {
        if let Plant::Rapier(s) = self {
            s.set_state(q, dq);
        }
    }

    pub fn external(&self) -> Option<&ExternalPlant> {
        match self {
            Plant::External(e) => Some(e),
            Plant::Rapier(_) => None,
        }
    }

    pub fn external_mut(&mut self) -> Option<&mut ExternalPlant> {
        match self {
            Plant::External(e) => Some(e),
            Plant::Rapier(_) => None,
        }
    }
}
