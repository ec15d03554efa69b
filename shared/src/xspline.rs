//! The 6D XSpline (paper Sec. 6, Eqs. (43)–(46)): Akima position and SQUAD orientation on one
//! coupled parameter s, its analytic Jacobian J_s, and projection of a pose onto it.
//!
//! J_s is never zero (`docs/guide-math.md`): where the curve X(t) = (p(t), q(t)) is stationary
//! (dp/dt = 0 and ω = 0 at once, e.g. at an end whose Akima end rule gives d_0 = 0), the
//! parameterized J_s = X'(t)·dt/ds is 0·∞, and its limit, the unit limit tangent (the direction
//! of the first non-vanishing derivative X'' or X'''), is used instead. A zero J_s would make
//! the virtual mechanism's driving term J_sᵀ(K(X − X_vm) + BẊ) vanish and trap the operator.

use crate::akima::{self, Akima3};
use crate::arclen::ArcLengthMap;
use crate::guide::{GuideError, GuideSpec, KeyPoint, Parameterization};
use crate::pchip::Pchip;
use crate::quat::{self, Quat};
use crate::squad::Squad;
use nalgebra::{Vector3, Vector6};

/// Floor of the `chord` curve speed, as a fraction of the local chord speed. Near a
/// stationary point of the curve (σ = |X'(t)|_L → 0) the true dX/ds = X'(t)·g'(s) of `chord`
/// vanishes; instead J_s = T̂·max(σ, CHORD_MIN_SPEED_RATIO·c(t))·g'(s), with T̂ the unit (or
/// limit) tangent and c(t) the local chord speed per unit t: at key point k the mean coupled
/// chord length of its segments, ½(d_x(k−1) + d_x(k)) (one segment at the ends), linear in
/// between so that J_s stays continuous across knots. The virtual mechanism is then driven as
/// if the curve moved at 5 % of its chord speed (|J_s|_L ≈ 0.05 there; `arc_length` has
/// exactly 1), and passes the point instead of creeping towards it. Elsewhere (in practice
/// everywhere but such neighbourhoods) J_s = dX/ds exactly.
pub const CHORD_MIN_SPEED_RATIO: f64 = 0.05;

/// Smallest metric norm |J_s|_L of the `chord` Jacobian. PCHIP's end-slope rule sets g'(s) = 0
/// at an end whose first chord is much longer than the next, so dX/ds vanishes there although
/// the curve does not stop; J_s is T̂·CHORD_MIN_NORM where |X'·g'|_L is smaller, so that it is
/// never zero (a virtual mechanism at that end then leaves it exponentially fast) and still
/// within 1e-7·(1 + 1/L) of dX/ds per component.
pub const CHORD_MIN_NORM: f64 = 1e-7;

/// The curve is taken as stationary where its metric speed σ(t) = |X'(t)|_L is at most this
/// fraction of the segment's coupled chord length d_x(i) (σ per unit t): X'/σ would then be
/// dominated by rounding (≈ 1e-16 relative), and the limit tangent is used.
const STATIONARY_REL: f64 = 1e-9;
/// The limit tangent uses X'' unless |X''|_L is at most this fraction of d_x(i) (X'' = 0 at a
/// point where X' has a double zero, e.g. dp/dt = 3m(1 − 2u)² inside a segment); then X'''.
const SECOND_DERIVATIVE_REL: f64 = 1e-7;

/// The map g: s → t.
#[derive(Clone, Debug, PartialEq)]
enum SMap {
    /// Eq. (30): PCHIP through (s_i, t_i) with s_i the cumulative coupled (chord) distance.
    Chord(Pchip),
    /// True metric arc length (see [`crate::arclen`]).
    ArcLength(ArcLengthMap),
}

/// A point of the guide with its derivative.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GuideSample {
    /// Guide parameter (m, coupled units).
    pub s: f64,
    /// Recording parameter t = g(s).
    pub t: f64,
    /// Position p(s), world frame, m.
    pub position: Vector3<f64>,
    /// Orientation q(s), world_from_tool, unit quaternion.
    pub orientation: Quat,
    /// Eq. (46): J_s(s) = [dp/ds; ω/ds] (6×1), ω in the world frame; never zero (see the
    /// module documentation, [`CHORD_MIN_SPEED_RATIO`] and [`CHORD_MIN_NORM`]).
    pub jacobian: Vector6<f64>,
}

