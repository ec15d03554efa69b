//! The depth and orientation aids of the 3D view: where the TCP is, how far it is from the
//! scenario's reference path (and how much of that is height), how far its orientation is
//! from the reference's ideal one, and the surface below it (board or floor) for the drop
//! line and shadow.

use nalgebra::Vector3;
use vguide_shared::KeyPoint;
use vguide_shared::protocol::{Board, Scenario};
use vguide_shared::quat::{self, Quat};

/// The TCP against the scenario's reference path.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReferenceReadout {
    /// Distance from the TCP to the reference polyline, m.
    pub distance_m: f64,
    /// Height of the TCP above (positive) or below the closest reference point, m.
    pub dz_m: f64,
    /// Angle between the tool orientation and the ideal one at the closest reference point
    /// (the scenario's rule), rad.
    pub rule_error_rad: f64,
    /// Tool angle from the downward vertical, rad (the contour rule asks for 45°).
    pub tilt_rad: f64,
    /// Closest point on the reference, world, m.
    pub closest_m: Vector3<f64>,
    /// The ideal orientation there.
    pub rule_q: Quat,
}

/// Angle of the tool z axis from the downward vertical, rad.
pub fn tilt(q: &Quat) -> f64 {
    let a = quat::rotate(q, &Vector3::z());
    (-a.z).clamp(-1.0, 1.0).acos()
}

/// The TCP `tool` against `scenario`'s reference (none without reference samples).
pub fn reference_readout(scenario: &Scenario, tool: &KeyPoint) -> Option<ReferenceReadout> {
    let p = tool.p();
    let refs = &scenario.reference;
    let mut best: Option<(f64, Vector3<f64>, usize, f64)> = None;
    for (i, w) in refs.windows(2).enumerate() {
        let a = Vector3::from(w[0].position);
        let b = Vector3::from(w[1].position);
        let ab = b - a;
        let u = ((p - a).dot(&ab) / ab.norm_squared().max(1e-18)).clamp(0.0, 1.0);
        let c = a + ab * u;
        let d = (c - p).norm();
        if best.is_none_or(|(bd, ..)| d < bd) {
            best = Some((d, c, i, u));
        }
    }
    let (distance_m, closest_m, i, u) = match (best, refs.first()) {
        (Some(b), _) => b,
        (None, Some(r)) => {
            let c = Vector3::from(r.position);
            ((c - p).norm(), c, 0, 0.0)
        }
        (None, None) => return None,
    };
    let qa = quat::from_wxyz(refs[i].orientation);
    let rule_q = match refs.get(i + 1) {
        Some(r) => quat::slerp(u, &qa, &quat::from_wxyz(r.orientation)),
        None => qa,
    };
    let q = tool.q();
    Some(ReferenceReadout {
        distance_m,
        dz_m: p.z - closest_m.z,
        rule_error_rad: quat::angle_between(&q, &rule_q),
        tilt_rad: tilt(&q),
        closest_m,
        rule_q,
    })
}

/// Height of the surface below `p`: the board's top inside its footprint, else the floor
/// (z = 0). The board is axis-aligned in the scenarios vguide has (its orientation is
/// ignored here).
pub fn surface_below(board: Option<&Board>, p: &Vector3<f64>) -> f64 {
    match board {
        Some(b)
            if (p.x - b.center[0]).abs() <= b.size_m[0] / 2.0
                && (p.y - b.center[1]).abs() <= b.size_m[1] / 2.0
                && p.z >= b.center[2] + b.size_m[2] / 2.0 =>
        {
            b.center[2] + b.size_m[2] / 2.0
        }
        _ => 0.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::fixtures::scenario;

    #[test]
    fn the_readout_gives_distance_height_and_orientation_error() {
        let s = scenario();
        let tool = KeyPoint {
            position: [0.455, 0.104, 0.123],
            orientation: [0.0, 1.0, 0.0, 0.0],
        };
        let r = reference_readout(&s, &tool).unwrap();
        assert!((r.distance_m - 0.005).abs() < 1e-9, "{r:?}");
        assert!((r.dz_m - 0.003).abs() < 1e-12);
        assert!(r.rule_error_rad < 1e-9);
        assert!((r.tilt_rad - 0.0).abs() < 1e-9);
        // Tilted 30° about x.
        let q = nalgebra::UnitQuaternion::from_euler_angles(30f64.to_radians(), 0.0, 0.0)
            * nalgebra::UnitQuaternion::from_quaternion(quat::from_wxyz([0.0, 1.0, 0.0, 0.0]));
        let tool = KeyPoint::new(tool.p(), *q.quaternion());
        let r = reference_readout(&s, &tool).unwrap();
        assert!((r.rule_error_rad.to_degrees() - 30.0).abs() < 1e-6);
        assert!((r.tilt_rad.to_degrees() - 30.0).abs() < 1e-6);
    }

    #[test]
    fn the_surface_below_is_the_board_inside_its_footprint_and_the_floor_elsewhere() {
        let s = scenario();
        let b = Some(&s.board);
        assert!((surface_below(b, &Vector3::new(0.5, 0.1, 0.2)) - 0.1).abs() < 1e-12);
        assert_eq!(surface_below(b, &Vector3::new(0.9, 0.1, 0.2)), 0.0);
        assert_eq!(surface_below(b, &Vector3::new(0.5, 0.1, 0.05)), 0.0);
        assert_eq!(surface_below(None, &Vector3::new(0.5, 0.1, 0.2)), 0.0);
    }
}
