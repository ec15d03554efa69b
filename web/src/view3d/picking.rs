//! Where the key points and the tool are on screen, and what a press at a screen position
//! picks.

use crate::camera::{OrbitCamera, Viewport};
use crate::model::Model;

/// Pick radius on screen, points.
pub const PICK_PX: f32 = 12.0;
/// The tool is picked within this multiple of [`PICK_PX`] (it is a small target).
const TOOL_PICK_SCALE: f32 = 1.6;

/// What a press picks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Pick {
    KeyPoint(usize),
    /// The tool (only for a viewer that controls the session).
    Tool,
    Background,
}

/// A screen position, points.
pub type ScreenPos = (f32, f32);

/// Screen positions of the shown guide's key points (`(-1, -1)` behind the camera) and of the
/// tool centre point.
pub fn screen_points(
    camera: &OrbitCamera,
    vp: &Viewport,
    model: &Model,
) -> (Vec<ScreenPos>, Option<ScreenPos>) {
    let key_points = model
        .shown_guide()
        .map(|g| {
            g.version
                .key_points
                .iter()
                .map(|kp| camera.project(&kp.p(), vp).unwrap_or((-1.0, -1.0)))
                .collect()
        })
        .unwrap_or_default();
    let tool = model
        .state
        .as_ref()
        .and_then(|s| camera.project(&s.tool.p(), vp));
    (key_points, tool)
}

/// What a press at `p` (points) picks. The tool and key points can overlap on screen: the
/// closer one wins.
pub fn pick(
    p: (f32, f32),
    key_points_px: &[(f32, f32)],
    tool_px: Option<(f32, f32)>,
    can_control: bool,
) -> Pick {
    let dist = |(x, y): (f32, f32)| ((x - p.0).powi(2) + (y - p.1).powi(2)).sqrt();
    let key = key_points_px
        .iter()
        .enumerate()
        .map(|(i, &s)| (i, dist(s)))
        .filter(|(_, d)| *d < PICK_PX)
        .min_by(|a, b| a.1.total_cmp(&b.1));
    let tool_d = tool_px.map_or(f32::INFINITY, dist);
    let on_tool =
        can_control && tool_d < PICK_PX * TOOL_PICK_SCALE && key.is_none_or(|(_, d)| tool_d < d);
    match key {
        _ if on_tool => Pick::Tool,
        Some((i, _)) => Pick::KeyPoint(i),
        None => Pick::Background,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_closest_target_wins_and_observers_cannot_pick_the_tool() {
        let kps = [(100.0, 100.0), (108.0, 100.0), (300.0, 300.0)];
        assert_eq!(pick((107.0, 101.0), &kps, None, true), Pick::KeyPoint(1));
        assert_eq!(pick((150.0, 150.0), &kps, None, true), Pick::Background);
        let tool = Some((310.0, 300.0));
        assert_eq!(pick((311.0, 300.0), &kps, tool, true), Pick::Tool);
        assert_eq!(pick((302.0, 300.0), &kps, tool, true), Pick::KeyPoint(2));
        assert_eq!(pick((311.0, 300.0), &kps, tool, false), Pick::KeyPoint(2));
        // The tool is picked a little farther out than key points.
        assert_eq!(pick((328.0, 300.0), &kps, tool, true), Pick::Tool);
        assert_eq!(pick((328.0, 300.0), &kps, tool, false), Pick::Background);
    }
}