/// Result of projecting a pose onto the guide.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Projection {
    /// Closest s.
    pub s: f64,
    /// Distance in the L-weighted metric √(|Δp|² + L²θ²), m.
    pub distance_m: f64,
}

/// A built guide: X_vm(s) = (Akima(g(s)), Squad(g(s))), s ∈ [0, s_max].
#[derive(Clone, Debug, PartialEq)]
pub struct XSpline {
    spec: GuideSpec,
    position: Akima3,
    orientation: Squad,
    map: SMap,
    knot_s: Vec<f64>,
    s_max: f64,
    /// Per segment, the coupled chord length d_x(i) (m): the scale of σ on it.
    chord_m: Vec<f64>,
    /// Per key point, the mean chord length of its one or two segments (m), interpolated
    /// linearly in between for the continuous `chord` speed floor.
    knot_chord_m: Vec<f64>,
}

impl XSpline {
    /// Validates `spec` and builds the guide.
    pub fn new(spec: &GuideSpec) -> Result<Self, GuideError> {
        let (spec, chord_m) = spec.validated_with_distances()?;
        let points: Vec<Vector3<f64>> = spec.key_points.iter().map(KeyPoint::p).collect();
        let quats: Vec<Quat> = spec.key_points.iter().map(KeyPoint::q).collect();
        let position = Akima3::new(&points);
        let orientation = Squad::new(&quats);
        let l = spec.lever_arm_m;
        let (map, knot_s) = match spec.parameterization {
            Parameterization::Chord => {
                // Sec. 6.1: s_0 = 0, s_{i+1} = s_i + d_x(i).
                let mut s = Vec::with_capacity(spec.key_points.len());
                s.push(0.0);
                for d in &chord_m {
                    let last = *s.last().unwrap_or(&0.0);
                    s.push(last + d);
                }
                let t: Vec<f64> = (0..s.len()).map(|i| i as f64).collect();
                (SMap::Chord(Pchip::new(&s, &t)), s)
            }
            Parameterization::ArcLength => {
                let segments = position.segments();
                let splits = interior_stationary_points(&position, &orientation, l, &chord_m);
                let map = ArcLengthMap::new(segments, &splits, |t| {
                    let (i, u) = akima::locate(segments, t);
                    let (_, dp) = position.eval_local(i, u);
                    let (_, w) = orientation.eval_with_omega_local(i, u);
                    (dp.norm_squared() + l * l * w.norm_squared()).sqrt()
                });
                let knot_s = map.knot_s().to_vec();
                (SMap::ArcLength(map), knot_s)
            }
        };
        let s_max = *knot_s.last().unwrap_or(&0.0);
        if !(s_max.is_finite() && s_max > 0.0) {
            return Err(GuideError::InvalidParameter {
                field: "key_points",
                reason: format!("the guide has no length (s_max = {s_max})"),
            });
        }
        let n = chord_m.len();
        let knot_chord_m = (0..=n)
            .map(|k| match k {
                0 => chord_m[0],
                k if k == n => chord_m[n - 1],
                k => 0.5 * (chord_m[k - 1] + chord_m[k]),
            })
            .collect();
        Ok(Self {
            spec,
            position,
            orientation,
            map,
            knot_s,
            s_max,
            chord_m,
            knot_chord_m,
        })
    }

    /// The validated spec this guide was built from (quaternions renormalized).
    pub fn spec(&self) -> &GuideSpec {
        &self.spec
    }

    /// Lever arm L, m.
    pub fn lever_arm_m(&self) -> f64 {
        self.spec.lever_arm_m
    }

    /// Length of the guide in s.
    pub fn s_max(&self) -> f64 {
        self.s_max
    }

    /// s of each key point (s_0 = 0, s_{N−1} = s_max).
    pub fn knot_s(&self) -> &[f64] {
        &self.knot_s
    }

    /// Number of Chebyshev pieces of the arc-length map (0 for `chord`).
    pub fn arc_length_pieces(&self) -> usize {
        match &self.map {
            SMap::Chord(_) => 0,
            SMap::ArcLength(m) => m.pieces(),
        }
    }

