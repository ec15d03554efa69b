//! Akima 1970 interpolation over R³ (paper Sec. 4), per coordinate, on the uniform recording
//! parameter t_i = i (`docs/guide-math.md`).

use nalgebra::Vector3;

/// A C¹ piecewise-cubic Akima curve p(t), t ∈ [0, N−1], through N ≥ 2 points at t_i = i.
///
/// Slopes m_i = p_{i+1} − p_i (unit spacing). Akima's end rule extends them by
/// m_{−1} = 2m_0 − m_1, m_{−2} = 2m_{−1} − m_0, and the same mirrored at the far end.
/// At knot i, with (m1, m2, m3, m4) = (m_{i−2}, m_{i−1}, m_i, m_{i+1}), w1 = |m4 − m3|, w2 = |m2 − m1|:
/// d_i = (w1·m2 + w2·m3)/(w1 + w2), or (m2 + m3)/2 when w1 + w2 ≤ ε (the 0/0 rule).
/// As in `scipy.interpolate.Akima1DInterpolator`, ε = 1e-9·max_i(w1 + w2) per coordinate.
/// Two points give a straight line.
#[derive(Clone, Debug, PartialEq)]
pub struct Akima3 {
    /// Per segment: p(u) = c[0] + c[1]·u + c[2]·u² + c[3]·u³ for u = t − i ∈ [0, 1].
    coeffs: Vec<[Vector3<f64>; 4]>,
}

impl Akima3 {
    /// Builds the spline. `points` must hold at least two finite points (validated upstream).
    pub fn new(points: &[Vector3<f64>]) -> Self {
        let n = points.len();
        assert!(n >= 2, "Akima3 needs at least two points");
        let mut coeffs = Vec::with_capacity(n - 1);
        if n == 2 {
            let m = points[1] - points[0];
            coeffs.push([points[0], m, Vector3::zeros(), Vector3::zeros()]);
            return Self { coeffs };
        }
        // Extended slope array: index j ↔ m_{j−2}, j = 0 … n+2.
        let mut m = vec![Vector3::zeros(); n + 3];
        for i in 0..n - 1 {
            m[i + 2] = points[i + 1] - points[i];
        }
        m[1] = m[2] * 2.0 - m[3];
        m[0] = m[1] * 2.0 - m[2];
        m[n + 1] = m[n] * 2.0 - m[n - 1];
        m[n + 2] = m[n + 1] * 2.0 - m[n];
        // Knot derivatives, per coordinate.
        let mut d = vec![Vector3::zeros(); n];
        for c in 0..3 {
            let w = |i: usize| -> (f64, f64) {
                // For knot i: m1..m4 = m[i], m[i+1], m[i+2], m[i+3].
                (
                    (m[i + 3][c] - m[i + 2][c]).abs(),
                    (m[i + 1][c] - m[i][c]).abs(),
                )
            };
            let max_w = (0..n).map(|i| w(i).0 + w(i).1).fold(0.0_f64, f64::max);
            let eps = 1e-9 * max_w;
            for (i, di) in d.iter_mut().enumerate() {
                let (w1, w2) = w(i);
                let (m2, m3) = (m[i + 1][c], m[i + 2][c]);
                di[c] = if w1 + w2 > eps {
                    (w1 * m2 + w2 * m3) / (w1 + w2)
                } else {
                    0.5 * (m2 + m3)
                };
            }
        }
        // Cubic Hermite on each unit segment.
        for i in 0..n - 1 {
            let mi = m[i + 2];
            let c2 = mi * 3.0 - d[i] * 2.0 - d[i + 1];
            let c3 = d[i] + d[i + 1] - mi * 2.0;
            coeffs.push([points[i], d[i], c2, c3]);
        }
        Self { coeffs }
    }

    /// Number of segments (N − 1).
    pub fn segments(&self) -> usize {
        self.coeffs.len()
    }

    /// Largest parameter value, N − 1.
    pub fn t_max(&self) -> f64 {
        self.coeffs.len() as f64
    }

    /// Segment index and local parameter u ∈ [0, 1] for t (clamped to [0, N−1]).
    #[inline]
    pub fn locate(&self, t: f64) -> (usize, f64) {
        locate(self.coeffs.len(), t)
    }

    /// p(t) and dp/dt.
    #[inline]
    pub fn eval(&self, t: f64) -> (Vector3<f64>, Vector3<f64>) {
        let (i, u) = self.locate(t);
        self.eval_local(i, u)
    }

    /// p and dp/dt on segment i at u = t − i.
    #[inline(always)]
    pub(crate) fn eval_local(&self, i: usize, u: f64) -> (Vector3<f64>, Vector3<f64>) {
        let c = &self.coeffs[i];
        let p = c[0] + (c[1] + (c[2] + c[3] * u) * u) * u;
        let dp = c[1] + (c[2] * 2.0 + c[3] * (3.0 * u)) * u;
        (p, dp)
    }

    /// d²p/dt² and d³p/dt³ on segment i at u: 2c₂ + 6c₃u and 6c₃.
    pub(crate) fn higher_derivatives_local(
        &self,
        i: usize,
        u: f64,
    ) -> (Vector3<f64>, Vector3<f64>) {
        let c = &self.coeffs[i];
        (c[2] * 2.0 + c[3] * (6.0 * u), c[3] * 6.0)
    }

    /// The cubic's coefficients [c₀, c₁, c₂, c₃] on segment i.
    pub(crate) fn segment_coeffs(&self, i: usize) -> &[Vector3<f64>; 4] {
        &self.coeffs[i]
    }

    /// d²p/dt² (for curvature checks and tests).
    pub fn second_derivative(&self, t: f64) -> Vector3<f64> {
        let (i, u) = self.locate(t);
        self.higher_derivatives_local(i, u).0
    }
}

/// Segment index i = ⌊t⌋ (capped at the last of `segments`) and u = t − i ∈ [0, 1], t clamped
/// to [0, segments]. The truncating cast is ⌊t⌋ for t ≥ 0 (no libm `floor` call on x86-64).
#[inline(always)]
pub(crate) fn locate(segments: usize, t: f64) -> (usize, f64) {
    let last = segments - 1;
    let t = t.clamp(0.0, segments as f64);
    let i = (t as usize).min(last);
    (i, t - i as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_points_are_a_line() {
        let a = Akima3::new(&[Vector3::new(0.0, 0.0, 0.0), Vector3::new(1.0, 2.0, 3.0)]);
        let (p, dp) = a.eval(0.25);
        assert!((p - Vector3::new(0.25, 0.5, 0.75)).norm() < 1e-15);
        assert!((dp - Vector3::new(1.0, 2.0, 3.0)).norm() < 1e-15);
    }

    #[test]
    fn collinear_uniform_points_are_a_line() {
        let pts: Vec<_> = (0..6)
            .map(|i| Vector3::new(i as f64, 0.5 * i as f64, 0.0))
            .collect();
        let a = Akima3::new(&pts);
        for k in 0..=50 {
            let t = k as f64 * 0.1;
            let (p, dp) = a.eval(t);
            assert!((p - Vector3::new(t, 0.5 * t, 0.0)).norm() < 1e-14);
            assert!((dp - Vector3::new(1.0, 0.5, 0.0)).norm() < 1e-14);
        }
    }
}
