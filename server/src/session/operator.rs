//! Validation of what clients ask a session's real-time core to do: operator inputs and
//! arm configurations. Every number that reaches the 1 kHz loop is checked here first.

use super::SessionError;
use crate::control::OperatorAction;
use crate::robot::{JointArray, RobotModel};
use vguide_shared::protocol::OperatorInput;

/// Largest operator force or torque a client may command, N or N·m.
pub const MAX_OPERATOR_WRENCH: f64 = 1000.0;
/// Largest hand position coordinate, m.
pub const MAX_HAND_POSITION_M: f64 = 10.0;

/// Checks an operator input: finite numbers, |wrench| ≤ 1 kN, hand within ±10 m, a unit-able
/// hand quaternion; `{}` is release.
pub fn operator_action(req: &OperatorInput) -> Result<OperatorAction, SessionError> {
    if let Some(w) = req.wrench
        && let Some(i) = w
            .iter()
            .position(|v| !v.is_finite() || v.abs() > MAX_OPERATOR_WRENCH)
    {
        return Err(SessionError::invalid(
            format!("wrench[{i}]"),
            format!("must be a finite number with |value| ≤ {MAX_OPERATOR_WRENCH}"),
        ));
    }
    if let Some(h) = req.hand_pose {
        if let Some(i) = h
            .position
            .iter()
            .position(|v| !v.is_finite() || v.abs() > MAX_HAND_POSITION_M)
        {
            return Err(SessionError::invalid(
                format!("hand_pose.position[{i}]"),
                format!("must be a finite number within ±{MAX_HAND_POSITION_M} m"),
            ));
        }
        if let Some(q) = h.orientation {
            vguide_shared::guide::validate_key_point(
                0,
                &vguide_shared::KeyPoint {
                    position: h.position,
                    orientation: q,
                },
            )
            .map_err(|e| SessionError::invalid("hand_pose.orientation", e.to_string()))?;
        }
    }
    OperatorAction::from_input(req).map_err(|m| SessionError::invalid("body", m))
}

/// Checks an arm configuration (one angle per joint) against the joint limits; returns it
/// padded for the real-time core.
pub fn check_configuration(robot: &RobotModel, q: &[f64]) -> Result<JointArray, SessionError> {
    if q.len() != robot.dof() {
        return Err(SessionError::invalid(
            "q",
            format!(
                "needs {} joint angles (the robot's joints), got {}",
                robot.dof(),
                q.len()
            ),
        ));
    }
    for (i, (v, j)) in q.iter().zip(&robot.joints).enumerate() {
        if !v.is_finite() || *v < j.lower_rad || *v > j.upper_rad {
            return Err(SessionError::invalid(
                format!("q[{i}]"),
                format!(
                    "must be within the joint limits [{}, {}] rad",
                    j.lower_rad, j.upper_rad
                ),
            ));
        }
    }
    Ok(crate::robot::pad(q))
}
