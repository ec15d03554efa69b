//! PCHIP monotone cubic interpolation (Fritsch–Carlson / Fritsch–Butland, as MATLAB `pchip` and
//! `scipy.interpolate.PchipInterpolator`), used for the paper's chord-based map g: s → t, Eq. (30).

use crate::lookup::Lookup;

/// A monotone C¹ piecewise cubic y(x) through (x_i, y_i), x strictly increasing.
#[derive(Clone, Debug, PartialEq)]
pub struct Pchip {
    x: Vec<f64>,
    /// Per segment: y = c[0] + c[1]·h + c[2]·h² + c[3]·h³ with h = x − x_i.
    coeffs: Vec<[f64; 4]>,
    /// Segment of a query x in O(1).
    lookup: Lookup,
}

/// numpy's `sign`: −1, 0 or 1.
fn sign(v: f64) -> f64 {
    if v > 0.0 {
        1.0
    } else if v < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// One-sided three-point end slope with the shape-preserving corrections of scipy's `_edge_case`.
fn edge_slope(h0: f64, h1: f64, m0: f64, m1: f64) -> f64 {
    let d = ((2.0 * h0 + h1) * m0 - h0 * m1) / (h0 + h1);
    if sign(d) != sign(m0) {
        0.0
    } else if sign(m0) != sign(m1) && d.abs() > 3.0 * m0.abs() {
        3.0 * m0
    } else {
        d
    }
}

impl Pchip {
    /// Builds the interpolant. Requires n ≥ 2 strictly increasing finite x (validated upstream).
    ///
    /// Interior slopes (Fritsch–Butland weighted harmonic mean): with h_k = x_{k+1} − x_k,
    /// m_k = (y_{k+1} − y_k)/h_k, w1 = 2h_k + h_{k−1}, w2 = h_k + 2h_{k−1}:
    /// d_k = (w1 + w2)/(w1/m_{k−1} + w2/m_k) if m_{k−1}, m_k have the same strict sign, else 0.
    pub fn new(x: &[f64], y: &[f64]) -> Self {
        let n = x.len();
        assert!(n >= 2 && y.len() == n, "Pchip needs n ≥ 2 matching samples");
        let h: Vec<f64> = x.windows(2).map(|w| w[1] - w[0]).collect();
        let m: Vec<f64> = (0..n - 1).map(|k| (y[k + 1] - y[k]) / h[k]).collect();
        let mut d = vec![0.0; n];
        if n == 2 {
            d[0] = m[0];
            d[1] = m[0];
        } else {
            for k in 1..n - 1 {
                let (m0, m1) = (m[k - 1], m[k]);
                if m0 == 0.0 || m1 == 0.0 || sign(m0) != sign(m1) {
                    d[k] = 0.0;
                } else {
                    let w1 = 2.0 * h[k] + h[k - 1];
                    let w2 = h[k] + 2.0 * h[k - 1];
                    d[k] = 1.0 / ((w1 / m0 + w2 / m1) / (w1 + w2));
                }
            }
            d[0] = edge_slope(h[0], h[1], m[0], m[1]);
            d[n - 1] = edge_slope(h[n - 2], h[n - 3], m[n - 2], m[n - 3]);
        }
        let coeffs = (0..n - 1)
            .map(|k| {
                let hk = h[k];
                let c2 = (3.0 * m[k] - 2.0 * d[k] - d[k + 1]) / hk;
                let c3 = (d[k] + d[k + 1] - 2.0 * m[k]) / (hk * hk);
                [y[k], d[k], c2, c3]
            })
            .collect();
        Self {
            x: x.to_vec(),
            coeffs,
            lookup: Lookup::new(x),
        }
    }

    /// The breakpoints x_i.
    pub fn breakpoints(&self) -> &[f64] {
        &self.x
    }

    /// y(x) and dy/dx, with x clamped to [x_0, x_{n−1}].
    #[inline]
    pub fn eval(&self, x: f64) -> (f64, f64) {
        let last = self.coeffs.len() - 1;
        let x = x.clamp(self.x[0], self.x[last + 1]);
        // Largest i with x_i ≤ x, capped at the last segment.
        let i = self.lookup.find(&self.x, x);
        let h = x - self.x[i];
        let c = &self.coeffs[i];
        let y = c[0] + (c[1] + (c[2] + c[3] * h) * h) * h;
        let dy = c[1] + (2.0 * c[2] + 3.0 * c[3] * h) * h;
        (y, dy)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn monotone_through_data() {
        let x = [0.0, 0.1, 0.5, 0.6, 2.0];
        let y = [0.0, 1.0, 2.0, 3.0, 4.0];
        let p = Pchip::new(&x, &y);
        for (xi, yi) in x.iter().zip(y) {
            assert!((p.eval(*xi).0 - yi).abs() < 1e-14);
        }
        let mut prev = -1.0;
        for k in 0..=2000 {
            let (v, dv) = p.eval(k as f64 * 0.001);
            assert!(v >= prev - 1e-15 && dv >= -1e-12, "{k} {v} {dv} {prev}");
            prev = v;
        }
    }
}
