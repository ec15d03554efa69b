//! Dragging the tool: the operator's hand moves with the cursor, keeping the offset between
//! the cursor's ray and the tool centre point, in one of three constraints (modifier keys,
//! shown in the footer):
//! - none: the plane through the grabbed point that faces the camera;
//! - shift: the vertical line through it (height only: the depth cue the screen lacks);
//! - ctrl (or alt, or ⌘): the horizontal plane through it (x and y at a fixed height).
//!
//! The hand also holds the tool's orientation at the press, so moving the tool does not turn
//! it (phase 2 moves along the guide with the orientation just taught).

use crate::camera::{OrbitCamera, Viewport, ray_plane};
use nalgebra::Vector3;

/// How a tool drag moves the hand.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Constraint {
    /// In the plane facing the camera.
    #[default]
    ViewPlane,
    /// Along the vertical through the grabbed point (shift).
    Vertical,
    /// In the horizontal plane through it (ctrl / alt / ⌘).
    Horizontal,
}

impl Constraint {
    /// The constraint the held modifier keys ask for.
    pub fn from_modifiers(shift: bool, ctrl_or_alt: bool) -> Self {
        match (shift, ctrl_or_alt) {
            (true, _) => Self::Vertical,
            (false, true) => Self::Horizontal,
            (false, false) => Self::ViewPlane,
        }
    }

    /// The name in `vguideStatus.hand_constraint` and the footer.
    pub fn name(self) -> &'static str {
        match self {
            Self::ViewPlane => "view plane",
            Self::Vertical => "vertical",
            Self::Horizontal => "horizontal",
        }
    }
}

/// A hand drag in progress: where the constraint is anchored and the hand's offset from the
/// cursor's ray hit, world, m; the orientation the hand holds, `[w, x, y, z]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HandGrab {
    pub anchor_m: Vector3<f64>,
    pub offset_m: Vector3<f64>,
    pub constraint: Constraint,
    pub orientation: [f64; 4],
}

/// Unit normal of the plane facing the camera (towards the eye).
fn facing(camera: &OrbitCamera) -> Vector3<f64> {
    (camera.eye() - camera.target).normalize()
}

/// Where the cursor's ray meets the constraint through `anchor`.
fn hit(
    camera: &OrbitCamera,
    vp: &Viewport,
    anchor: &Vector3<f64>,
    constraint: Constraint,
    pos_px: (f32, f32),
) -> Option<Vector3<f64>> {
    let (o, d) = camera.ray(pos_px.0, pos_px.1, vp);
    match constraint {
        Constraint::ViewPlane => ray_plane(&o, &d, anchor, &facing(camera)),
        Constraint::Horizontal => {
            // Grazing rays would throw the hand to the horizon.
            if d.z.abs() < 0.05 {
                return None;
            }
            ray_plane(&o, &d, anchor, &Vector3::z())
        }
        Constraint::Vertical => {
            // The point of the vertical line closest to the ray.
            let up = Vector3::z();
            let w = anchor - o;
            let b = up.dot(&d);
            let denom = 1.0 - b * b;
            if denom < 1e-6 {
                return None;
            }
            let t_line = (b * w.dot(&d) - w.dot(&up)) / denom;
            Some(anchor + up * t_line)
        }
    }
}

/// Grabs the hand at `hand_m` (world) with the cursor at `pos_px` (points), holding
/// `orientation`: the hand then follows the cursor in `constraint` from there.
pub fn grab(
    camera: &OrbitCamera,
    vp: &Viewport,
    hand_m: Vector3<f64>,
    pos_px: (f32, f32),
    constraint: Constraint,
    orientation: [f64; 4],
) -> HandGrab {
    let at = hit(camera, vp, &hand_m, constraint, pos_px).unwrap_or(hand_m);
    HandGrab {
        anchor_m: hand_m,
        offset_m: hand_m - at,
        constraint,
        orientation,
    }
}

/// Where the hand is with the cursor at `pos_px` (none if the ray misses the constraint).
pub fn hand_position(
    camera: &OrbitCamera,
    vp: &Viewport,
    grab: &HandGrab,
    pos_px: (f32, f32),
) -> Option<Vector3<f64>> {
    hit(camera, vp, &grab.anchor_m, grab.constraint, pos_px).map(|h| h + grab.offset_m)
}

#[cfg(test)]
mod tests {
    use super::*;

    const Q: [f64; 4] = [0.0, 1.0, 0.0, 0.0];

    fn setup() -> (OrbitCamera, Viewport, Vector3<f64>, (f32, f32)) {
        let cam = OrbitCamera::default();
        let vp = Viewport {
            x: 0.0,
            y: 0.0,
            w: 800.0,
            h: 600.0,
        };
        let tool = Vector3::new(0.45, 0.1, 0.3);
        let px = cam.project(&tool, &vp).unwrap();
        (cam, vp, tool, px)
    }

    #[test]
    fn the_hand_starts_on_the_tool_and_moves_in_the_plane_facing_the_camera() {
        let (cam, vp, tool, px) = setup();
        let g = grab(
            &cam,
            &vp,
            tool,
            (px.0 + 3.0, px.1),
            Constraint::ViewPlane,
            Q,
        );
        let at_grab = hand_position(&cam, &vp, &g, (px.0 + 3.0, px.1)).unwrap();
        assert!((at_grab - tool).norm() < 1e-9);
        let moved = hand_position(&cam, &vp, &g, (px.0 + 53.0, px.1 - 20.0)).unwrap();
        assert!((moved - tool).norm() > 0.02);
        assert!((moved - tool).dot(&facing(&cam)).abs() < 1e-9);
    }

    #[test]
    fn shift_moves_the_hand_vertically_and_ctrl_horizontally() {
        let (cam, vp, tool, px) = setup();
        let v = grab(&cam, &vp, tool, px, Constraint::Vertical, Q);
        let up = hand_position(&cam, &vp, &v, (px.0 + 40.0, px.1 - 60.0)).unwrap();
        assert!((up.x - tool.x).abs() < 1e-9 && (up.y - tool.y).abs() < 1e-9);
        assert!(up.z > tool.z + 0.02, "{up}");
        let h = grab(&cam, &vp, tool, px, Constraint::Horizontal, Q);
        let across = hand_position(&cam, &vp, &h, (px.0 + 40.0, px.1 - 60.0)).unwrap();
        assert!((across.z - tool.z).abs() < 1e-9);
        assert!((across - tool).norm() > 0.05, "{across}");
        // Aiming at a point's screen position in the horizontal plane of its height puts the
        // hand on it.
        let target = Vector3::new(0.52, 0.04, 0.3);
        let tp = cam.project(&target, &vp).unwrap();
        let on = hand_position(&cam, &vp, &h, tp).unwrap();
        assert!((on - target).norm() < 1e-4, "{on}");
        assert_eq!(Constraint::from_modifiers(true, true), Constraint::Vertical);
        assert_eq!(
            Constraint::from_modifiers(false, true),
            Constraint::Horizontal
        );
    }
}
