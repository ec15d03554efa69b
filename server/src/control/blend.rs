//! Several guides at once (docs/blending.md): one virtual mechanism per guide, their wrenches
//! blended by weights that an energy tank keeps passive. Fixed-size arrays only: no
//! allocation on the real-time thread.

use super::{ActiveGuide, GuideController, GuideOutput, NonFinite, VmSample};
use nalgebra::{Isometry3, Vector6};
use std::sync::Arc;
use vguide_shared::protocol::{BlendMode, BlendParams, Gains, GuideRef, MAX_GUIDES, Mode};

/// docs/blending.md "Hand-over": no weight moves by more than dt / HANDOVER_S per tick, so a
/// full switch between two guides takes at least this long, s.
pub const HANDOVER_S: f64 = 0.25;

/// docs/blending.md "Virtual mechanisms of the others": a guide whose weight is below this
/// tracks the tool's closest point by projection instead of Eq. (9). Small enough that the
/// change of VM dynamics at the switch moves the blended force by well under a newton: the
/// projection's metric (L-weighted) and Eq. (9)'s (K-weighted) put the VM of a guide the
/// tool is turned away from at different s, and its ṡ differs by up to ~1 m/s.
pub const PROJECT_BELOW_WEIGHT: f64 = 1e-3;

/// One guide of a set as the outside sees it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GuideStatus {
    pub guide: GuideRef,
    /// s_i of the guide's VM, m.
    pub s: f64,
    /// w_i.
    pub weight: f64,
    /// d_i = ‖X − X_vm,i‖_L, m.
    pub distance_m: f64,
}

/// What the set computed this tick.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BlendOutput {
    /// F = Σ w_i·F_i, world `[f; τ]`.
    pub wrench: Vector6<f64>,
    /// Σ w_i·β_i.
    pub beta: f64,
    /// The followed guide's VM (the largest weight).
    pub vm: Option<VmSample>,
    /// The followed guide is still approaching.
    pub approaching: bool,
    /// Σ w_i·H_i, the energy the weighted springs hold, J.
    pub stored_energy_j: f64,
}

/// The guides of one session, each with its own [`GuideController`] (Eq. 9 and Eq. 4 per
/// guide), and the weights that blend them.
#[derive(Debug)]
pub struct GuideSet {
    gains: Gains,
    mode: Mode,
    params: BlendParams,
    slots: [GuideController; MAX_GUIDES],
    /// Guides in use: `slots[..len]`.
    len: usize,
    weights: [f64; MAX_GUIDES],
    /// The weights are set from scratch at the next update (a new set).
    fresh: bool,
    /// The guide `nearest` currently follows.
    nearest: usize,
    followed: usize,
    tank_j: f64,
    status: [Option<GuideStatus>; MAX_GUIDES],
}

/// Index of the smallest value of `v` (the first of equals).
fn argmin(v: &[f64]) -> usize {
    let mut best = 0;
    for (i, &x) in v.iter().enumerate() {
        if x < v[best] {
            best = i;
        }
    }
    best
}

/// docs/blending.md "Weights", probabilistic (Raiola et al. 2017, Eq. 14):
/// w_i = exp(−d_i²/2σ²) / Σ_j exp(−d_j²/2σ²), computed as exp(−(d_i² − d_min²)/2σ²) / Σ so
/// that it never underflows to 0/0 far from every guide.
pub fn probabilistic_weights(d_m: &[f64], sigma_m: f64, out: &mut [f64]) {
    let d_min = d_m[argmin(d_m)];
    let mut sum = 0.0;
    for (o, &d) in out.iter_mut().zip(d_m) {
        *o = (-(d * d - d_min * d_min) / (2.0 * sigma_m * sigma_m)).exp();
        sum += *o;
    }
    for o in out.iter_mut() {
        *o /= sum;
    }
}

impl GuideSet {
    pub fn new(gains: Gains) -> Self {
        Self {
            gains,
            mode: Mode::Free,
            params: BlendParams::default(),
            slots: std::array::from_fn(|_| GuideController::new(gains)),
            len: 0,
            weights: [0.0; MAX_GUIDES],
            fresh: true,
            nearest: 0,
            followed: 0,
            tank_j: 0.0,
            status: [None; MAX_GUIDES],
        }
    }

