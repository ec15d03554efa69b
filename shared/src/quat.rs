//! Unit-quaternion log, exp, slerp and the SO(3) helpers the SQUAD derivative needs (paper Sec. 5).
//!
//! Quaternions are `nalgebra::Quaternion<f64>`; on the wire they are `[w, x, y, z]`
//! (see [`to_wxyz`] / [`from_wxyz`]). A pure quaternion `(0, v)` is represented by its
//! vector part `v: Vector3<f64>`.

use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};

/// A quaternion `w + xi + yj + zk`. Functions here assume unit norm unless stated.
pub type Quat = Quaternion<f64>;

/// `[w, x, y, z]` → quaternion (no normalization).
#[inline]
pub fn from_wxyz(q: [f64; 4]) -> Quat {
    Quaternion::new(q[0], q[1], q[2], q[3])
}

/// Quaternion → `[w, x, y, z]`.
#[inline]
pub fn to_wxyz(q: &Quat) -> [f64; 4] {
    [q.w, q.i, q.j, q.k]
}

/// Hamilton product a·b, written out (nalgebra's generic product is slower on this hot path).
#[inline(always)]
pub fn mul(a: &Quat, b: &Quat) -> Quat {
    Quaternion::new(
        a.w * b.w - a.i * b.i - a.j * b.j - a.k * b.k,
        a.w * b.i + a.i * b.w + a.j * b.k - a.k * b.j,
        a.w * b.j - a.i * b.k + a.j * b.w + a.k * b.i,
        a.w * b.k + a.i * b.j - a.j * b.i + a.k * b.w,
    )
}

/// conj(a)·b, i.e. a⁻¹·b for unit a.
#[inline(always)]
pub fn conj_mul(a: &Quat, b: &Quat) -> Quat {
    Quaternion::new(
        a.w * b.w + a.i * b.i + a.j * b.j + a.k * b.k,
        a.w * b.i - a.i * b.w - a.j * b.k + a.k * b.j,
        a.w * b.j + a.i * b.k - a.j * b.w - a.k * b.i,
        a.w * b.k - a.i * b.j + a.j * b.i - a.k * b.w,
    )
}

/// Conjugate, which is the inverse of a unit quaternion.
#[inline]
pub fn conj(q: &Quat) -> Quat {
    Quaternion::new(q.w, -q.i, -q.j, -q.k)
}

/// atan2(n, w)/n for n = √`n2` ≤ 0.1·w (the small angles of SQUAD and of pose errors), with no
/// `atan2` call: with t = n/w and z = t² = n²/w²,
/// atan2(n, w)/n = (1/w)·atan(t)/t = (1/w)·(1 − z/3 + z²/5 − z³/7 + … + (−z)^k/(2k+1)),
/// truncated after k = 3 for z ≤ 1e-4 and after k = 7 for z ≤ 1e-2 (relative truncation errors
/// below z⁴/9 ≤ 1.2e-17 and z⁸/17 ≤ 5.9e-18, under a tenth of an ulp). Also exact at n = 0
/// (1/w, the limit). None when w ≤ 0 or n > 0.1·w.
#[inline(always)]
pub(crate) fn atan2_over_n(n2: f64, w: f64) -> Option<f64> {
    if !(w > 0.0 && n2 <= 1e-2 * w * w) {
        return None;
    }
    let inv_w = 1.0 / w;
    let z = n2 * inv_w * inv_w;
    let series = if z <= 1e-4 {
        1.0 - z * (1.0 / 3.0 - z * (1.0 / 5.0 - z * (1.0 / 7.0)))
    } else {
        // Estrin: the two halves in z² evaluate in parallel.
        let z2 = z * z;
        let lo = 1.0 - z * (1.0 / 3.0) + z2 * (1.0 / 5.0 - z * (1.0 / 7.0));
        let hi = 1.0 / 9.0 - z * (1.0 / 11.0) + z2 * (1.0 / 13.0 - z * (1.0 / 15.0));
        lo + z2 * z2 * hi
    };
    Some(inv_w * series)
}