    /// t = g(s) and dg/ds ≥ 0; s clamped to [0, s_max]. In `arc_length`, dg/ds = 1/σ(t) is
    /// unbounded at a stationary point of the curve; it is capped there at a large finite value
    /// (see `docs/guide-math.md`). In `chord`, g is increasing; the rounding of a zero PCHIP end
    /// slope (≈ −1e-15) is clamped to 0.
    #[inline]
    pub fn t_of_s(&self, s: f64) -> (f64, f64) {
        match &self.map {
            SMap::Chord(_) => self.t_and_rate(s),
            SMap::ArcLength(m) => m.t_of_s(s),
        }
    }

    /// t = g(s), and dg/ds where `chord` needs it (`arc_length` normalizes J_s instead).
    #[inline(always)]
    fn t_and_rate(&self, s: f64) -> (f64, f64) {
        match &self.map {
            SMap::Chord(p) => {
                let (t, dg) = p.eval(s);
                (t, dg.max(0.0))
            }
            SMap::ArcLength(m) => (m.t_only(s), f64::NAN),
        }
    }

    /// Eq. (43): X_vm(s) = (p(g(s)), q(g(s))).
    #[inline]
    pub fn pose(&self, s: f64) -> (Vector3<f64>, Quat) {
        let (t, _) = self.t_and_rate(s);
        let (i, u) = akima::locate(self.position.segments(), t);
        (
            self.position.eval_local(i, u).0,
            self.orientation.eval_local(i, u),
        )
    }

    /// Pose and the Eq. (46) Jacobian J_s, computed analytically.
    ///
    /// With X'(t) = [dp/dt; ω(t)] and σ = |X'|_L = √(|dp/dt|² + L²|ω|²):
    /// `arc_length`: J_s = X'/σ (dt/ds = 1/σ, so |J_s|_L = 1 to rounding);
    /// `chord`: J_s = X'·g'(s), with σ floored at [`CHORD_MIN_SPEED_RATIO`] of the local chord
    /// speed and |J_s|_L at [`CHORD_MIN_NORM`], along T̂ = X'/σ.
    /// At a stationary point (σ ≤ 1e-9·d_x(i)) X'/σ is replaced by its limit, the unit limit
    /// tangent T̂ = ±X''/|X''|_L, or X'''/|X'''|_L where X'' vanishes too (see
    /// the private `limit_tangent`).
    #[inline]
    pub fn sample(&self, s: f64) -> GuideSample {
        let s = s.clamp(0.0, self.s_max);
        let (t, dg) = self.t_and_rate(s);
        let (i, u) = akima::locate(self.position.segments(), t);
        let (p, dp) = self.position.eval_local(i, u);
        let (q, w) = self.orientation.eval_with_omega_local(i, u);
        let l2 = self.spec.lever_arm_m * self.spec.lever_arm_m;
        let sigma = (dp.norm_squared() + l2 * w.norm_squared()).sqrt();
        let x_t = Vector6::new(dp.x, dp.y, dp.z, w.x, w.y, w.z);
        let stationary = sigma.is_nan() || sigma <= STATIONARY_REL * self.chord_m[i];
        let jacobian = match &self.map {
            SMap::ArcLength(_) => {
                if stationary {
                    self.limit_tangent(i, u)
                } else {
                    x_t * (1.0 / sigma)
                }
            }
            SMap::Chord(_) => {
                let c = &self.knot_chord_m;
                let floor = CHORD_MIN_SPEED_RATIO * ((1.0 - u) * c[i] + u * c[i + 1]);
                let j = if sigma >= floor {
                    x_t * dg
                } else if stationary {
                    self.limit_tangent(i, u) * (floor * dg)
                } else {
                    x_t * (floor * dg / sigma)
                };
                // |j|_L = max(σ, floor)·g′ (T̂ has unit norm; σ is NaN only when stationary).
                let norm = sigma.max(floor) * dg;
                if norm >= CHORD_MIN_NORM {
                    j
                } else if stationary {
                    self.limit_tangent(i, u) * CHORD_MIN_NORM
                } else {
                    x_t * (CHORD_MIN_NORM / sigma)
                }
            }
        };
        GuideSample {
            s,
            t,
            position: p,
            orientation: q,
            jacobian,
        }
    }

