//! A session's real-time core and its tick: drain commands → control → publish.

use super::command::{Command, Snapshot};
use super::histogram::SessionTiming;
use super::shared::{SessionShared, TICK_BUCKETS_US};
use super::{COMMAND_QUEUE, DT_S, FAULTS_KEPT, PERIOD_NS};
use crate::control::{GuideController, HandModel, JointState, OperatorAction, joint_torques};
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

/// A session's real-time core: the simulated arm, its controller and operator.
pub struct SessionCore {
    pub(super) shared: Arc<SessionShared>,
    model: Arc<RobotModel>,
    sim: Sim,
    ctrl: GuideController,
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
    timing: SessionTiming,
    last: Snapshot,
}

impl SessionCore {
    /// A session at rest in configuration `q0`.
    pub fn new(
        model: Arc<RobotModel>,
        gains: Gains,
        q0: JointArray,
        shared: Arc<SessionShared>,
    ) -> Self {
        let mut sim = Sim::new(&model, DT_S, GRAVITY_M_PER_S2);
        sim.set_state(&q0, &[0.0; MAX_DOF]);
        let mut kin = Kinematics::default();
        model.forward(&q0, &GRAVITY_M_PER_S2, &mut kin);
        let mut core = Self {
            shared,
            model,
            sim,
            ctrl: GuideController::new(gains),
            operator: OperatorAction::Released,
            hand: HandModel::default(),
            kin,
            tick: 0,
            last_finite: (q0, [0.0; MAX_DOF]),
            q_rest: q0,
            faults: [None; FAULTS_KEPT],
            fault_count: 0,
            sample_period_ticks: 0,
            timing: SessionTiming::default(),
            last: Snapshot::default(),
        };
        core.publish(&TickOutput::default());
        core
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
                    if let Some(old) = self.ctrl.set_guide(g, &self.kin.world_from_tcp) {
                        // Dropped by the next non-real-time caller of `send`/`snapshot`.
                        let _ = self.shared.retired.push(old);
                    }
                } else {
                    self.fault(FaultKind::GuideRejected);
                }
            }
            Command::SetGains(g) => {
                if g.validate().is_ok() {
                    self.ctrl.gains = g;
                } else {
                    self.fault(FaultKind::NonFiniteCommand);
                }
            }
            Command::SetConfiguration(q) => {
                if q.iter().all(|v| v.is_finite()) {
                    self.sim.set_state(&q, &[0.0; MAX_DOF]);
                    self.model.forward(&q, &GRAVITY_M_PER_S2, &mut self.kin);
                    self.last_finite = (q, [0.0; MAX_DOF]);
                    self.q_rest = q;
                    if let Some(g) = self.ctrl.guide().cloned() {
                        // Re-anchor the VM at the new tool pose.
                        self.ctrl.set_guide(None, &self.kin.world_from_tcp);
                        self.ctrl.set_guide(Some(g), &self.kin.world_from_tcp);
                    }
                } else {
                    self.fault(FaultKind::NonFiniteCommand);
                }
            }
            Command::StartSampling { period_ticks } => {
                self.sample_period_ticks = period_ticks.max(1)
            }
            Command::StopSampling => self.sample_period_ticks = 0,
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
        let mut q = self.sim.q();
        let mut dq = self.sim.dq();
        if !(q.iter().chain(dq.iter()).all(|v| v.is_finite())) {
            self.fault(FaultKind::NonFiniteState);
            (q, dq) = (self.last_finite.0, [0.0; MAX_DOF]);
            self.sim.set_state(&q, &dq);
        }
        self.last_finite = (q, dq);
        self.model.forward(&q, &GRAVITY_M_PER_S2, &mut self.kin);
        let twist = self.kin.jacobian * crate::robot::JointVector::from(dq);
        let tool = self.kin.world_from_tcp;
        let hand_wrench = self.operator.wrench(&self.hand, &tool, &twist);
        let (guide_wrench, beta, approaching, vm) = match self.ctrl.update(&tool, &twist, DT_S) {
            Ok(out) => (out.wrench, out.beta, out.approaching, out.vm),
            Err(_) => {
                self.fault(FaultKind::NonFiniteOutput);
                (Vector6::zeros(), 0.0, false, None)
            }
        };
        // docs/architecture.md §4 "Joint friction": a held arm is led without friction, a
        // released one is stopped by it.
        let held = (self.operator != OperatorAction::Released).then_some(&hand_wrench);
        let mut tau = joint_torques(
            &self.model,
            &self.kin,
            &JointState {
                q: &q,
                dq: &dq,
                q_rest: &self.q_rest,
            },
            &guide_wrench,
            &self.ctrl.gains,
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
        self.sim.step(&tau, f, tool.translation.vector, t);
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
            operator_wrench: hand_wrench,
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
        };
        self.last = snap;
        if let Ok(mut s) = self.shared.snapshot.try_lock() {
            *s = snap;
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

    /// Simulation state (q, q̇) for tests.
    pub fn state(&self) -> (JointArray, JointArray) {
        (self.sim.q(), self.sim.dq())
    }
}
