//! Dragging the tool: the operator's hand moves in the plane through the grabbed point that
//! faces the camera, keeping the offset between the cursor's ray and the tool centre point.

use crate::camera::{OrbitCamera, Viewport, ray_plane};
use nalgebra::Vector3;

/// A hand drag in progress: the plane's point and the hand's offset from the cursor's ray
/// hit, world, m.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HandGrab {
    pub anchor_m: Vector3<f64>,
    pub offset_m: Vector3<f64>,
}

/// Unit normal of the plane facing the camera (towards the eye).
fn facing(camera: &OrbitCamera) -> Vector3<f64> {
    (camera.eye() - camera.target).normalize()
}

/// Grabs the tool at `tool_m` (world), seen at `tool_px` (points).
pub fn grab(
    camera: &OrbitCamera,
    vp: &Viewport,
    tool_m: Vector3<f64>,
    tool_px: (f32, f32),
) -> HandGrab {
    let (o, d) = camera.ray(tool_px.0, tool_px.1, vp);
    let hit = ray_plane(&o, &d, &tool_m, &facing(camera)).unwrap_or(tool_m);
    HandGrab {
        anchor_m: tool_m,
        offset_m: tool_m - hit,
    }
}

/// Where the hand is with the cursor at `pos_px` (none if the ray misses the plane).
pub fn hand_position(
    camera: &OrbitCamera,
    vp: &Viewport,
    grab: &HandGrab,
    pos_px: (f32, f32),
) -> Option<Vector3<f64>> {
    let (o, d) = camera.ray(pos_px.0, pos_px.1, vp);
    ray_plane(&o, &d, &grab.anchor_m, &facing(camera)).map(|hit| hit + grab.offset_m)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_hand_starts_on_the_tool_and_moves_in_the_plane_facing_the_camera() {
        let cam = OrbitCamera::default();
        let vp = Viewport {
            x: 0.0,
            y: 0.0,
            w: 800.0,
            h: 600.0,
        };
        let tool = Vector3::new(0.45, 0.1, 0.3);
        let px = cam.project(&tool, &vp).unwrap();
        let g = grab(&cam, &vp, tool, (px.0 + 3.0, px.1));
        let at_grab = hand_position(&cam, &vp, &g, (px.0 + 3.0, px.1)).unwrap();
        assert!((at_grab - tool).norm() < 1e-9);
        let moved = hand_position(&cam, &vp, &g, (px.0 + 53.0, px.1 - 20.0)).unwrap();
        assert!((moved - tool).norm() > 0.02);
        assert!((moved - tool).dot(&facing(&cam)).abs() < 1e-9);
    }
}