/// Sec. 5 (quaternion logarithm): log q = (0, v̂·atan2(|v|, w)) for q = (w, v) of unit norm.
///
/// Uses `atan2` (its Taylor series when |v| ≤ 0.1·w), not `acos(w)`, so it is exact
/// at small angles. Returns the vector part.
/// For q = −1 the axis is undefined and the x axis is returned (angle π).
#[inline]
pub fn log(q: &Quat) -> Vector3<f64> {
    let v = Vector3::new(q.i, q.j, q.k);
    if let Some(ratio) = atan2_over_n(v.norm_squared(), q.w) {
        return v * ratio;
    }
    let n = v.norm();
    if n < 1e-9 {
        if q.w > 0.0 {
            // atan2(n, w)/n = (1/w)(1 − n²/(3w²) + …); n < 1e-9 makes the correction < 1e-18.
            v / q.w
        } else if n == 0.0 {
            Vector3::new(std::f64::consts::PI, 0.0, 0.0)
        } else {
            v * (n.atan2(q.w) / n)
        }
    } else {
        v * (n.atan2(q.w) / n)
    }
}

/// Sec. 5 (quaternion exponential): exp(0, v) = (cos|v|, v̂ sin|v|).
#[inline]
pub fn exp(v: &Vector3<f64>) -> Quat {
    let th2 = v.norm_squared();
    if th2 < 1e-12 {
        // sin θ/θ = 1 − θ²/6 + θ⁴/120; cos θ = 1 − θ²/2 + θ⁴/24 (θ < 1e-6: exact in f64).
        let s = 1.0 - th2 / 6.0 + th2 * th2 / 120.0;
        let c = 1.0 - th2 / 2.0 + th2 * th2 / 24.0;
        Quaternion::new(c, v.x * s, v.y * s, v.z * s)
    } else {
        let th = th2.sqrt();
        let (sn, cs) = th.sin_cos();
        let s = sn / th;
        Quaternion::new(cs, v.x * s, v.y * s, v.z * s)
    }
}

/// Eq. (11): Slerp(u; p, q) = p·exp(u·log(p⁻¹q)), with no sign flip inside
/// (the caller fixes signs of the keys once, docs/architecture.md §3).
#[inline]
pub fn slerp(u: f64, p: &Quat, q: &Quat) -> Quat {
    p * exp(&(log(&(conj(p) * q)) * u))
}

/// Rotation vector (axis·angle, rad) of a unit quaternion, taking the shorter of q and −q,
/// so the angle is in [0, π]. Used for the controller's orientation error (docs/architecture.md §4).
#[inline]
pub fn rotation_vector(q: &Quat) -> Vector3<f64> {
    if q.w < 0.0 {
        log(&-q) * 2.0
    } else {
        log(q) * 2.0
    }
}

/// Rotation angle (rad, in [0, π]) between two unit quaternions: 2·atan2(|vec(p⁻¹q)|, |w|).
#[inline]
pub fn angle_between(p: &Quat, q: &Quat) -> f64 {
    let d = conj(p) * q;
    let n = (d.i * d.i + d.j * d.j + d.k * d.k).sqrt();
    2.0 * n.atan2(d.w.abs())
}

/// Rotates vector `v` by unit quaternion `q` (q·v·q⁻¹).
#[inline]
pub fn rotate(q: &Quat, v: &Vector3<f64>) -> Vector3<f64> {
    // v' = v + 2w(u×v) + 2u×(u×v), u = vec(q).
    let u = Vector3::new(q.i, q.j, q.k);
    let t = u.cross(v) * 2.0;
    v + t * q.w + u.cross(&t)
}

/// Rotation matrix of a unit quaternion.
#[inline]
pub fn to_matrix(q: &Quat) -> Matrix3<f64> {
    UnitQuaternion::new_unchecked(*q)
        .to_rotation_matrix()
        .into_inner()
}

