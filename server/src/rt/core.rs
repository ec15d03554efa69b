//! A session's real-time core and its tick: drain commands → control → publish.

use super::command::{Command, Snapshot};
use super::histogram::SessionTiming;
use super::shared::{SessionShared, TICK_BUCKETS_US};
use super::{COMMAND_QUEUE, DT_S, FAULTS_KEPT, PERIOD_NS};

/// A measured tool force above this holds the arm (friction handling as for a held hand), N.
const HELD_FORCE_N: f64 = 2.0;
use super::plant::{ExternalPlant, Plant};
use crate::control::{GuideSet, HandModel, JointState, OperatorAction, joint_torques};
use crate::robot::{GRAVITY_M_PER_S2, JointArray, Kinematics, MAX_DOF, RobotModel};
use crate::sim::Sim;
use nalgebra::{Vector3, Vector6};
use std::sync::Arc;
use std::sync::atomic::Ordering;
use vguide_shared::KeyPoint;
use vguide_shared::protocol::{Fault, FaultKind, Gains, TickStats};

/// What the control stage computed, for the publish stage.
#[derive(Clone, Copy, Debug, Default)]
struct TickOutput {
    /// The guide's wrench on the tool `[f; τ]`, world.
    force: Vector6<f64>,
    beta: f64,
    approaching: bool,
    vm: Option<crate::control::VmSample>,
    /// The operator's wrench on the tool, world.
    operator_wrench: Vector6<f64>,
    /// Tool twist `[v; ω]`, world.
    twist: Vector6<f64>,
}

/// A session's real-time core: the arm (simulated or external), its controller and operator.
pub struct SessionCore {
    pub(super) shared: Arc<SessionShared>,
    model: Arc<RobotModel>,
    plant: Plant,
    ctrl: GuideSet,
    operator: OperatorAction,
    hand: HandModel,
    kin: Kinematics,
    tick: u64,
    last_finite: (JointArray, JointArray),
    /// The null-space rest posture of a 7-joint arm: the configuration the session started
    /// in or was last put in (docs/robots.md "Redundant arms").
    q_rest: JointArray,
    faults: [Option<Fault>; FAULTS_KEPT],
    fault_count: u64,
    sample_period_ticks: u32,
    /// The session recording's tap and its period in ticks.
    record: Option<(Arc<super::tap::RecordTap>, u32)>,
    timing: SessionTiming,
    last: Snapshot,
}

impl SessionCore {
    /// A session of the simulated arm at rest in configuration `q0`.
    pub fn new(
        model: Arc<RobotModel>,
        gains: Gains,
        q0: JointArray,
        shared: Arc<SessionShared>,
    ) -> Self {
        let mut sim = Sim::new(&model, DT_S, GRAVITY_M_PER_S2);
        sim.set_state(&q0, &[0.0; MAX_DOF]);
        Self::with_plant(model, gains, q0, shared, Plant::Rapier(Box::new(sim)))
    }

    /// A session of an external plant (docs/bridge.md), assumed at rest in `q0` until the
    /// bridge delivers its first state.
    pub fn new_external(
        model: Arc<RobotModel>,
        gains: Gains,
        q0: JointArray,
        shared: Arc<SessionShared>,
        command: vguide_shared::protocol::BridgeCommandKind,
    ) -> Self {
        let plant = Plant::External(Box::new(ExternalPlant::new(command, q0)));
        Self::with_plant(model, gains, q0, shared, plant)
    }

    fn with_plant(
        model: Arc<RobotModel>,
        gains: Gains,
        q0: JointArray,
        shared: Arc<SessionShared>,
        plant: Plant,
    ) -> Self {
        let mut kin = Kinematics::default();
        model.forward(&q0, &GRAVITY_M_PER_S2, &mut kin);
        let mut core = Self {
            shared,
            model,
            plant,
            ctrl: GuideSet::new(gains),
            operator: OperatorAction::Released,
            hand: HandModel::default(),
            kin,
            tick: 0,
            last_finite: (q0, [0.0; MAX_DOF]),
            q_rest: q0,
            faults: [None; FAULTS_KEPT],
            fault_count: 0,
            sample_period_ticks: 0,
            record: None,
            timing: SessionTiming::default(),
            last: Snapshot::default(),
        };
        core.publish(&TickOutput::default());
        core
    }

    /// Joints of the session's robot.
    pub fn dof(&self) -> usize {
        self.model.dof()
    }

    pub fn shared(&self) -> &Arc<SessionShared> {
        &self.shared
    }

