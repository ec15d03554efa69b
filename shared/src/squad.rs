//! SQUAD spherical quadrangle interpolation of unit quaternions (paper Sec. 5), with an analytic
//! world-frame angular velocity.

use crate::quat::{self, Quat};
use nalgebra::Vector3;

/// A C¹ unit-quaternion curve q(t), t ∈ [0, N−1], through N ≥ 2 keys at t_i = i.
#[derive(Clone, Debug, PartialEq)]
pub struct Squad {
    /// Sign-fixed keys q_n: consecutive keys have a non-negative dot product.
    keys: Vec<Quat>,
    /// Eq. (22) intermediates a_n, with a_0 = q_0 and a_{N−1} = q_{N−1}.
    inter: Vec<Quat>,
    /// What evaluation needs of each segment, precomputed.
    segments: Vec<Segment>,
}

/// Segment n of the curve, with v = log(q_n⁻¹q_{n+1}) = v̂·θ_v and w = log(a_n⁻¹a_{n+1}) = ŵ·θ_w
/// (vector parts). Slerp(u; q_n, q_{n+1}) = q_n·exp(u·v) = q_n·cos(uθ_v) + (q_n·v̂)·sin(uθ_v),
/// so with q_n·v̂ stored, each of the two outer slerps of Eq. (12) costs one sin/cos pair and
/// no log, norm or division.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Segment {
    q: Quat,
    /// q_n·(0, v̂) (zero when θ_v = 0).
    q_axis: Quat,
    a: Quat,
    /// a_n·(0, ŵ) (zero when θ_w = 0).
    a_axis: Quat,
    /// 2v and 2w: the body rates of the two slerps, rad per unit t.
    v2: Vector3<f64>,
    w2: Vector3<f64>,
    theta_v: f64,
    theta_w: f64,
}

impl Segment {
    /// Segment from q_n, a_n, a_{n+1} and v = log(q_n⁻¹q_{n+1}).
    fn new(q: Quat, v: Vector3<f64>, a: Quat, a1: Quat) -> Self {
        let w = quat::log(&quat::conj_mul(&a, &a1));
        let (theta_v, theta_w) = (v.norm(), w.norm());
        let axis = |x: &Vector3<f64>, n: f64| {
            if n > 0.0 {
                Quat::from_imag(x * (1.0 / n))
            } else {
                Quat::new(0.0, 0.0, 0.0, 0.0)
            }
        };
        Self {
            q,
            q_axis: quat::mul(&q, &axis(&v, theta_v)),
            a,
            a_axis: quat::mul(&a, &axis(&w, theta_w)),
            v2: v * 2.0,
            w2: w * 2.0,
            theta_v,
            theta_w,
        }
    }

    /// A = Slerp(u; q_n, q_{n+1}), B = Slerp(u; a_n, a_{n+1}), and C = A⁻¹B with its log.
    #[inline(always)]
    fn slerps(&self, u: f64) -> (Quat, Quat, LogC) {
        let (sa, ca) = sin_cos(u * self.theta_v);
        let a = self.q * ca + self.q_axis * sa;
        let (sb, cb) = sin_cos(u * self.theta_w);
        let b = self.a * cb + self.a_axis * sb;
        let c = quat::conj_mul(&a, &b);
        (a, c, LogC::new(&c))
    }
}

/// (sin x, cos x). For |x| ≤ 0.1 (the usual size of SQUAD's per-segment angles) by their
/// Taylor series, inlined: sin x = x·sinc x and cos x from [`sinc_cos_sq`]; otherwise
/// `f64::sin_cos`.
#[inline(always)]
fn sin_cos(x: f64) -> (f64, f64) {
    if x.abs() <= 0.1 {
        let (sinc, c) = sinc_cos_series(x * x);
        (x * sinc, c)
    } else {
        x.sin_cos()
    }
}

/// (sin x/x, cos x) from z = x² ≤ 0.01 by their Taylor series:
/// sin x/x = 1 − z/3! + z²/5! − z³/7! + z⁴/9! and cos x = 1 − z/2! + z²/4! − … + z⁵/10!,
/// truncated with relative errors below z⁵/11! ≤ 2.6e-18 and z⁶/12! ≤ 2.1e-21 (less than half
/// an ulp). Each is split in z² (Estrin) so that its halves evaluate in parallel.
#[inline(always)]
fn sinc_cos_series(z: f64) -> (f64, f64) {
    let z2 = z * z;
    let sinc = (1.0 - z * (1.0 / 6.0))
        + z2 * ((1.0 / 120.0 - z * (1.0 / 5040.0)) + z2 * (1.0 / 362_880.0));
    let cos = (1.0 - z * 0.5)
        + z2 * ((1.0 / 24.0 - z * (1.0 / 720.0)) + z2 * (1.0 / 40_320.0 - z * (1.0 / 3_628_800.0)));
    (sinc, cos)
}

