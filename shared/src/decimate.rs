//! Decimation of densely sampled poses into key points (docs/guide-math.md, "Continuous
//! recordings").
//!
//! A continuous recording (a pose every 20 ms, say) holds hundreds of nearly collinear poses;
//! used as key points they make a guide with overlapping labels, slow edits and Akima wiggles
//! from sampling noise. [`decimate`] keeps the fewest poses such that every dropped pose lies
//! within `tolerance_m` of the piecewise geodesic through the kept ones, in the coupled metric
//! d = √(|Δp|² + (L·Δθ)²) — the Ramer–Douglas–Peucker algorithm (Ramer 1972, Douglas & Peucker
//! 1973) on poses: position interpolated linearly, orientation by slerp at the same fraction.
//! It also keeps at least one pose every `max_spacing_m` so long straight runs stay editable.

use crate::guide::{KeyPoint, coupled_distance};
use crate::quat;

/// Default deviation tolerance of a decimated recording, m (coupled metric).
pub const DEFAULT_DECIMATION_TOLERANCE_M: f64 = 0.001;
/// Default longest distance between kept poses, m (coupled metric).
pub const DEFAULT_MAX_KEY_SPACING_M: f64 = 0.05;

/// The pose between `a` and `b` at fraction u ∈ [0, 1]: lerp of positions, slerp of
/// orientations.
fn between(a: &KeyPoint, b: &KeyPoint, u: f64) -> KeyPoint {
    let p = a.p() + (b.p() - a.p()) * u;
    let mut qb = b.q();
    if a.q().coords.dot(&qb.coords) < 0.0 {
        qb = -qb;
    }
    KeyPoint::new(p, quat::slerp(u, &a.q(), &qb))
}

/// Coupled distance of `x` to the geodesic segment a → b: the fraction u minimises the position
/// distance (orientation follows at the same u), clamped to [0, 1].
fn deviation(a: &KeyPoint, b: &KeyPoint, x: &KeyPoint, lever_arm_m: f64) -> f64 {
    let ab = b.p() - a.p();
    let len2 = ab.norm_squared();
    let u = if len2 > 0.0 {
        ((x.p() - a.p()).dot(&ab) / len2).clamp(0.0, 1.0)
    } else {
        // A pure rotation: pick the fraction along the rotation.
        let total = quat::angle_between(&a.q(), &b.q());
        if total > 0.0 {
            (quat::angle_between(&a.q(), &x.q()) / total).clamp(0.0, 1.0)
        } else {
            0.0
        }
    };
    coupled_distance(&between(a, b, u), x, lever_arm_m)
}

/// Indices of the poses kept by RDP with tolerance `tolerance_m` and at most `max_spacing_m`
/// (coupled path length) between kept poses; the first and last are always kept.
pub fn decimate_indices(
    points: &[KeyPoint],
    lever_arm_m: f64,
    tolerance_m: f64,
    max_spacing_m: f64,
) -> Vec<usize> {
    let n = points.len();
    if n <= 2 {
        return (0..n).collect();
    }
    let mut keep = vec![false; n];
    keep[0] = true;
    keep[n - 1] = true;
    // Iterative RDP: a recursion of 65 000 samples would be deep.
    let mut stack = vec![(0usize, n - 1)];
    while let Some((i, j)) = stack.pop() {
        if j <= i + 1 {
            continue;
        }
        let (mut worst, mut at) = (0.0, i);
        for k in i + 1..j {
            let d = deviation(&points[i], &points[j], &points[k], lever_arm_m);
            if d > worst {
                (worst, at) = (d, k);
            }
        }
        if worst > tolerance_m {
            keep[at] = true;
            stack.push((i, at));
            stack.push((at, j));
        }
    }
    // Long runs: between two kept poses, keep the last pose before every max_spacing_m of path.
    let mut out = vec![0];
    let mut anchor = 0;
    let mut run_m = 0.0;
    for k in 1..n {
        let step_m = coupled_distance(&points[k - 1], &points[k], lever_arm_m);
        if run_m + step_m > max_spacing_m && k - 1 > anchor {
            out.push(k - 1);
            anchor = k - 1;
            run_m = 0.0;
        }
        run_m += step_m;
        if keep[k] {
            out.push(k);
            anchor = k;
            run_m = 0.0;
        }
    }
    out
}

/// The poses kept by [`decimate_indices`].
pub fn decimate(
    points: &[KeyPoint],
    lever_arm_m: f64,
    tolerance_m: f64,
    max_spacing_m: f64,
) -> Vec<KeyPoint> {
    decimate_indices(points, lever_arm_m, tolerance_m, max_spacing_m)
        .into_iter()
        .map(|i| points[i])
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{UnitQuaternion, Vector3};

    fn kp(x: f64, y: f64, z: f64, yaw: f64) -> KeyPoint {
        KeyPoint::new(
            Vector3::new(x, y, z),
            *UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, yaw).quaternion(),
        )
    }

    #[test]
    fn a_straight_sampled_line_keeps_its_ends_and_the_spacing() {
        // 0.3 m sampled every 2 mm.
        let pts: Vec<_> = (0..=150)
            .map(|i| kp(i as f64 * 0.002, 0.0, 0.3, 0.0))
            .collect();
        let kept = decimate_indices(&pts, 0.1, 0.001, 0.05);
        assert_eq!(kept.first(), Some(&0));
        assert_eq!(kept.last(), Some(&150));
        for w in kept.windows(2) {
            let gap = (w[1] - w[0]) as f64 * 0.002;
            assert!(gap <= 0.05 + 1e-9, "gap {gap}");
        }
        assert!(kept.len() <= 8, "{kept:?}");
    }

    #[test]
    fn a_circle_is_kept_within_tolerance() {
        let r = 0.1;
        let pts: Vec<_> = (0..=500)
            .map(|i| {
                let a = i as f64 / 500.0 * std::f64::consts::PI;
                kp(r * a.cos(), r * a.sin(), 0.3, a)
            })
            .collect();
        let kept = decimate_indices(&pts, 0.1, 0.001, 0.05);
        assert!(kept.len() < 60 && kept.len() > 5, "{}", kept.len());
        // Every dropped sample is within the tolerance of its kept neighbours' geodesic.
        for w in kept.windows(2) {
            for k in w[0] + 1..w[1] {
                let d = deviation(&pts[w[0]], &pts[w[1]], &pts[k], 0.1);
                assert!(d <= 0.001 + 1e-12, "sample {k}: {d}");
            }
        }
    }

    #[test]
    fn pure_rotation_and_tiny_inputs() {
        let pts: Vec<_> = (0..=90)
            .map(|i| kp(0.4, 0.0, 0.3, (i as f64).to_radians()))
            .collect();
        let kept = decimate(&pts, 0.1, 0.001, 0.05);
        assert!(kept.len() >= 2 && kept.len() < 10, "{}", kept.len());
        assert_eq!(decimate(&pts[..1], 0.1, 0.001, 0.05).len(), 1);
        assert_eq!(decimate(&pts[..2], 0.1, 0.001, 0.05).len(), 2);
        assert!(decimate(&[], 0.1, 0.001, 0.05).is_empty());
    }
}
