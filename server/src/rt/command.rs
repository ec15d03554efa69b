//! What crosses into a session's real-time core ([`Command`]) and what comes out of it every
//! tick ([`Snapshot`]).

use super::FAULTS_KEPT;
use crate::control::GuideStatus;
use crate::control::{ActiveGuide, OperatorAction};
use crate::robot::{JointArray, MAX_DOF};
use nalgebra::Isometry3;
use std::sync::Arc;
use vguide_shared::KeyPoint;
use vguide_shared::protocol::{
    BlendParams, Fault, Gains, GuideRef, HandPose, MAX_GUIDES, Mode, TickStats,
};

/// A command for a session's real-time core.
#[derive(Debug)]
pub enum Command {
    SetMode(Mode),
    SetOperator(OperatorAction),
    /// Attach, replace (hot swap) or detach the guide.
    SetGuide(Option<Arc<ActiveGuide>>),
    /// Attach or hot-swap a set of guides (the leading `Some`s) blended by `params`
    /// (docs/blending.md).
    SetGuides {
        guides: [Option<Arc<ActiveGuide>>; MAX_GUIDES],
        params: BlendParams,
    },
    SetGains(Gains),
    /// Teleport the arm to a configuration at rest (scenario start, tests); it also becomes
    /// the rest posture of a 7-joint arm's null space.
    SetConfiguration(JointArray),
    /// Push the tool pose into the sample queue every `period_ticks` ticks.
    StartSampling {
        period_ticks: u32,
    },
    StopSampling,
    /// Push every `period_ticks`-th snapshot into `tap` (a session recording).
    StartRecording {
        tap: Arc<super::tap::RecordTap>,
        period_ticks: u32,
    },
    /// Let go of the recording tap.
    StopRecording,
}

/// Everything the outside sees of a session, copied out every tick. Fixed size, `Copy`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Snapshot {
    pub tick: u64,
    pub time_s: f64,
    pub mode: Mode,
    pub guide: Option<GuideRef>,
    pub q: JointArray,
    pub dq: JointArray,
    pub world_from_tcp: Isometry3<f64>,
    pub tool_twist: [f64; 6],
    pub vm: Option<crate::control::VmSample>,
    pub force: [f64; 6],
    pub beta: f64,
    pub approaching: bool,
    pub operator_wrench: [f64; 6],
    pub hand: Option<HandPose>,
    pub stats: TickStats,
    pub faults: [Option<Fault>; FAULTS_KEPT],
    pub fault_count: u64,
    pub world_from_link: [Isometry3<f64>; MAX_DOF],
    pub sampling: bool,
    pub blend: BlendSnapshot,
}

/// The guide set as of a tick (docs/blending.md).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BlendSnapshot {
    pub params: BlendParams,
    /// One entry per guide of the set, in its order.
    pub guides: [Option<GuideStatus>; MAX_GUIDES],
    pub followed: usize,
    pub tank_j: f64,
}

impl Default for Snapshot {
    fn default() -> Self {
        Self {
            tick: 0,
            time_s: 0.0,
            mode: Mode::Free,
            guide: None,
            q: [0.0; MAX_DOF],
            dq: [0.0; MAX_DOF],
            world_from_tcp: Isometry3::identity(),
            tool_twist: [0.0; 6],
            vm: None,
            force: [0.0; 6],
            beta: 0.0,
            approaching: false,
            operator_wrench: [0.0; 6],
            hand: None,
            stats: TickStats::default(),
            faults: [None; FAULTS_KEPT],
            fault_count: 0,
            world_from_link: [Isometry3::identity(); MAX_DOF],
            sampling: false,
            blend: BlendSnapshot::default(),
        }
    }
}

impl Snapshot {
    /// Faults, oldest first.
    pub fn fault_list(&self) -> Vec<Fault> {
        let n = (self.fault_count as usize).min(FAULTS_KEPT);
        let start = self.fault_count as usize % FAULTS_KEPT;
        (0..n)
            .filter_map(|k| self.faults[(start + FAULTS_KEPT - n + k) % FAULTS_KEPT])
            .collect()
    }

    /// The TCP pose as a key point.
    pub fn tool_pose(&self) -> KeyPoint {
        KeyPoint::new(
            self.world_from_tcp.translation.vector,
            *self.world_from_tcp.rotation.quaternion(),
        )
    }
}
