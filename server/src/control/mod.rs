//! The virtual-mechanism guide controller (paper Sec. 3 and 7.1, docs/architecture.md §4), with
//! the guide sets in [`blend`], the simulated operator in `operator.rs` and the joint torques in
//! `joint.rs`. Pure computation on fixed-size nalgebra types: no allocation, no I/O.

use nalgebra::{Isometry3, Vector3, Vector6};
use std::sync::Arc;
use vguide_shared::XSpline;
use vguide_shared::protocol::{Gains, GuideRef, Mode};
use vguide_shared::quat::{self, Quat};

pub mod blend;
mod joint;
mod operator;
pub use blend::{BlendOutput, GuideSet, GuideStatus};
pub use joint::{
    FRICTION_COMPENSATION_MOVING_RAD_PER_S, FRICTION_COMPENSATION_TORQUE_BAND, JointState,
    joint_torques, null_space_torque,
};
pub use operator::{HandModel, OperatorAction};

/// Time over which the guide force ramps in when a guided mode is entered (s): switching from
/// `free` to a guided mode while off the guide would otherwise be a force step of K·d.
pub const ENGAGE_RAMP_S: f64 = 0.2;

/// docs/architecture.md §4 "Engaging far from a guide": while a guided mode approaches the
/// guide, the guide force is at most this, N.
pub const APPROACH_MAX_FORCE_N: f64 = 30.0;
/// …and the guide torque at most this, N·m.
pub const APPROACH_MAX_TORQUE_N_M: f64 = 3.0;
/// The approach's terminal speed, m/s (and rad/s for the orientation at 2× this).
pub const APPROACH_SPEED_M_PER_S: f64 = 0.25;
/// The approach's terminal angular speed, rad/s.
pub const APPROACH_SPEED_RAD_PER_S: f64 = 0.5;
/// How far s_vm may run past an end of the guide, m (the virtual stops' overtravel).
pub const VM_OVERTRAVEL_M: f64 = 0.002;
/// T_stop: the time constant over which s_vm comes to rest at a virtual stop, s
/// (docs/architecture.md §4 "Virtual stops").
pub const VM_STOP_TIME_S: f64 = 0.01;
/// Within this distance of the VM the approach hands over to Eq. (4) even when the guide must
/// hold more than the caps (an operator pulling on the tool), m.
pub const APPROACH_DONE_M: f64 = 0.003;
/// …and within this angle, rad.
pub const APPROACH_DONE_RAD: f64 = 0.01;

/// A guide version attached to a session.
#[derive(Debug)]
pub struct ActiveGuide {
    pub guide: GuideRef,
    pub spline: XSpline,
}

/// The virtual mechanism as seen by the outside.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VmSample {
    pub s: f64,
    pub s_dot: f64,
    pub position: Vector3<f64>,
    pub orientation: Quat,
}

/// What the controller computed this tick.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GuideOutput {
    /// The guide's wrench on the tool `[f; τ]`, world (after β, ramp and saturation).
    pub wrench: Vector6<f64>,
    /// β(Y) (1 outside `soft`, 0 without a guide or in `free`).
    pub beta: f64,
    pub vm: Option<VmSample>,
    /// True while a guided mode is still approaching the guide (capped force).
    pub approaching: bool,
    /// d = ‖X − X_vm‖_L, the L-weighted distance of the tool to the VM, m (0 without a guide).
    pub distance_m: f64,
    /// H, the energy stored in the guide's spring as it acts this tick, J
    /// ([`spring_energy_j`]; docs/blending.md "Passivity").
    pub spring_energy_j: f64,
    /// D, the power the guide's damping dissipates this tick, W:
    /// (Ẋ − Ẋ_vm)ᵀ·B·(Ẋ − Ẋ_vm), times the factor that scales Eq. (4) (β, ramp).
    pub dissipation_w: f64,
}

/// The potential of one half (force or torque) of a saturated spring, J: ½·eᵀKe while
/// |Ke| ≤ F_max, beyond it the constant-force continuation F_max·|e| − F_max²·|e|/(2·|Ke|)
/// (for an isotropic K: F_max·|e| − F_max²/2k, the work a force capped at F_max does).
#[inline]
fn saturated_potential(k: &Vector3<f64>, e: &Vector3<f64>, max: f64) -> f64 {
    let ke = k.component_mul(e);
    let f = ke.norm();
    if f <= max {
        0.5 * e.dot(&ke)
    } else {
        let d = e.norm();
        max * d - max * max * d / (2.0 * f)
    }
}

