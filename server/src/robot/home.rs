//! The default home configuration of a robot the operator did not give one for
//! (`--robot-home`): docs/robots.md "Home configuration".
//!
//! A deterministic search over configurations inside the inner 80 % of each joint's range
//! (wide ranges first cut to ±π): the home is the one that scores best on
//! - dexterity: w = √det(J̃·J̃ᵀ), J̃ the TCP Jacobian with its linear rows divided by the
//!   arm's reach (unit-free; 0 at a singularity), and
//! - a teaching pose: the tool pointing down ((1 − ẑ_tool·ẑ)/2)², the TCP in front of the base
//!   at 30–75 % of the reach and at least 10 % of it above the base.

use super::{JointArray, Kinematics, MAX_DOF, RobotModel};
use nalgebra::{Matrix6, Vector3};

/// Configurations tried.
const SAMPLES: usize = 4000;

/// How good `q` is as a home (0 = unusable); see the module doc.
pub fn score(model: &RobotModel, q: &JointArray, reach_m: f64, kin: &mut Kinematics) -> f64 {
    model.forward(q, &Vector3::zeros(), kin);
    let p = kin.world_from_tcp.translation.vector;
    let horizontal = p.xy().norm();
    if p.z < 0.1 * reach_m || !(0.3 * reach_m..=0.75 * reach_m).contains(&horizontal) {
        return 0.0;
    }
    let mut j = kin.jacobian;
    for r in 0..3 {
        j.row_mut(r).unscale_mut(reach_m);
    }
    let jjt: Matrix6<f64> = j * j.transpose();
    let w = jjt.determinant().max(0.0).sqrt();
    let down = (1.0 - (kin.world_from_tcp.rotation * Vector3::z()).z) / 2.0;
    w * down * down
}

/// The arm's reach: the sum of its link offsets and the TCP offset, m.
pub fn reach_m(model: &RobotModel) -> f64 {
    let links: f64 = model
        .joints
        .iter()
        .skip(1)
        .map(|j| j.parent_from_joint.translation.vector.norm())
        .sum();
    links
        + (model.last_from_tip * model.tip_from_tcp)
            .translation
            .vector
            .norm()
}

/// The search's result (see the module doc). Deterministic.
pub fn default_home(model: &RobotModel) -> JointArray {
    let reach = reach_m(model).max(1e-3);
    let ranges: Vec<(f64, f64)> = model
        .joints
        .iter()
        .map(|j| {
            let (lo, hi) = (
                j.lower_rad.max(-std::f64::consts::PI),
                j.upper_rad.min(std::f64::consts::PI),
            );
            let margin = 0.1 * (hi - lo);
            (lo + margin, hi - margin)
        })
        .collect();
    let mut kin = Kinematics::default();
    let mid: JointArray = std::array::from_fn(|i| ranges.get(i).map_or(0.0, |r| 0.5 * (r.0 + r.1)));
    let mut best = (score(model, &mid, reach, &mut kin), mid);
    // xorshift64*: the same home on every machine and every start.
    let mut state: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut uniform = || {
        state ^= state >> 12;
        state ^= state << 25;
        state ^= state >> 27;
        (state.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    };
    for _ in 0..SAMPLES {
        let mut q = [0.0; MAX_DOF];
        for (v, (lo, hi)) in q.iter_mut().zip(&ranges) {
            *v = lo + (hi - lo) * uniform();
        }
        let s = score(model, &q, reach, &mut kin);
        if s > best.0 {
            best = (s, q);
        }
    }
    best.1
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_ur5e_search_finds_a_dexterous_tool_down_pose_inside_the_limits() {
        let m = RobotModel::ur5e();
        let q = default_home(&m);
        assert!(m.within_limits(&q));
        let reach = reach_m(&m);
        let mut kin = Kinematics::default();
        let s = score(&m, &q, reach, &mut kin);
        let s_home = score(&m, &crate::robot::UR5E_HOME_Q, reach, &mut kin);
        assert!(
            s > 0.5 * s_home,
            "found {s}, the hand-picked home scores {s_home}"
        );
        assert_eq!(default_home(&m), q, "deterministic");
    }
}