    pub fn timing(&self) -> &SessionTiming {
        &self.timing
    }

    /// The last published snapshot (also available without a lock here).
    pub fn last(&self) -> &Snapshot {
        &self.last
    }

    fn fault(&mut self, kind: FaultKind) {
        let slot = (self.fault_count as usize) % FAULTS_KEPT;
        self.faults[slot] = Some(Fault {
            tick: self.tick,
            kind,
        });
        self.fault_count += 1;
    }

    fn apply(&mut self, cmd: Command) {
        match cmd {
            Command::SetMode(m) => self.ctrl.set_mode(m),
            Command::SetOperator(op) => {
                if op.is_finite() {
                    self.operator = op;
                } else {
                    self.fault(FaultKind::NonFiniteCommand);
                }
            }
            Command::SetGuide(g) => {
                let valid = g.as_ref().is_none_or(|g| g.spline.s_max().is_finite());
                if valid {
                    // Old guides are dropped by the next non-real-time caller of
                    // `send`/`snapshot`.
                    let retired = &self.shared.retired;
                    self.ctrl
                        .set_guide(g, &self.kin.world_from_tcp, &mut |old| {
                            let _ = retired.push(old);
                        });
                } else {
                    self.fault(FaultKind::GuideRejected);
                }
            }
            Command::SetGuides { guides, params } => {
                let valid = params.validate().is_ok()
                    && guides
                        .iter()
                        .flatten()
                        .all(|g| g.spline.s_max().is_finite());
                if valid {
                    let retired = &self.shared.retired;
                    self.ctrl
                        .set_guides(guides, params, &self.kin.world_from_tcp, &mut |old| {
                            let _ = retired.push(old);
                        });
                } else {
                    self.fault(FaultKind::GuideRejected);
                }
            }
            Command::SetGains(g) => {
                if g.validate().is_ok() {
                    self.ctrl.set_gains(g);
                } else {
                    self.fault(FaultKind::NonFiniteCommand);
                }
            }
            Command::SetConfiguration(q) => {
                if q.iter().all(|v| v.is_finite()) {
                    self.plant.set_state(&q, &[0.0; MAX_DOF]);
                    self.model.forward(&q, &GRAVITY_M_PER_S2, &mut self.kin);
                    self.last_finite = (q, [0.0; MAX_DOF]);
                    self.q_rest = q;
                    // Re-anchor the VMs at the new tool pose.
                    self.ctrl.reanchor(&self.kin.world_from_tcp);
                } else {
                    self.fault(FaultKind::NonFiniteCommand);
                }
            }
            Command::StartSampling { period_ticks } => {
                self.sample_period_ticks = period_ticks.max(1)
            }
            Command::StopSampling => self.sample_period_ticks = 0,
            Command::StartRecording { tap, period_ticks } => {
                tap.set_attached(true);
                if let Some((old, _)) = self.record.replace((tap, period_ticks.max(1))) {
                    old.set_attached(false);
                }
            }
            Command::StopRecording => {
                // The writer holds its own reference until it sees `attached` cleared, so
                // this drop only decrements a count.
                if let Some((tap, _)) = self.record.take() {
                    tap.set_attached(false);
                }
            }
        }
    }

    /// One control period, in three stages: `drain_commands` → `control` → `publish`.
    pub fn tick(&mut self) {
        self.drain_commands();
        let out = self.control();
        self.publish(&out);
    }

    /// Stage 1: apply the commands queued since the last tick (at most [`COMMAND_QUEUE`]).
    fn drain_commands(&mut self) {
        for _ in 0..COMMAND_QUEUE {
            let Some(cmd) = self.shared.commands.pop() else {
                break;
            };
            self.apply(cmd);
        }
    }