    /// The unit (L-metric) limit tangent of the curve at a stationary point, segment i, u = t − i:
    /// lim X'(t')/|X'(t')|_L as t' → t from the right (from the left at the guide's far end).
    ///
    /// Taylor: X'(t + δ) = X''·δ + X'''·δ²/2 + …, so the limit is X''/|X''|_L (−X''/|X''|_L from
    /// the left, a cusp where the guide reverses), or X'''/|X'''|_L from both sides where X''
    /// vanishes too. X'' = [2c₂ + 6c₃u; dω/dt] and X''' = [6c₃; d²ω/dt²] (exact cubic
    /// derivatives for the position, finite differences of ω inside the segment for the
    /// orientation, see [`Squad`]). If all of these vanish, the segment's chord direction
    /// [p_{i+1} − p_i; rotation vector of q_{i+1}·q_i⁻¹] is used.
    #[cold]
    fn limit_tangent(&self, i: usize, u: f64) -> Vector6<f64> {
        let l2 = self.spec.lever_arm_m * self.spec.lever_arm_m;
        let norm = |v: &Vector6<f64>| {
            (v.fixed_rows::<3>(0).norm_squared() + l2 * v.fixed_rows::<3>(3).norm_squared()).sqrt()
        };
        let six = |a: Vector3<f64>, b: Vector3<f64>| Vector6::new(a.x, a.y, a.z, b.x, b.y, b.z);
        let tol = SECOND_DERIVATIVE_REL * self.chord_m[i];
        let (p2, p3) = self.position.higher_derivatives_local(i, u);
        let d2 = six(p2, self.orientation.omega_rate_local(i, u, 1));
        let n2 = norm(&d2);
        if n2 > tol {
            let from_left = i + 1 == self.position.segments() && u >= 1.0;
            return d2 * (if from_left { -1.0 } else { 1.0 } / n2);
        }
        let d3 = six(p3, self.orientation.omega_rate_local(i, u, 2));
        let n3 = norm(&d3);
        if n3 > tol {
            return d3 * (1.0 / n3);
        }
        let (a, b) = (&self.spec.key_points[i], &self.spec.key_points[i + 1]);
        let chord = six(
            b.p() - a.p(),
            quat::rotation_vector(&quat::mul(&b.q(), &quat::conj(&a.q()))),
        );
        chord * (1.0 / norm(&chord))
    }

    /// The L-weighted pose distance √(|p_a − p_b|² + L²·θ(q_a, q_b)²).
    #[inline]
    pub fn pose_distance(&self, pa: &Vector3<f64>, qa: &Quat, pb: &Vector3<f64>, qb: &Quat) -> f64 {
        let l = self.spec.lever_arm_m;
        let th = quat::angle_between(qa, qb);
        ((pa - pb).norm_squared() + l * l * th * th).sqrt()
    }

    /// Gradient of ½d(s)² (d the L-weighted distance to (p, q)) and the Gauss–Newton curvature.
    ///
    /// With e_p = p − p(s) and δ = rotation vector of q·q(s)⁻¹ (world), d|δ|/ds = −δ̂ᵀω_s
    /// exactly (the SO(3) Jacobian leaves δ itself unchanged), so the gradient is exact:
    /// ∂(½d²)/∂s = −(J_pᵀe_p + L²·J_ωᵀδ), and J_pᵀJ_p + L²J_ωᵀJ_ω (= 1 in `arc_length`).
    #[inline]
    fn distance_gradient(&self, p: &Vector3<f64>, q: &Quat, s: f64) -> (f64, f64, f64, f64) {
        let l2 = self.spec.lever_arm_m.powi(2);
        let smp = self.sample(s);
        let ep = p - smp.position;
        let eth = quat::rotation_vector(&quat::mul(q, &quat::conj(&smp.orientation)));
        let jp = smp.jacobian.fixed_rows::<3>(0);
        let jw = smp.jacobian.fixed_rows::<3>(3);
        let grad = -(jp.dot(&ep) + l2 * jw.dot(&eth));
        let gn = jp.norm_squared() + l2 * jw.norm_squared();
        let dist = (ep.norm_squared() + l2 * eth.norm_squared()).sqrt();
        (smp.s, grad, gn, dist)
    }

