//! The reference path as the trainee sees it, and the pose helpers the driver uses.

use super::*;

/// The reference path as the trainee sees it: the scenario's samples and their arc length.
#[derive(Clone, Debug)]
pub struct Reference {
    pub(super) samples: Vec<ReferenceSample>,
    pub(super) cum_m: Vec<f64>,
}

pub(super) fn wxyz(q: &UnitQuaternion<f64>) -> [f64; 4] {
    [q.w, q.i, q.j, q.k]
}

pub(super) fn unit_quat(q: [f64; 4]) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3]))
}

/// Minimum-jerk profile 10τ³ − 15τ⁴ + 6τ⁵ on [0, 1].
pub(super) fn min_jerk(tau: f64) -> f64 {
    let t = tau.clamp(0.0, 1.0);
    t * t * t * (10.0 + t * (-15.0 + 6.0 * t))
}

/// Rotation from `a` towards `b` by the fraction `f` (shortest way).
pub(super) fn toward(
    a: &UnitQuaternion<f64>,
    b: &UnitQuaternion<f64>,
    f: f64,
) -> UnitQuaternion<f64> {
    UnitQuaternion::from_scaled_axis((b * a.inverse()).scaled_axis() * f) * a
}

impl Reference {
    /// From the scenario's samples (at least two, distinct).
    pub fn new(samples: &[ReferenceSample]) -> Result<Self> {
        ensure!(samples.len() >= 2, "the reference has fewer than 2 samples");
        let mut cum_m = vec![0.0];
        for w in samples.windows(2) {
            let d = (Vector3::from(w[1].position) - Vector3::from(w[0].position)).norm();
            ensure!(d > 0.0, "duplicate reference samples");
            cum_m.push(cum_m[cum_m.len() - 1] + d);
        }
        Ok(Self {
            samples: samples.to_vec(),
            cum_m,
        })
    }

    /// Length of the path, m.
    pub fn length_m(&self) -> f64 {
        self.cum_m[self.cum_m.len() - 1]
    }

    pub(super) fn segment(&self, u: f64) -> (usize, f64) {
        let u = u.clamp(0.0, self.length_m());
        let i = self
            .cum_m
            .partition_point(|&c| c <= u)
            .saturating_sub(1)
            .min(self.samples.len() - 2);
        let f = (u - self.cum_m[i]) / (self.cum_m[i + 1] - self.cum_m[i]);
        (i, f.clamp(0.0, 1.0))
    }

    /// Position at arc length `u`, m.
    pub fn position(&self, u: f64) -> Vector3<f64> {
        let (i, f) = self.segment(u);
        let a = Vector3::from(self.samples[i].position);
        let b = Vector3::from(self.samples[i + 1].position);
        a + (b - a) * f
    }

    /// Ideal tool orientation at `u` (slerp between the samples).
    pub fn orientation(&self, u: f64) -> UnitQuaternion<f64> {
        let (i, f) = self.segment(u);
        let a = unit_quat(self.samples[i].orientation);
        let b = unit_quat(self.samples[i + 1].orientation);
        toward(&a, &b, f)
    }

    /// Closest point of the polyline to `p`: (arc length, distance), m.
    pub fn closest(&self, p: &Vector3<f64>) -> (f64, f64) {
        let mut best = (0.0, f64::INFINITY);
        for (i, w) in self.samples.windows(2).enumerate() {
            let a = Vector3::from(w[0].position);
            let ab = Vector3::from(w[1].position) - a;
            let f = ((p - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0);
            let d = (a + ab * f - p).norm();
            if d < best.1 {
                best = (self.cum_m[i] + f * ab.norm(), d);
            }
        }
        best
    }
}