    pub fn gains(&self) -> &Gains {
        &self.gains
    }

    pub fn set_gains(&mut self, gains: Gains) {
        self.gains = gains;
        for s in &mut self.slots {
            s.gains = gains;
        }
    }

    pub fn mode(&self) -> Mode {
        self.mode
    }

    pub fn set_mode(&mut self, mode: Mode) {
        self.mode = mode;
        for s in &mut self.slots {
            s.set_mode(mode);
        }
    }

    pub fn params(&self) -> &BlendParams {
        &self.params
    }

    /// Energy in the tank, J.
    pub fn tank_j(&self) -> f64 {
        self.tank_j
    }

    /// The followed guide (the largest weight; the first guide of a new set).
    pub fn guide(&self) -> Option<&Arc<ActiveGuide>> {
        self.slots[self.followed].guide()
    }

    /// Index of the followed guide.
    pub fn followed(&self) -> usize {
        self.followed
    }

    /// The status of every guide of the set as of the last update.
    pub fn status(&self) -> &[Option<GuideStatus>; MAX_GUIDES] {
        &self.status
    }

    /// (s_vm, ṡ_vm) of the followed guide.
    pub fn vm_state(&self) -> (f64, f64) {
        self.slots[self.followed].vm_state()
    }

    /// True while the followed guide is still approaching.
    pub fn approaching(&self) -> bool {
        self.slots[self.followed].approaching()
    }

    /// One guide, weight 1 (`PUT …/guide`): slot 0 is hot-swapped as a single guide always
    /// was, the other guides of a set are let go through `retire`.
    pub fn set_guide(
        &mut self,
        guide: Option<Arc<ActiveGuide>>,
        tool: &Isometry3<f64>,
        retire: &mut impl FnMut(Arc<ActiveGuide>),
    ) {
        let mut guides = [const { None }; MAX_GUIDES];
        guides[0] = guide;
        let params = BlendParams {
            blend: BlendMode::Single,
            ..self.params
        };
        self.set_guides(guides, params, tool, retire);
    }

    /// Attaches a set (the leading `Some`s of `guides`) or hot-swaps within one. Slot i
    /// hot-swaps from its own old guide (its VM re-projected, [`GuideController::set_guide`]);
    /// the weights carry over when the set keeps its size and blend, else they start afresh
    /// from the distances at the next tick with an empty tank. Old guides go to `retire`.
    pub fn set_guides(
        &mut self,
        guides: [Option<Arc<ActiveGuide>>; MAX_GUIDES],
        params: BlendParams,
        tool: &Isometry3<f64>,
        retire: &mut impl FnMut(Arc<ActiveGuide>),
    ) {
        let len = guides.iter().take_while(|g| g.is_some()).count();
        if len != self.len || params.blend != self.params.blend {
            self.fresh = true;
            self.tank_j = 0.0;
            self.nearest = 0;
            self.followed = 0;
        }
        for (slot, g) in self.slots.iter_mut().zip(guides) {
            if slot.guide().is_none() && g.is_none() {
                continue;
            }
            if let Some(old) = slot.set_guide(g, tool) {
                retire(old);
            }
        }
        self.len = len;
        self.params = params;
        self.tank_j = self.tank_j.min(params.tank_max_j);
        self.status[len..].fill(None);
        self.weights[len..].fill(0.0);
    }

    /// Re-anchors every VM at the tool (after a teleport or a bridge resuming).
    pub fn reanchor(&mut self, tool: &Isometry3<f64>) {
        for slot in &mut self.slots[..self.len] {
            if let Some(g) = slot.guide().cloned() {
                // `g` keeps the guide alive: nothing is freed on this thread.
                slot.set_guide(None, tool);
                slot.set_guide(Some(g), tool);
            }
        }
    }

    /// The weights this tick's distances ask for (before the hand-over and the tank).
    fn target_weights(&mut self, d_m: &[f64]) -> [f64; MAX_GUIDES] {
        let n = self.len;
        let mut target = [0.0; MAX_GUIDES];
        match self.params.blend {
            BlendMode::Single => target[0] = 1.0,
            BlendMode::Probabilistic => {
                probabilistic_weights(d_m, self.params.sigma_m, &mut target[..n])
            }
            BlendMode::Nearest => {
                let j = argmin(d_m);
                let cur = self.nearest.min(n - 1);
                self.nearest = if self.fresh || d_m[j] < d_m[cur] - self.params.hysteresis_m {
                    j
                } else {
                    cur
                };
                target[self.nearest] = 1.0;
            }
        }
        target
    }

