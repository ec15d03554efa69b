//! From the guide's wrench to joint torques: Eq. (5), gravity and friction compensation, the
//! null space of a redundant arm and the joint-space safety layer.

use crate::robot::urdf::{NULL_SPACE_DAMPING_N_M_S_PER_RAD, NULL_SPACE_STIFFNESS_N_M_PER_RAD};
use crate::robot::{JointArray, JointVector, Kinematics, MAX_DOF, RobotModel};
use nalgebra::{Matrix6, Vector6};
use vguide_shared::protocol::Gains;

/// Joint speed above which friction compensation follows the joint's motion, rad/s.
pub const FRICTION_COMPENSATION_MOVING_RAD_PER_S: f64 = 0.001;
/// Below that speed it follows the applied torque, saturating at this fraction of τ_c.
pub const FRICTION_COMPENSATION_TORQUE_BAND: f64 = 0.02;

/// The joint state [`joint_torques`] works on: angles and speeds, and the rest posture the
/// null space of a 7-joint arm is pulled towards (entries past the dof: 0).
#[derive(Clone, Copy, Debug)]
pub struct JointState<'a> {
    pub q: &'a JointArray,
    pub dq: &'a JointArray,
    pub q_rest: &'a JointArray,
}

/// Eq. (5) plus gravity compensation, friction compensation, the null-space posture of a
/// redundant arm and the joint-space safety layer:
/// τ = Jᵀ·F + g(q) + τ_null + τ_c,i·σ_i + b_i·q̇_i − D·(|q̇_i| − 0.9·q̇_max,i)·sign(q̇_i) above
/// 90 % of the speed limit, each τ_i clamped to the URDF effort limit.
/// `hand` is the operator's wrench while they hold the tool (docs/architecture.md §4 "Joint
/// friction"); then σ_i = sign(q̇_i) for a moving joint (|q̇_i| ≥ ω_f), else
/// sat(τ_ext,i / (0.1·τ_c,i)), τ_ext = Jᵀ(F + F_hand) the torque guide and operator apply: the
/// held arm is led as if frictionless, from rest too. Released (`None`), σ = 0 and b is not
/// compensated either, so friction stops the arm.
pub fn joint_torques(
    model: &RobotModel,
    kin: &Kinematics,
    joints: &JointState<'_>,
    wrench: &Vector6<f64>,
    gains: &Gains,
    hand: Option<&Vector6<f64>>,
) -> JointArray {
    let dq = joints.dq;
    let jt = kin.jacobian.transpose();
    let tau = jt * wrench + kin.gravity_torque + null_space_torque(model, kin, joints);
    let external = hand.map(|h| jt * (wrench + h));
    let mut out = [0.0; MAX_DOF];
    for (i, joint) in model.joints.iter().enumerate() {
        let soft = 0.9 * joint.velocity_rad_per_s;
        let mut t = tau[i];
        if let Some(ext) = &external {
            let sigma = if dq[i].abs() >= FRICTION_COMPENSATION_MOVING_RAD_PER_S {
                dq[i].signum()
            } else if joint.friction_n_m > 0.0 {
                (ext[i] / (FRICTION_COMPENSATION_TORQUE_BAND * joint.friction_n_m)).clamp(-1.0, 1.0)
            } else {
                0.0
            };
            t += joint.friction_n_m * sigma + joint.damping_n_m_s_per_rad * dq[i];
        }
        if dq[i].abs() > soft {
            t -= gains.joint_speed_damping_n_m_s_per_rad * (dq[i].abs() - soft) * dq[i].signum();
        }
        out[i] = t.clamp(-joint.effort_n_m, joint.effort_n_m);
    }
    out
}

/// Regularisation of J·Jᵀ in the null-space projector (m² and rad² mixed, as Franka's
/// example; well below any non-singular arm's smallest singular value squared).
const NULL_SPACE_DAMPING_SQ: f64 = 1e-6;

/// docs/robots.md "Redundant arms": τ_null = (I − Jᵀ·J⁺ᵀ)·(K_ns·(q_rest − q) − D_ns·q̇), with
/// J⁺ = Jᵀ·(J·Jᵀ + λ²·I)⁻¹ (Franka's `cartesian_impedance_control` example). It puts no
/// static wrench at the tool (J⁺ᵀ·τ_null = 0), so the guide feels the same; it only keeps
/// the elbow of a 7-joint arm from drifting. Zero for a 6-joint arm (no null space).
pub fn null_space_torque(
    model: &RobotModel,
    kin: &Kinematics,
    joints: &JointState<'_>,
) -> JointVector {
    let n = model.dof();
    if n <= 6 {
        return JointVector::zeros();
    }
    let j = &kin.jacobian;
    let jjt = j * j.transpose() + Matrix6::identity() * NULL_SPACE_DAMPING_SQ;
    let Some(chol) = jjt.cholesky() else {
        return JointVector::zeros();
    };
    let mut tau0 = JointVector::zeros();
    for i in 0..n {
        tau0[i] = NULL_SPACE_STIFFNESS_N_M_PER_RAD * (joints.q_rest[i] - joints.q[i])
            - NULL_SPACE_DAMPING_N_M_S_PER_RAD * joints.dq[i];
    }
    // (I − Jᵀ(JJᵀ)⁻¹J)·τ0, without forming the 7×7 projector.
    tau0 - j.transpose() * chol.solve(&(j * tau0))
}
