//! The simulated operator: a hand holding the tool, or a direct wrench (docs/architecture.md §4).

use nalgebra::{Isometry3, UnitQuaternion, Vector3, Vector6};
use vguide_shared::protocol::HandPose;
use vguide_shared::quat;

/// Parameters of the simulated operator's arm (docs/architecture.md §4).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HandModel {
    /// K_h, N/m.
    pub stiffness_n_per_m: f64,
    /// B_h, N·s/m.
    pub damping_n_s_per_m: f64,
    /// Rotational stiffness, N·m/rad (used when the hand pose has an orientation).
    pub rot_stiffness_n_m_per_rad: f64,
    /// Rotational damping, N·m·s/rad.
    pub rot_damping_n_m_s_per_rad: f64,
    /// |F_h| saturation, N (a human arm).
    pub max_force_n: f64,
    /// |τ_h| saturation, N·m.
    pub max_torque_n_m: f64,
}

impl Default for HandModel {
    fn default() -> Self {
        Self {
            stiffness_n_per_m: 300.0,
            damping_n_s_per_m: 40.0,
            rot_stiffness_n_m_per_rad: 10.0,
            rot_damping_n_m_s_per_rad: 4.0,
            max_force_n: 60.0,
            max_torque_n_m: 6.0,
        }
    }
}

/// What the operator is doing.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum OperatorAction {
    /// Hands off.
    #[default]
    Released,
    /// A direct wrench at the TCP `[f; τ]`, world.
    Wrench(Vector6<f64>),
    /// A hand holding the tool at this pose (orientation optional).
    Hand(HandPose),
}

impl OperatorAction {
    /// Validates a wire input (`{}` is release; wrench and hand_pose are exclusive).
    pub fn from_input(input: &vguide_shared::protocol::OperatorInput) -> Result<Self, String> {
        match (input.wrench, input.hand_pose) {
            (Some(_), Some(_)) => Err("give either `wrench` or `hand_pose`, not both".into()),
            (Some(w), None) => Ok(Self::Wrench(Vector6::from(w))),
            (None, Some(h)) => Ok(Self::Hand(h)),
            (None, None) => Ok(Self::Released),
        }
    }

    /// True when every number is finite (and a hand quaternion is non-zero).
    pub fn is_finite(&self) -> bool {
        match self {
            Self::Released => true,
            Self::Wrench(w) => w.iter().all(|v| v.is_finite()),
            Self::Hand(h) => {
                h.position.iter().all(|v| v.is_finite())
                    && h.orientation.is_none_or(|q| {
                        q.iter().all(|v| v.is_finite())
                            && q.iter().map(|v| v * v).sum::<f64>() > 1e-12
                    })
            }
        }
    }

    /// F_h = K_h(X_h − X) − B_h·Ẋ at the TCP, saturated like a human arm.
    pub fn wrench(
        &self,
        model: &HandModel,
        tool: &Isometry3<f64>,
        twist: &Vector6<f64>,
    ) -> Vector6<f64> {
        match self {
            Self::Released => Vector6::zeros(),
            Self::Wrench(w) => *w,
            Self::Hand(h) => {
                let p = tool.translation.vector;
                let v = twist.fixed_rows::<3>(0);
                let mut f = (Vector3::from(h.position) - p) * model.stiffness_n_per_m
                    - v * model.damping_n_s_per_m;
                let mut t = Vector3::zeros();
                if let Some(o) = h.orientation {
                    let qh = UnitQuaternion::from_quaternion(quat::from_wxyz(o));
                    let err = quat::rotation_vector(&quat::mul(
                        qh.quaternion(),
                        &quat::conj(tool.rotation.quaternion()),
                    ));
                    t = err * model.rot_stiffness_n_m_per_rad
                        - twist.fixed_rows::<3>(3) * model.rot_damping_n_m_s_per_rad;
                }
                if f.norm() > model.max_force_n {
                    f *= model.max_force_n / f.norm();
                }
                if t.norm() > model.max_torque_n_m {
                    t *= model.max_torque_n_m / t.norm();
                }
                Vector6::new(f.x, f.y, f.z, t.x, t.y, t.z)
            }
        }
    }
}