/// (sin x/x, cos x) from z = x² ≥ 0: [`sinc_cos_series`] for z ≤ 0.01, else from
/// `f64::sin_cos` of x = √z.
#[inline(always)]
fn sinc_cos_sq(z: f64) -> (f64, f64) {
    if z <= 1e-2 {
        sinc_cos_series(z)
    } else {
        let x = z.sqrt();
        let (s, c) = x.sin_cos();
        (s / x, c)
    }
}

/// log C of a unit quaternion C (Sec. 5) with φ² = |log C|² and φ/n, n = |vec C| = sin φ,
/// φ = atan2(n, w_C): log C = vec C·φ/n.
#[derive(Clone, Copy)]
struct LogC {
    v: Vector3<f64>,
    phi2: f64,
    /// φ/n (1/w_C when n ≤ [`TINY_SIN`] and w_C > 0; infinite when C = −1).
    ratio: f64,
}

/// Below this |vec C| (outside [`quat::atan2_over_n`]'s range, i.e. w_C ≤ 0) the axis of C is
/// not used: log C = vec C/w_C (w_C > 0), since atan2(n, w)/n = (1/w)(1 − n²/(3w²) + …) is
/// then exact in f64, or [`quat::log`] (C ≈ −1).
const TINY_SIN: f64 = 1e-12;

impl LogC {
    /// With no `atan2`, square root or division but 1/w_C where C is within 0.1 rad of 1
    /// (always, on a SQUAD segment whose intermediates are near its keys).
    #[inline(always)]
    fn new(c: &Quat) -> Self {
        let cv = Vector3::new(c.i, c.j, c.k);
        let n2 = cv.norm_squared();
        match quat::atan2_over_n(n2, c.w) {
            Some(ratio) => Self {
                v: cv * ratio,
                phi2: n2 * ratio * ratio,
                ratio,
            },
            None => Self::general(c),
        }
    }

    #[cold]
    fn general(c: &Quat) -> Self {
        let cv = Vector3::new(c.i, c.j, c.k);
        let n = cv.norm();
        let phi = n.atan2(c.w);
        let (v, ratio) = if n > TINY_SIN {
            let ratio = phi / n;
            (cv * ratio, ratio)
        } else if c.w > 0.0 {
            (cv * (1.0 / c.w), 1.0 / c.w)
        } else {
            (quat::log(c), phi / n)
        };
        Self {
            v,
            phi2: v.norm_squared(),
            ratio,
        }
    }

    /// exp(h·log C) = (cos hφ, log C·h·sinc(hφ)), and sinc(hφ) = sin(hφ)/(hφ).
    #[inline(always)]
    fn power(&self, h: f64) -> (Quat, f64) {
        let (sinc, cos) = sinc_cos_sq(h * h * self.phi2);
        let e = self.v * (h * sinc);
        (Quat::new(cos, e.x, e.y, e.z), sinc)
    }
}

/// Flips signs so that consecutive quaternions have a non-negative dot product (done once,
/// before anything else, so that Slerp never needs a sign flip inside).
pub fn fix_signs(keys: &mut [Quat]) {
    for i in 1..keys.len() {
        if keys[i - 1].coords.dot(&keys[i].coords) < 0.0 {
            keys[i] = -keys[i];
        }
    }
}

impl Squad {
    /// Builds the spline from unit keys (at least two; validated upstream). Signs are fixed here.
    pub fn new(keys: &[Quat]) -> Self {
        let n = keys.len();
        assert!(n >= 2, "Squad needs at least two keys");
        let mut keys = keys.to_vec();
        fix_signs(&mut keys);
        let key_log: Vec<Vector3<f64>> = (0..n - 1)
            .map(|i| quat::log(&(quat::conj(&keys[i]) * keys[i + 1])))
            .collect();
        // Eq. (22): a_n = q_n·exp(−(log(q_n⁻¹q_{n+1}) + log(q_n⁻¹q_{n−1}))/4), where
        // q_n⁻¹q_{n−1} = (q_{n−1}⁻¹q_n)⁻¹, so log(q_n⁻¹q_{n−1}) = −log(q_{n−1}⁻¹q_n).
        let mut inter = keys.clone();
        for i in 1..n - 1 {
            inter[i] = keys[i] * quat::exp(&((key_log[i - 1] - key_log[i]) * 0.25));
        }
        let segments = (0..n - 1)
            .map(|i| Segment::new(keys[i], key_log[i], inter[i], inter[i + 1]))
            .collect();
        Self {
            keys,
            inter,
            segments,
        }
    }