    /// Stage 2: plant state → kinematics → operator and guide wrenches → joint torques (Eq. 5
    /// plus gravity compensation) → one simulation step; continuous-recording samples.
    /// A non-finite state or output falls back to the last finite state / gravity
    /// compensation and records a fault.
    fn control(&mut self) -> TickOutput {
        let mut q = self.plant.q();
        let mut dq = self.plant.dq();
        if !(q.iter().chain(dq.iter()).all(|v| v.is_finite())) {
            self.fault(FaultKind::NonFiniteState);
            (q, dq) = (self.last_finite.0, [0.0; MAX_DOF]);
            self.plant.set_state(&q, &dq);
        }
        self.last_finite = (q, dq);
        self.model.forward(&q, &GRAVITY_M_PER_S2, &mut self.kin);
        let twist = self.kin.jacobian * crate::robot::JointVector::from(dq);
        let tool = self.kin.world_from_tcp;
        let hand_wrench = self.operator.wrench(&self.hand, &tool, &twist);
        let (mut guide_wrench, beta, approaching, vm) = match self.ctrl.update(&tool, &twist, DT_S)
        {
            Ok(out) => (out.wrench, out.beta, out.approaching, out.vm),
            Err(_) => {
                self.fault(FaultKind::NonFiniteOutput);
                (Vector6::zeros(), 0.0, false, None)
            }
        };
        // docs/bridge.md "Hold": no state for the bridge timeout → no guide force.
        let ext = self.plant.external();
        if ext.is_some_and(|e| e.hold) {
            guide_wrench = Vector6::zeros();
        }
        // What acts on the tool besides the guide: the virtual hand, or what a real robot's
        // force/torque sensor measures (docs/bridge.md "The operator's push").
        let measured = ext.and_then(|e| e.measured_wrench);
        let push = measured.unwrap_or(hand_wrench);
        // docs/architecture.md §4 "Joint friction": a held arm is led without friction, a
        // released one is stopped by it.
        let held = (self.operator != OperatorAction::Released
            || measured.is_some_and(|w| w.fixed_rows::<3>(0).norm() > HELD_FORCE_N))
        .then_some(&push);
        let mut tau = joint_torques(
            &self.model,
            &self.kin,
            &JointState {
                q: &q,
                dq: &dq,
                q_rest: &self.q_rest,
            },
            &guide_wrench,
            self.ctrl.gains(),
            held,
        );
        if !tau.iter().all(|v| v.is_finite()) {
            self.fault(FaultKind::NonFiniteOutput);
            tau = self.kin.gravity_torque.into();
            if !tau.iter().all(|v| v.is_finite()) {
                tau = [0.0; MAX_DOF];
            }
        }
        let hand_ok = hand_wrench.iter().all(|v| v.is_finite());
        let (f, t) = if hand_ok {
            (
                hand_wrench.fixed_rows::<3>(0).into_owned(),
                hand_wrench.fixed_rows::<3>(3).into_owned(),
            )
        } else {
            (Vector3::zeros(), Vector3::zeros())
        };
        match &mut self.plant {
            Plant::Rapier(sim) => sim.step(&tau, f, tool.translation.vector, t),
            Plant::External(e) => {
                if e.hold {
                    // Gravity only (docs/bridge.md "Hold").
                    tau = self.kin.gravity_torque.into();
                }
                e.out = super::plant::ExternalCommand {
                    seq_echo: e.seq,
                    tau,
                    guide_wrench,
                    hand_wrench: if hand_ok {
                        hand_wrench
                    } else {
                        Vector6::zeros()
                    },
                    tool_point_m: tool.translation.vector,
                    guided: vm.is_some() && !e.hold,
                    hold: e.hold,
                };
            }
        }
        self.tick += 1;
        if self.sample_period_ticks > 0 && self.tick.is_multiple_of(self.sample_period_ticks as u64)
        {
            let kp = KeyPoint::new(tool.translation.vector, *tool.rotation.quaternion());
            if self.shared.samples.push(kp).is_err() {
                self.shared.dropped_samples.fetch_add(1, Ordering::Relaxed);
            }
        }
        TickOutput {
            force: guide_wrench,
            beta,
            approaching,
            vm,
            operator_wrench: push,
            twist,
        }
    }

    /// Stage 3: the snapshot of this tick, published without waiting.
    fn publish(&mut self, out: &TickOutput) {
        let snap = Snapshot {
            tick: self.tick,
            time_s: self.tick as f64 * DT_S,
            mode: self.ctrl.mode(),
            guide: self.ctrl.guide().map(|g| g.guide),
            q: self.last_finite.0,
            dq: self.last_finite.1,
            world_from_tcp: self.kin.world_from_tcp,
            tool_twist: out.twist.into(),
            vm: out.vm,
            force: out.force.into(),
            beta: out.beta,
            approaching: out.approaching,
            operator_wrench: out.operator_wrench.into(),
            hand: match self.operator {
                OperatorAction::Hand(h) => Some(h),
                _ => None,
            },
            stats: TickStats {
                ticks: self.tick,
                missed_deadlines: self.timing.missed_deadlines,
                tick_us: self.last.stats.tick_us,
                lateness_us: self.last.stats.lateness_us,
            },
            faults: self.faults,
            fault_count: self.fault_count,
            world_from_link: self.kin.world_from_link,
            sampling: self.sample_period_ticks > 0,
            blend: super::command::BlendSnapshot {
                params: *self.ctrl.params(),
                guides: *self.ctrl.status(),
                followed: self.ctrl.followed(),
                tank_j: self.ctrl.tank_j(),
            },
        };
        self.last = snap;
        if let Ok(mut s) = self.shared.snapshot.try_lock() {
            *s = snap;
        }
        if let Some((tap, period)) = &self.record
            && self.tick.is_multiple_of(*period as u64)
        {
            tap.push(&snap);
        }
    }