    /// Local projection from `s_init`: the local minimum of the L-weighted distance reached by
    /// descending from the start (the warm start used under a moving arm). The distance never
    /// increases from its value at `s_init`.
    ///
    /// Newton on the exact gradient of ½d², with a Gauss–Newton first step and secant curvature
    /// afterwards, kept inside a bracket [lo, hi] that holds the minimum (bisection when a step
    /// leaves it); a step that increases the distance is not taken but shrinks the bracket.
    /// It ends when the Newton step |g/curvature|, or the step taken, is at most
    /// 1e-11·(1 + s_max), or the bracket is that narrow.
    pub fn project_local(&self, p: &Vector3<f64>, q: &Quat, s_init: f64) -> Projection {
        let tol = 1e-11 * (1.0 + self.s_max);
        let (mut s, mut g, mut gn, mut d) = self.distance_gradient(p, q, s_init);
        let (mut lo, mut hi) = (0.0_f64, self.s_max);
        let mut prev: Option<(f64, f64)> = None;
        for _ in 0..60 {
            if g < 0.0 {
                lo = lo.max(s);
            } else if g > 0.0 {
                hi = hi.min(s);
            } else {
                break;
            }
            if (s <= 0.0 && g > 0.0) || (s >= self.s_max && g < 0.0) || hi - lo <= tol {
                break;
            }
            let curvature = match prev {
                Some((sp, gp)) if s != sp && (g - gp) / (s - sp) > 0.0 => (g - gp) / (s - sp),
                _ => gn.max(f64::MIN_POSITIVE),
            };
            let step = g / curvature;
            // Converged: checked on the step itself, as at the minimum s − step can round onto
            // s, the bracket's end, which would send the iteration bisecting the bracket.
            if step.abs() <= tol {
                break;
            }
            let mut s_new = s - step;
            if !(s_new > lo && s_new < hi) {
                s_new = 0.5 * (lo + hi);
            }
            if (s_new - s).abs() <= tol {
                break;
            }
            let (sn, g_new, gn_new, d_new) = self.distance_gradient(p, q, s_new);
            prev = Some((sn, g_new));
            if d_new > d {
                // Overshoot: the minimum lies between s and s_new.
                if sn > s {
                    hi = sn;
                } else {
                    lo = sn;
                }
                continue;
            }
            prev = Some((s, g));
            (s, g, gn, d) = (sn, g_new, gn_new, d_new);
        }
        Projection { s, distance_m: d }
    }

    /// Global projection: samples each segment at 8·round(length/mean length) points (8 to 64,
    /// so that a segment much longer than its neighbours is not scanned more coarsely),
    /// refines the three closest samples and the three best local minima of the sampled
    /// distance (the closest samples can crowd around one minimum) with
    /// [`Self::project_local`], and keeps the closest result. Allocation-free.
    pub fn project_global(&self, p: &Vector3<f64>, q: &Quat) -> Projection {
        const PER_SEGMENT: usize = 8;
        let mean = self.s_max / (self.knot_s.len() - 1) as f64;
        let keep = |best: &mut [(f64, f64); 3], d: f64, s: f64| {
            if d < best[2].0 {
                best[2] = (d, s);
                best.sort_by(|a, b| a.0.total_cmp(&b.0));
            }
        };
        let mut closest = [(f64::INFINITY, 0.0_f64); 3];
        let mut minima = [(f64::INFINITY, 0.0_f64); 3];
        // The previous sample (d, s), and whether the distance did not rise into it.
        let mut prev: Option<(f64, f64)> = None;
        let mut falling = true;
        let mut visit = |s: f64| {
            let (ps, qs) = self.pose(s);
            let d = self.pose_distance(p, q, &ps, &qs);
            keep(&mut closest, d, s);
            if let Some((dp, sp)) = prev {
                if falling && dp <= d {
                    keep(&mut minima, dp, sp);
                }
                falling = d <= dp;
            }
            prev = Some((d, s));
        };
        for w in self.knot_s.windows(2) {
            let n = PER_SEGMENT * ((w[1] - w[0]) / mean).round().clamp(1.0, 8.0) as usize;
            for k in 0..n {
                visit(w[0] + (w[1] - w[0]) * k as f64 / n as f64);
            }
        }
        visit(self.s_max);
        if let (true, Some((d, s))) = (falling, prev) {
            keep(&mut minima, d, s);
        }
        let mut result = Projection {
            s: 0.0,
            distance_m: f64::INFINITY,
        };
        for (k, &(d, s)) in closest.iter().chain(minima.iter()).enumerate() {
            let seen = closest
                .iter()
                .chain(minima.iter())
                .take(k)
                .any(|c| c.1 == s);
            if d.is_finite() && !seen {
                let pr = self.project_local(p, q, s);
                if pr.distance_m < result.distance_m {
                    result = pr;
                }
            }
        }
        result
    }
}