    /// The sign-fixed keys.
    pub fn keys(&self) -> &[Quat] {
        &self.keys
    }

    /// The Eq. (22) intermediates.
    pub fn intermediates(&self) -> &[Quat] {
        &self.inter
    }

    #[inline]
    fn locate(&self, t: f64) -> (usize, f64) {
        crate::akima::locate(self.segments.len(), t)
    }

    /// Eq. (12): Squad(u; q_n, a_n, a_{n+1}, q_{n+1}) =
    /// Slerp(2u(1−u); Slerp(u; q_n, q_{n+1}), Slerp(u; a_n, a_{n+1})), u = t − n.
    #[inline]
    pub fn eval(&self, t: f64) -> Quat {
        let (i, u) = self.locate(t);
        self.eval_local(i, u)
    }

    /// [`Self::eval`] on segment i at u = t − i.
    ///
    /// With C = A⁻¹B = exp(log C), φ = |log C|: Slerp(h; A, B) = A·exp(h·log C) =
    /// A·(cos hφ, log C·h·sinc(hφ)), h = 2u(1−u), sinc x = sin x/x.
    #[inline(always)]
    pub(crate) fn eval_local(&self, i: usize, u: f64) -> Quat {
        let (a, _, log_c) = self.segments[i].slerps(u);
        let (e, _) = log_c.power(2.0 * u * (1.0 - u));
        quat::mul(&a, &e)
    }

    /// q(t) and its world-frame angular velocity ω(t) = vec(2·q̇·q⁻¹) (Eq. 35), in rad per unit t.
    ///
    /// Analytic: with v = log(q_n⁻¹q_{n+1}), w = log(a_n⁻¹a_{n+1}), A = q_n·exp(u·v),
    /// B = a_n·exp(u·w), C = A⁻¹B, ρ = 2·log C, h = 2u(1−u) and q = A·Exp(h·ρ):
    /// ω_C = R_C·2w − 2v (world rate of C), ρ̇ = J_l(ρ)⁻¹·ω_C, r = h·ρ, ṙ = ḣ·ρ + h·ρ̇,
    /// ω = R_A·(2v + J_l(r)·ṙ), where J_l is the SO(3) left Jacobian
    /// ([`quat::left_jacobian`]). The sines and cosines J_l and J_l⁻¹ need are recovered from
    /// C and Exp(r/2) themselves (half-angle identities), so one call costs three sin/cos pairs
    /// and one arctangent (all by series at the usual small angles).
    #[inline]
    pub fn eval_with_omega(&self, t: f64) -> (Quat, Vector3<f64>) {
        let (i, u) = self.locate(t);
        self.eval_with_omega_local(i, u)
    }

