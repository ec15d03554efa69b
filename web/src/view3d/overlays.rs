//! 2D overlays on the 3D view: key point indices, the gizmo, an invalid preview's error, the
//! lost connection, the hints.

use egui::{Align2, Color32, FontId, Painter, Pos2, Rect, Stroke, StrokeKind, vec2};

/// The hint line at the bottom right.
pub const HINTS: &str = "drag: orbit · shift/right drag: pan · wheel: zoom · drag the tool: move the hand · click a key point: edit";
/// Colour of the lost-connection frame (the browser test counts its pixels).
pub const LOST_COLOR: Color32 = Color32::from_rgb(220, 120, 30);

/// What the overlays show this frame.
pub struct Overlays<'a> {
    /// Screen positions of the key points, points (negative: behind the camera).
    pub key_points_px: &'a [(f32, f32)],
    /// The gizmo's triangles, when it is shown.
    pub gizmo: Option<egui::Mesh>,
    /// Why the edit preview is invalid.
    pub preview_error: Option<&'a str>,
    pub connection_lost: bool,
}

pub fn draw(painter: &Painter, rect: Rect, o: Overlays<'_>) {
    key_point_labels(painter, o.key_points_px);
    if let Some(mesh) = o.gizmo {
        painter.add(egui::Shape::mesh(mesh));
    }
    if let Some(e) = o.preview_error {
        painter.text(
            rect.left_bottom() + vec2(10.0, -10.0),
            Align2::LEFT_BOTTOM,
            e,
            FontId::proportional(13.0),
            Color32::RED,
        );
    }
    if o.connection_lost {
        connection_lost(painter, rect);
    }
    painter.text(
        rect.right_bottom() + vec2(-10.0, -8.0),
        Align2::RIGHT_BOTTOM,
        HINTS,
        FontId::proportional(11.0),
        Color32::from_gray(110),
    );
}

fn key_point_labels(painter: &Painter, key_points_px: &[(f32, f32)]) {
    for (i, (x, y)) in key_points_px.iter().enumerate() {
        if *x >= 0.0 {
            painter.text(
                Pos2::new(x + 8.0, y - 8.0),
                Align2::LEFT_BOTTOM,
                i.to_string(),
                FontId::monospace(11.0),
                Color32::from_rgb(40, 40, 60),
            );
        }
    }
}

fn connection_lost(painter: &Painter, rect: Rect) {
    painter.rect_stroke(
        rect.shrink(2.0),
        0.0,
        Stroke::new(3.0, LOST_COLOR),
        StrokeKind::Inside,
    );
    painter.text(
        rect.center_top() + vec2(0.0, 20.0),
        Align2::CENTER_TOP,
        "connection lost — reconnecting…",
        FontId::proportional(16.0),
        Color32::from_rgb(200, 90, 20),
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::panels::testing::Harness;

    #[test]
    fn labels_skip_points_behind_the_camera_and_a_lost_connection_is_framed() {
        let mut h = Harness::new();
        h.run(|ui| {
            let rect = ui.max_rect();
            let o = Overlays {
                key_points_px: &[(100.0, 100.0), (-1.0, -1.0), (200.0, 100.0)],
                gizmo: None,
                preview_error: Some("too close"),
                connection_lost: true,
            };
            draw(&ui.painter_at(rect), rect, o);
            Vec::new()
        });
        let texts = h.texts();
        for t in [
            "0",
            "2",
            "too close",
            "connection lost — reconnecting…",
            HINTS,
        ] {
            assert!(texts.iter().any(|s| s == t), "{t} not drawn: {texts:?}");
        }
        assert!(!texts.iter().any(|s| s == "1"));
    }
}