/// docs/blending.md "Passivity": H = scale·(U(K_p, e_p, F_max) + U(K_r, e_r, τ_max)), the
/// energy the guide's (saturated) spring holds at the pose error e = X − X_vm, with `scale`
/// the factor applied to Eq. (4) this tick (β times the engagement ramp).
#[inline]
pub fn spring_energy_j(k: &Vector6<f64>, e: &Vector6<f64>, gains: &Gains, scale: f64) -> f64 {
    let kp = k.fixed_rows::<3>(0).into_owned();
    let kr = k.fixed_rows::<3>(3).into_owned();
    let ep = e.fixed_rows::<3>(0).into_owned();
    let er = e.fixed_rows::<3>(3).into_owned();
    scale
        * (saturated_potential(&kp, &ep, gains.max_force_n)
            + saturated_potential(&kr, &er, gains.max_torque_n_m))
}

/// The controller produced a non-finite value.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct NonFinite;

/// Sec. 7.1 soft guide: β(Y) = Y⁴ − 2Y² + 1 for Y ≤ 1, else 0.
#[inline]
pub fn soft_beta(y: f64) -> f64 {
    vguide_shared::edit::blend(y)
}

/// 6D pose error X_a − X_b: [p_a − p_b; rotation vector of q_a·q_b⁻¹], world.
#[inline]
pub fn pose_error(pa: &Vector3<f64>, qa: &Quat, pb: &Vector3<f64>, qb: &Quat) -> Vector6<f64> {
    let dp = pa - pb;
    let dr = quat::rotation_vector(&quat::mul(qa, &quat::conj(qb)));
    Vector6::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z)
}

/// Scales the force and torque halves of a wrench to at most `max_f` / `max_t` in norm.
/// A norm that overflows is not saturated into a finite value: it is reported as non-finite.
#[inline]
fn saturate(w: &mut Vector6<f64>, max_f: f64, max_t: f64) -> Result<(), NonFinite> {
    let f = w.fixed_rows::<3>(0).norm();
    let t = w.fixed_rows::<3>(3).norm();
    if !(f.is_finite() && t.is_finite()) {
        return Err(NonFinite);
    }
    if f > max_f {
        w.fixed_rows_mut::<3>(0).scale_mut(max_f / f);
    }
    if t > max_t {
        w.fixed_rows_mut::<3>(3).scale_mut(max_t / t);
    }
    Ok(())
}

/// The virtual-mechanism controller of one session.
#[derive(Debug)]
pub struct GuideController {
    pub gains: Gains,
    mode: Mode,
    guide: Option<Arc<ActiveGuide>>,
    s_vm: f64,
    s_dot: f64,
    /// Engagement ramp in [0, 1].
    engage: f64,
    /// Ticks spent approaching the guide since a guided mode was entered; `None` once engaged
    /// (or in `free`/`soft`).
    approach_ticks: Option<u32>,
    /// The approach's last wrench, blended into Eq. (4)'s over the engagement ramp.
    handover: Option<Vector6<f64>>,
}

/// Whether `mode` holds the tool on the guide with full stiffness.
fn is_guided(mode: Mode) -> bool {
    matches!(mode, Mode::Guided | Mode::GuidedTranslation)
}