#[inline]
fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// Left Jacobian of SO(3) at rotation vector r: for R(t) = Exp(r(t)), the world-frame angular
/// velocity is ω = J_l(r)·ṙ, with J_l(r) = I + (1 − cos θ)/θ²·S(r) + (θ − sin θ)/θ³·S(r)², θ = |r|,
/// S(r) the skew (cross-product) matrix of r.
#[inline]
pub fn left_jacobian(r: &Vector3<f64>) -> Matrix3<f64> {
    let th2 = r.norm_squared();
    let (a, b) = if th2 < 1e-8 {
        // Taylor: (1−cos θ)/θ² = 1/2 − θ²/24 + θ⁴/720; (θ−sin θ)/θ³ = 1/6 − θ²/120 + θ⁴/5040.
        (
            0.5 - th2 / 24.0 + th2 * th2 / 720.0,
            1.0 / 6.0 - th2 / 120.0 + th2 * th2 / 5040.0,
        )
    } else {
        let th = th2.sqrt();
        let (sn, cs) = th.sin_cos();
        ((1.0 - cs) / th2, (th - sn) / (th2 * th))
    };
    let k = skew(r);
    Matrix3::identity() + k * a + k * k * b
}

/// Inverse of [`left_jacobian`]: J_l⁻¹(r) = I − ½S(r) + (1/θ² − (1 + cos θ)/(2θ sin θ))·S(r)².
/// Singular only at θ = 2π.
#[inline]
pub fn left_jacobian_inv(r: &Vector3<f64>) -> Matrix3<f64> {
    let th2 = r.norm_squared();
    let c = if th2 < 1e-8 {
        // 1/12 + θ²/720 + θ⁴/30240.
        1.0 / 12.0 + th2 / 720.0 + th2 * th2 / 30240.0
    } else {
        let th = th2.sqrt();
        let (sn, cs) = th.sin_cos();
        1.0 / th2 - (1.0 + cs) / (2.0 * th * sn)
    };
    let k = skew(r);
    Matrix3::identity() - k * 0.5 + k * k * c
}

#[cfg(test)]
mod tests {
    use super::*;

    fn q(w: f64, x: f64, y: f64, z: f64) -> Quat {
        Quaternion::new(w, x, y, z).normalize()
    }

    #[test]
    fn log_exp_roundtrip() {
        for qq in [
            q(1.0, 0.0, 0.0, 0.0),
            q(0.3, 0.4, -0.5, 0.2),
            q(-0.7, 0.1, 0.2, 0.3),
            q(1.0, 1e-12, 0.0, 0.0),
        ] {
            let back = exp(&log(&qq));
            assert!((back - qq).norm() < 1e-14, "{qq:?} {back:?}");
        }
    }

    #[test]
    fn slerp_endpoints_and_midpoint_angle() {
        let p = q(1.0, 0.0, 0.0, 0.0);
        let r = q(0.0, 0.0, 0.0, 1.0); // 180° about z
        assert!((slerp(0.0, &p, &r) - p).norm() < 1e-15);
        assert!((slerp(1.0, &p, &r) - r).norm() < 1e-15);
        let m = slerp(0.5, &p, &r);
        assert!((angle_between(&p, &m) - std::f64::consts::FRAC_PI_2).abs() < 1e-14);
    }

    #[test]
    fn left_jacobian_inverse_and_derivative() {
        for r in [
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(1e-5, 2e-5, -1e-5),
            Vector3::new(0.3, -1.2, 0.7),
            Vector3::new(2.5, 0.1, -1.0),
        ] {
            let prod = left_jacobian(&r) * left_jacobian_inv(&r);
            assert!((prod - Matrix3::identity()).norm() < 1e-12);
            // ω = J_l(r)·ṙ against a finite difference of Exp(r(t)) with r(t) = r + t·ṙ.
            let rdot = Vector3::new(0.2, 0.5, -0.3);
            let h = 1e-6;
            let q0 = exp(&((r - rdot * h) * 0.5));
            let q1 = exp(&((r + rdot * h) * 0.5));
            let omega_fd = rotation_vector(&(q1 * conj(&q0))) / (2.0 * h);
            assert!((omega_fd - left_jacobian(&r) * rdot).norm() < 1e-8);
        }
    }

    #[test]
    fn rotate_matches_matrix() {
        let qq = q(0.3, 0.4, -0.5, 0.2);
        let v = Vector3::new(0.1, -2.0, 3.0);
        assert!((rotate(&qq, &v) - to_matrix(&qq) * v).norm() < 1e-14);
    }
}