    /// One control period of every guide and the blend.
    ///
    /// docs/blending.md: F = Σ w_i·F_i with F_i guide i's Eq. (4) wrench (its own β, ramp and
    /// saturation) and w the weights, which move towards the target weights by at most
    /// dt/[`HANDOVER_S`] per tick. With the energy tank, a weight step Δw costs
    /// ΔE = Σ Δw_i·H_i (H_i the energy in guide i's spring): a step the tank T cannot pay
    /// is scaled to T/ΔE of itself; a step that releases energy (ΔE < 0) fills the tank, as
    /// does the damping, T += Σ w_i·D_i·dt, with T ≤ T_max.
    pub fn update(
        &mut self,
        tool: &Isometry3<f64>,
        twist: &Vector6<f64>,
        dt_s: f64,
    ) -> Result<BlendOutput, NonFinite> {
        let n = self.len;
        if n == 0 {
            return Ok(BlendOutput::default());
        }
        let mut outs = [GuideOutput::default(); MAX_GUIDES];
        let mut d_m = [0.0; MAX_GUIDES];
        for i in 0..n {
            let idle = !self.fresh && n > 1 && self.weights[i] < PROJECT_BELOW_WEIGHT;
            outs[i] = self.slots[i].update_tracking(tool, twist, dt_s, idle)?;
            d_m[i] = outs[i].distance_m;
        }
        let target = self.target_weights(&d_m[..n]);
        if self.fresh {
            self.weights = target;
            self.fresh = false;
        } else {
            self.step_weights(&target, &outs[..n], dt_s);
        }
        let mut out = BlendOutput::default();
        let mut best = 0;
        for i in 0..n {
            let w = self.weights[i];
            out.wrench += outs[i].wrench * w;
            out.beta += outs[i].beta * w;
            out.stored_energy_j += outs[i].spring_energy_j * w;
            if w > self.weights[best] {
                best = i;
            }
            if self.params.energy_tank {
                self.tank_j += w * outs[i].dissipation_w * dt_s;
            }
            self.status[i] = match (self.slots[i].guide(), outs[i].vm) {
                (Some(g), Some(vm)) => Some(GuideStatus {
                    guide: g.guide,
                    s: vm.s,
                    weight: w,
                    distance_m: d_m[i],
                }),
                _ => None,
            };
        }
        self.tank_j = self.tank_j.min(self.params.tank_max_j);
        self.followed = best;
        out.vm = outs[best].vm;
        out.approaching = outs[best].approaching;
        if !(out.wrench.iter().all(|v| v.is_finite()) && self.tank_j.is_finite()) {
            return Err(NonFinite);
        }
        Ok(out)
    }

    /// Moves the weights towards `target`: rate-limited (hand-over), then paid for by the
    /// tank ([`Self::update`]).
    fn step_weights(&mut self, target: &[f64; MAX_GUIDES], outs: &[GuideOutput], dt_s: f64) {
        let n = outs.len();
        let mut step = [0.0; MAX_GUIDES];
        let mut largest = 0.0_f64;
        for i in 0..n {
            step[i] = target[i] - self.weights[i];
            largest = largest.max(step[i].abs());
        }
        let max_step = dt_s / HANDOVER_S;
        let mut alpha = if largest > max_step {
            max_step / largest
        } else {
            1.0
        };
        if self.params.energy_tank {
            let cost_j: f64 = (0..n)
                .map(|i| alpha * step[i] * outs[i].spring_energy_j)
                .sum();
            if cost_j > self.tank_j {
                // cost_j > T ≥ 0: scale the step to what the tank holds.
                alpha *= self.tank_j / cost_j;
                self.tank_j = 0.0;
            } else {
                self.tank_j -= cost_j;
            }
        }
        for i in 0..n {
            // A convex combination of two weight vectors: w ≥ 0, Σ w ≤ 1 hold.
            self.weights[i] = (self.weights[i] + alpha * step[i]).clamp(0.0, 1.0);
        }
    }
}

#[cfg(test)]
#[path = "blend_tests.rs"]
mod tests;