/// docs/architecture.md §4 "Engaging far from a guide": the wrench that brings the tool to the
/// guide at a walking pace instead of Eq. (4)'s K·d, which is 200 N at 80 cm.
///
/// F = sat(−K∘e, F_a) − (F_a / v_a)·v, then |F| ≤ F_a (torque alike with T_a, ω_a), e = X − X_vm:
/// the spring pulls with at most F_a, and the damping F_a / v_a makes v_a the terminal speed.
/// Rows with K = 0 (the orientation in `guided_translation`) get neither pull nor damping.
/// Returns the wrench and whether the approach goes on: it ends once, for position and
/// orientation alike, Eq. (4) itself would stay within the cap (|K∘e| + |B∘v| ≤ F_a) or the
/// error is within [`APPROACH_DONE_M`] / [`APPROACH_DONE_RAD`] at under a tenth of the
/// approach speed (an operator holding the tool off: the guide then holds against them, after
/// the handover ramp).
fn approach_wrench(
    k: &Vector6<f64>,
    b: &Vector6<f64>,
    e: &Vector6<f64>,
    twist: &Vector6<f64>,
) -> (Vector6<f64>, bool) {
    let mut w = Vector6::zeros();
    let mut going_on = false;
    for (row, cap, speed, done) in [
        (
            0,
            APPROACH_MAX_FORCE_N,
            APPROACH_SPEED_M_PER_S,
            APPROACH_DONE_M,
        ),
        (
            3,
            APPROACH_MAX_TORQUE_N_M,
            APPROACH_SPEED_RAD_PER_S,
            APPROACH_DONE_RAD,
        ),
    ] {
        let k3 = k.fixed_rows::<3>(row);
        if k3.iter().all(|&v| v == 0.0) {
            continue;
        }
        let v = twist.fixed_rows::<3>(row);
        let mut pull = -k3.component_mul(&e.fixed_rows::<3>(row));
        let spring = pull.norm();
        let within_cap = spring + b.fixed_rows::<3>(row).component_mul(&v).norm() <= cap;
        let near_and_slow = e.fixed_rows::<3>(row).norm() <= done && v.norm() <= 0.1 * speed;
        if !(within_cap || near_and_slow) {
            going_on = true;
        }
        if spring > cap {
            pull *= cap / spring;
        }
        let mut f = pull - v * (cap / speed);
        let n = f.norm();
        if n > cap {
            f *= cap / n;
        }
        w.fixed_rows_mut::<3>(row).copy_from(&f);
    }
    (w, going_on)
}

impl GuideController {
    pub fn new(gains: Gains) -> Self {
        Self {
            gains,
            mode: Mode::Free,
            guide: None,
            s_vm: 0.0,
            s_dot: 0.0,
            engage: 0.0,
            approach_ticks: None,
            handover: None,
        }
    }

    /// True while a guided mode is still approaching the guide with a capped force.
    pub fn approaching(&self) -> bool {
        self.approach_ticks.is_some()
    }

    pub fn mode(&self) -> Mode {
        self.mode
    }

    pub fn guide(&self) -> Option<&Arc<ActiveGuide>> {
        self.guide.as_ref()
    }

    /// (s_vm, ṡ_vm).
    pub fn vm_state(&self) -> (f64, f64) {
        (self.s_vm, self.s_dot)
    }

    /// Sets the mode; entering a guided mode restarts the engagement ramp, and entering
    /// `guided`/`guided_translation` from another mode starts an approach (which ends at once
    /// when the tool is already near the guide).
    pub fn set_mode(&mut self, mode: Mode) {
        if mode != self.mode {
            let was_guided = self.mode != Mode::Free;
            let was_holding = is_guided(self.mode);
            self.mode = mode;
            if !was_guided {
                self.engage = 0.0;
            }
            self.approach_ticks = (is_guided(mode) && !was_holding).then_some(0);
            self.handover = None;
        }
    }

    /// Hot swap between two ticks: s_vm is re-projected so that X_vm moves as little as
    /// possible (the old X_vm is projected onto the new guide, or the tool when there was no
    /// guide), and ṡ_vm keeps the VM's velocity along the new tangent. Returns the old guide,
    /// which the caller disposes of off the real-time thread.
    pub fn set_guide(
        &mut self,
        guide: Option<Arc<ActiveGuide>>,
        tool: &Isometry3<f64>,
    ) -> Option<Arc<ActiveGuide>> {
        if let Some(new) = &guide {
            let (anchor_p, anchor_q, old_vel) = match &self.guide {
                Some(old) => {
                    let smp = old.spline.sample(self.s_vm);
                    (smp.position, smp.orientation, smp.jacobian * self.s_dot)
                }
                None => (
                    tool.translation.vector,
                    *tool.rotation.quaternion(),
                    Vector6::zeros(),
                ),
            };
            let proj = new.spline.project_global(&anchor_p, &anchor_q);
            let smp = new.spline.sample(proj.s);
            let l2 = new.spline.lever_arm_m().powi(2);
            let w = |a: &Vector6<f64>, b: &Vector6<f64>| {
                a.fixed_rows::<3>(0).dot(&b.fixed_rows::<3>(0))
                    + l2 * a.fixed_rows::<3>(3).dot(&b.fixed_rows::<3>(3))
            };
            let jj = w(&smp.jacobian, &smp.jacobian);
            self.s_vm = proj.s;
            self.s_dot = if jj > 0.0 {
                w(&smp.jacobian, &old_vel) / jj
            } else {
                0.0
            };
            if self.guide.is_none() && is_guided(self.mode) {
                // A first guide in a guided mode: the tool may be anywhere.
                self.approach_ticks = Some(0);
            }
        } else {
            self.s_dot = 0.0;
        }
        std::mem::replace(&mut self.guide, guide)
    }