/// Interior stationary points of the curve (sorted t values strictly inside segments), where the
/// metric speed σ(t) has a kink or a sharp minimum: the arc-length map splits its pieces there.
///
/// On segment i, dp/du = c₁ + 2c₂u + 3c₃u². For the coordinate with the largest coefficients,
/// the real roots u* ∈ (0, 1) of its quadratic are candidates; each is refined by Newton on
/// f(u) = p'(u)·p''(u) (the minimum condition of |p'|², f' = |p''|² + p'·p'''), and kept when
/// σ(u*) ≤ 1e-3·d_x(i). For collinear key points (all coordinates proportional) the roots are
/// exact cusps, σ(u*) ≈ 0.
fn interior_stationary_points(
    position: &Akima3,
    orientation: &Squad,
    lever_arm_m: f64,
    chord_m: &[f64],
) -> Vec<f64> {
    const KEEP_REL: f64 = 1e-3;
    let l2 = lever_arm_m * lever_arm_m;
    let mut out = Vec::new();
    for i in 0..position.segments() {
        let c = position.segment_coeffs(i);
        let size = |k: usize| c[1][k].abs() + 2.0 * c[2][k].abs() + 3.0 * c[3][k].abs();
        let k = (0..3)
            .max_by(|&a, &b| size(a).total_cmp(&size(b)))
            .unwrap_or(0);
        let (qa, qb, qc) = (3.0 * c[3][k], 2.0 * c[2][k], c[1][k]);
        let mut roots = [f64::NAN; 2];
        if qa.abs() > 1e-14 * size(k) {
            let disc = qb * qb - 4.0 * qa * qc;
            if disc >= 0.0 {
                // Stable quadratic roots: q = −(b + sign(b)·√disc)/2, u = q/a and c/q.
                let sq = disc.sqrt();
                let qq = -0.5 * (qb + if qb >= 0.0 { sq } else { -sq });
                roots = [qq / qa, if qq != 0.0 { qc / qq } else { f64::NAN }];
            }
        } else if qb != 0.0 {
            roots[0] = -qc / qb;
        }
        let mut found: Vec<f64> = Vec::new();
        for mut u in roots {
            // Only a root where the whole of dp/du is small can be (near) a stationary point.
            if !(u > 0.0 && u < 1.0) || position.eval_local(i, u).1.norm() > 0.1 * chord_m[i] {
                continue;
            }
            for _ in 0..4 {
                let (_, d1) = position.eval_local(i, u);
                let (d2, d3) = position.higher_derivatives_local(i, u);
                let fp = d2.norm_squared() + d1.dot(&d3);
                if fp > 0.0 {
                    u = (u - d1.dot(&d2) / fp).clamp(1e-12, 1.0 - 1e-12);
                }
            }
            let (_, d1) = position.eval_local(i, u);
            let (_, w) = orientation.eval_with_omega_local(i, u);
            let sigma = (d1.norm_squared() + l2 * w.norm_squared()).sqrt();
            if sigma <= KEEP_REL * chord_m[i] && u > 1e-9 && u < 1.0 - 1e-9 {
                found.push(i as f64 + u);
            }
        }
        found.sort_by(f64::total_cmp);
        found.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
        out.extend(found);
    }
    out
}