    /// [`Self::eval_with_omega`] on segment i at u = t − i.
    #[inline(always)]
    pub(crate) fn eval_with_omega_local(&self, i: usize, u: f64) -> (Quat, Vector3<f64>) {
        let sg = &self.segments[i];
        let (a, c, log_c) = sg.slerps(u);
        let rho = log_c.v * 2.0;
        let h = 2.0 * u * (1.0 - u);
        let hdot = 2.0 - 4.0 * u;
        // E = Exp(r) = exp(h·log C): half angle x = h·φ.
        let (e, sinc) = log_c.power(h);
        let q = quat::mul(&a, &e);
        // ρ̇ = J_l⁻¹(ρ)·ω_C = ω_C − ½a₁ + k·a₂, a₁ = ρ×ω_C, a₂ = ρ×a₁,
        // k = 1/θ² − (1 + cos θ)/(2θ sin θ) = 1/θ² − w_C/(2θ|vec C|) = (1 − w_C·φ/n)/θ²,
        // θ = 2φ, n = |vec C|.
        let omega_c = quat::rotate(&c, &sg.w2) - sg.v2;
        let th2 = 4.0 * log_c.phi2;
        let k = if th2 < 1e-4 {
            1.0 / 12.0 + th2 * (1.0 / 720.0 + th2 * (1.0 / 30240.0))
        } else {
            (1.0 - c.w * log_c.ratio) / th2
        };
        let a1 = rho.cross(&omega_c);
        let a2 = rho.cross(&a1);
        let rho_dot = omega_c - a1 * 0.5 + a2 * k;
        let r_dot = rho * hdot + rho_dot * h;
        // J_l(r)·ṙ = ṙ + α·r×ṙ + β·r×(r×ṙ), α = (1 − cos θ_r)/θ_r², β = (θ_r − sin θ_r)/θ_r³,
        // θ_r = 2x: α = 2sin²x/θ_r² = ½sinc²x, β = (1 − sinc x·cos x)/θ_r² (by its series at
        // small θ_r, where that difference cancels). As r = hρ is parallel to ρ and
        // ρ×a₂ = −θ²a₁ (ρ·a₁ = 0): r×ṙ = h²(m·a₁ − ½a₂) and r×(r×ṙ) = h³(m·a₂ + ½θ²a₁),
        // m = 1 − kθ², so the four cross products reduce to a₁ and a₂.
        let thr2 = h * h * th2;
        let alpha = 0.5 * sinc * sinc;
        let beta = if thr2 < 1e-4 {
            1.0 / 6.0 - thr2 * (1.0 / 120.0 - thr2 * (1.0 / 5040.0))
        } else {
            (1.0 - sinc * e.w) / thr2
        };
        let m = 1.0 - k * th2;
        let (ah2, bh3) = (alpha * h * h, beta * h * h * h);
        let jl_rdot = r_dot + a1 * (ah2 * m + bh3 * 0.5 * th2) + a2 * (bh3 * m - ah2 * 0.5);
        let omega = quat::rotate(&a, &(sg.v2 + jl_rdot));
        (q, omega)
    }

    /// dω/dt (`order` 1) or d²ω/dt² (`order` 2) on segment i at u, by finite differences of
    /// [`Self::eval_with_omega`] inside the segment (ω is analytic there but only C⁰ across
    /// knots). One-sided stencils with step δ, forward (±: +) when u ≤ ½ and backward
    /// otherwise, so that they never leave [0, 1]:
    /// ω' ≈ ±(−3ω(u) + 4ω(u ± δ) − ω(u ± 2δ))/(2δ), δ = 1e-4,
    /// ω'' ≈ (2ω(u) − 5ω(u ± δ) + 4ω(u ± 2δ) − ω(u ± 3δ))/δ², δ = 1e-3,
    /// both with truncation error O(δ²) (≈ 1e-8 and 1e-6 relative) and rounding error far
    /// below. Used only at stationary points of the guide, for the direction of its limit
    /// tangent.
    pub(crate) fn omega_rate_local(&self, i: usize, u: f64, order: u32) -> Vector3<f64> {
        let sign = if u <= 0.5 { 1.0 } else { -1.0 };
        let step = if order == 1 { 1e-4 } else { 1e-3 };
        let w = |k: f64| self.eval_with_omega_local(i, u + sign * k * step).1;
        let (w0, w1, w2) = (w(0.0), w(1.0), w(2.0));
        if order == 1 {
            (w1 * 4.0 - w0 * 3.0 - w2) * (sign / (2.0 * step))
        } else {
            (w0 * 2.0 - w1 * 5.0 + w2 * 4.0 - w(3.0)) * (1.0 / (step * step))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Quaternion;

    fn keys() -> Vec<Quat> {
        vec![
            Quaternion::new(1.0, 0.0, 0.0, 0.0),
            Quaternion::new(0.9, 0.3, 0.1, 0.0).normalize(),
            Quaternion::new(0.5, 0.5, -0.5, 0.2).normalize(),
            Quaternion::new(-0.2, 0.7, 0.1, 0.6).normalize(),
        ]
    }

    #[test]
    fn passes_through_keys() {
        let s = Squad::new(&keys());
        for (i, k) in s.keys().iter().enumerate() {
            assert!((s.eval(i as f64) - k).norm() < 1e-14);
        }
    }

    #[test]
    fn omega_matches_finite_difference() {
        let s = Squad::new(&keys());
        for k in 1..30 {
            let t = k as f64 * 0.1 - 0.0001;
            let h = 1e-6;
            let (q0, q1) = (s.eval(t - h), s.eval(t + h));
            let fd = quat::rotation_vector(&(q1 * quat::conj(&q0))) / (2.0 * h);
            let (_, om) = s.eval_with_omega(t);
            assert!((fd - om).norm() < 1e-7, "t={t} fd={fd:?} om={om:?}");
        }
    }
}