    /// One control period.
    ///
    /// Eq. (4): F_c = K(X_vm − X) + B(Ẋ_vm − Ẋ), the rotational error the rotation vector of
    /// q_vm·q⁻¹ (world), Ẋ_vm = J_s·ṡ_vm.
    /// Eq. (9) with ṡ_cons = 0, explicit Euler:
    /// ṡ_vm = (B_s + J_sᵀBJ_s)⁻¹ [J_sᵀ(K(X − X_vm) + BẊ) + K_s(s_cons − s_vm)],
    /// s_cons = clamp(s_vm, 0, s_max) (virtual stops).
    /// Sec. 7.1 (`soft`): F = β(Y)·F_c, Y = ‖X − X_vm‖_L/d_max. `guided_translation` zeroes the
    /// rotational rows of K and B (force and VM dynamics). `free` applies no force but keeps the
    /// VM at the tool's closest point (projection) so that engaging a guided mode is smooth;
    /// so does `soft` beyond d_max.
    pub fn update(
        &mut self,
        tool: &Isometry3<f64>,
        twist: &Vector6<f64>,
        dt_s: f64,
    ) -> Result<GuideOutput, NonFinite> {
        self.update_tracking(tool, twist, dt_s, false)
    }

    /// [`Self::update`]; with `by_projection` the VM follows the tool's closest point (as in
    /// `free`) instead of Eq. (9): a guide of a set with (almost) no weight
    /// (docs/blending.md "Virtual mechanisms of the others").
    pub fn update_tracking(
        &mut self,
        tool: &Isometry3<f64>,
        twist: &Vector6<f64>,
        dt_s: f64,
        by_projection: bool,
    ) -> Result<GuideOutput, NonFinite> {
        let Some(guide) = &self.guide else {
            return Ok(GuideOutput {
                wrench: Vector6::zeros(),
                beta: 0.0,
                vm: None,
                approaching: false,
                distance_m: 0.0,
                spring_energy_j: 0.0,
                dissipation_w: 0.0,
            });
        };
        let g = &self.gains;
        let spline = &guide.spline;
        let mut k = Vector6::from(g.stiffness);
        let mut b = Vector6::from(g.damping);
        if self.mode == Mode::GuidedTranslation {
            k.fixed_rows_mut::<3>(3).fill(0.0);
            b.fixed_rows_mut::<3>(3).fill(0.0);
        }
        let smp = spline.sample(self.s_vm);
        let p = tool.translation.vector;
        let q = tool.rotation.quaternion();
        // e = X − X_vm.
        let e = pose_error(&p, q, &smp.position, &smp.orientation);
        let js = smp.jacobian;
        let x_vm_dot = js * self.s_dot;
        // Eq. (4).
        let f_c = -k.component_mul(&e) + b.component_mul(&(x_vm_dot - twist));
        // Soft guide: Y = ‖X − X_vm‖_L / d_max.
        let l = g.lever_arm_m;
        let distance_m = (e.fixed_rows::<3>(0).norm_squared()
            + l * l * e.fixed_rows::<3>(3).norm_squared())
        .sqrt();
        let y = distance_m / g.d_max_m;
        let beta = match self.mode {
            Mode::Soft => soft_beta(y),
            Mode::Free => 0.0,
            Mode::Guided | Mode::GuidedTranslation => 1.0,
        };
        let approach = match self.approach_ticks {
            Some(ticks) => {
                let (w, going_on) = approach_wrench(&k, &b, &e, twist);
                if going_on {
                    self.approach_ticks = Some(ticks.saturating_add(1));
                    Some(w)
                } else {
                    // Near enough for Eq. (4): after an approach, the engagement ramp blends
                    // from the approach's last wrench to Eq. (4)'s.
                    self.approach_ticks = None;
                    if ticks > 0 {
                        self.engage = 0.0;
                        self.handover = Some(w);
                    }
                    None
                }
            }
            None => None,
        };
        let (s_vm, s_dot) = if beta == 0.0 || approach.is_some() || by_projection {
            // No guide force (`free`, or `soft` beyond d_max): the VM only has to stay at the
            // tool's closest point for when the guide engages again. Eq. (9)'s explicit Euler
            // step is not stable far from the guide (the distance's curvature along s then
            // exceeds 2/dt), so the VM is re-projected (warm-started) instead.
            let pr = spline.project_local(&p, q, self.s_vm);
            let s_dot = if approach.is_none() {
                // ṡ is the tool's velocity along the tangent, ⟨J_s, Ẋ⟩_L / ⟨J_s, J_s⟩_L, not
                // the jump to the closest point: that would show in Eq. (4)'s damping as a
                // force step when the guide acts again (a guide of a set with a small weight
                // acts at once; in `soft`, one re-engaging inside d_max made 35 N steps).
                let lw = |a: &Vector6<f64>, b: &Vector6<f64>| {
                    a.fixed_rows::<3>(0).dot(&b.fixed_rows::<3>(0))
                        + l * l * a.fixed_rows::<3>(3).dot(&b.fixed_rows::<3>(3))
                };
                let jj = lw(&js, &js);
                if jj > 0.0 { lw(&js, twist) / jj } else { 0.0 }
            } else {
                (pr.s - self.s_vm) / dt_s
            };
            (pr.s, s_dot)
        } else {
            // Eq. (9).
            let s_cons = self.s_vm.clamp(0.0, spline.s_max());
            let num = js.dot(&(k.component_mul(&e) + b.component_mul(twist)))
                + g.vm_stiffness * (s_cons - self.s_vm);
            let den = g.vm_damping + js.dot(&b.component_mul(&js));
            // docs/architecture.md §4 "Virtual stops": s_vm stays within OVERTRAVEL_M of the
            // ends. Past an end X_vm is the end itself, so s_vm moving there moves nothing: a
            // dead zone whose stored travel made a tool pulled past the start ring at ±5 mm.
            // Approaching a stop, ṡ ≤ (stop − s_vm)/T_stop, so the VM comes to rest over
            // ~T_stop instead of in one tick (which is a step B·J_s·ṡ in Eq. (4)'s damping:
            // 9.8 N in one tick at the end of a guide).
            let (lo, hi) = (-VM_OVERTRAVEL_M, spline.s_max() + VM_OVERTRAVEL_M);
            let s_dot = (num / den).clamp(
                (lo - self.s_vm).min(0.0) / VM_STOP_TIME_S,
                (hi - self.s_vm).max(0.0) / VM_STOP_TIME_S,
            );
            let s_next = (self.s_vm + s_dot * dt_s).clamp(lo, hi);
            (s_next, (s_next - self.s_vm) / dt_s)
        };
        if self.mode != Mode::Free {
            self.engage = (self.engage + dt_s / ENGAGE_RAMP_S).min(1.0);
        }
        let mut wrench = match (approach, self.handover) {
            (Some(w), _) => w,
            (None, Some(from)) => from * (1.0 - self.engage) + f_c * (beta * self.engage),
            (None, None) => f_c * (beta * self.engage),
        };
        if self.engage >= 1.0 {
            self.handover = None;
        }
        saturate(&mut wrench, g.max_force_n, g.max_torque_n_m)?;
        // What the spring holds and the damping dissipates, for the blend's energy tank. An
        // approach is a spring capped at the approach's force (its handover is not counted).
        let (spring_energy_j, dissipation_w) = if approach.is_some() {
            let caps = Gains {
                max_force_n: APPROACH_MAX_FORCE_N,
                max_torque_n_m: APPROACH_MAX_TORQUE_N_M,
                ..*g
            };
            (spring_energy_j(&k, &e, &caps, 1.0), 0.0)
        } else {
            let scale = beta * self.engage;
            let rel = twist - x_vm_dot;
            (
                spring_energy_j(&k, &e, g, scale),
                scale * rel.dot(&b.component_mul(&rel)),
            )
        };
        if !(s_dot.is_finite() && s_vm.is_finite() && wrench.iter().all(|v| v.is_finite())) {
            return Err(NonFinite);
        }
        let vm = VmSample {
            s: self.s_vm,
            s_dot,
            position: smp.position,
            orientation: smp.orientation,
        };
        self.s_vm = s_vm;
        self.s_dot = s_dot;
        Ok(GuideOutput {
            wrench,
            beta,
            vm: Some(vm),
            approaching: approach.is_some(),
            distance_m,
            spring_energy_j,
            dissipation_w,
        })
    }
}