    /// Records this tick's timing; percentiles are refreshed every 100 ticks.
    pub fn record_timing(&mut self, tick_ns: u64, lateness_ns: u64) {
        self.timing.tick.record(tick_ns);
        self.timing.lateness.record(lateness_ns);
        let missed = lateness_ns > PERIOD_NS;
        if missed {
            self.timing.missed_deadlines += 1;
        }
        let us = tick_ns as f64 / 1e3;
        let b = TICK_BUCKETS_US
            .iter()
            .position(|&le| us <= le)
            .unwrap_or(TICK_BUCKETS_US.len());
        let sh = &self.shared;
        sh.tick_buckets[b].fetch_add(1, Ordering::Relaxed);
        sh.tick_sum_ns.fetch_add(tick_ns, Ordering::Relaxed);
        sh.ticks.fetch_add(1, Ordering::Relaxed);
        if missed {
            sh.missed.fetch_add(1, Ordering::Relaxed);
        }
        if self.tick % 100 == 1 || self.timing.tick.count() < 100 {
            self.last.stats.tick_us = self.timing.tick.percentiles_us();
            self.last.stats.lateness_us = self.timing.lateness.percentiles_us();
        }
        self.last.stats.missed_deadlines = self.timing.missed_deadlines;
    }

    /// Plant state (q, q̇) for tests.
    pub fn state(&self) -> (JointArray, JointArray) {
        (self.plant.q(), self.plant.dq())
    }

    /// The external plant, if this session has one (the bridge reads its command).
    pub fn external(&self) -> Option<&ExternalPlant> {
        self.plant.external()
    }

    /// Delivers an external plant's state (validated finite by the bridge's decoder): used
    /// by the next tick. Clears a hold.
    ///
    /// The first state, and the first after a hold, may put the arm anywhere (it is where the
    /// robot is, not where the last tick thought it was): the guide's virtual mechanism is
    /// re-anchored at the new tool pose, as after a reset, so the guide does not spring the
    /// tool towards where its mechanism was (docs/bridge.md "Hold").
    pub fn deliver_state(
        &mut self,
        seq: u64,
        q: &[f64],
        dq: &[f64],
        measured_wrench: Option<[f64; 6]>,
    ) {
        let n = self.model.dof();
        let Some(e) = self.plant.external_mut() else {
            return;
        };
        e.q[..n].copy_from_slice(&q[..n]);
        e.dq[..n].copy_from_slice(&dq[..n]);
        e.measured_wrench = measured_wrench.map(Vector6::from);
        e.seq = seq;
        let (resumed, reanchor) = (e.hold, e.hold || !e.connected);
        e.hold = false;
        e.connected = true;
        let q = e.q;
        if resumed {
            self.fault(FaultKind::BridgeResumed);
        }
        if reanchor {
            self.model.forward(&q, &GRAVITY_M_PER_S2, &mut self.kin);
            self.ctrl.reanchor(&self.kin.world_from_tcp);
        }
    }

    /// Puts an external plant on hold (no state for the bridge timeout), recording a
    /// `bridge_timeout` fault; its command becomes gravity only, no guide force, until a
    /// state arrives ([`Self::deliver_state`]).
    pub fn hold_external(&mut self) {
        let gravity: JointArray = self.kin.gravity_torque.into();
        let tool_point_m = self.kin.world_from_tcp.translation.vector;
        let Some(e) = self.plant.external_mut() else {
            return;
        };
        if !e.hold {
            e.hold = true;
            e.out = super::plant::ExternalCommand {
                seq_echo: e.seq,
                tau: gravity,
                tool_point_m,
                hold: true,
                ..Default::default()
            };
            self.fault(FaultKind::BridgeTimeout);
            // No tick runs without a state (lockstep): show the fault now.
            self.last.faults = self.faults;
            self.last.fault_count = self.fault_count;
            if let Ok(mut s) = self.shared.snapshot.try_lock() {
                *s = self.last;
            }
        }
    }
}
