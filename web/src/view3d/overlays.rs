//! 2D overlays on the 3D view: key point indices (decluttered), the gizmo, the tool's
//! rotation rings, an invalid preview's error, the lost connection, the hints of what the
//! pointer and keys do (for this role, and for the drag in progress).

use super::Drag;
use super::rotate_handle::{AXIS_NAMES, Rings};
use crate::model::Model;
use egui::{Align2, Color32, FontId, Painter, Pos2, Rect, Stroke, StrokeKind, vec2};

/// Hints for an operator with nothing dragged.
pub const HINTS: &str = "drag: orbit · shift/right drag: pan · wheel: zoom · drag the tool: move the hand (shift: vertical, ctrl: horizontal) · drag a ring: turn it · space: record · click a key point: edit";
/// Hints for an observer, who can only look.
pub const OBSERVER_HINTS: &str =
    "observer (read-only): drag: orbit · shift/right drag: pan · wheel: zoom";
/// Colour of the lost-connection frame (the browser test counts its pixels).
pub const LOST_COLOR: Color32 = Color32::from_rgb(220, 120, 30);
/// Colours of the rotation rings, by tool axis.
pub const RING_COLORS: [Color32; 3] = [
    Color32::from_rgb(220, 50, 50),
    Color32::from_rgb(40, 170, 60),
    Color32::from_rgb(50, 90, 230),
];
/// Label box of one digit, points (labels that would overlap are not drawn).
const LABEL_CHAR_W: f32 = 7.0;
const LABEL_H: f32 = 12.0;

/// What the overlays show this frame.
pub struct Overlays<'a> {
    /// Screen positions of the key points, points (negative: behind the camera).
    pub key_points_px: &'a [(f32, f32)],
    pub selected: Option<usize>,
    /// The gizmo's triangles, when it is shown.
    pub gizmo: Option<egui::Mesh>,
    /// The tool's rotation rings, the one under the pointer (or dragged), and the ring
    /// being dragged with its angle so far (rad).
    pub rings: Option<&'a Rings>,
    pub hot_ring: Option<usize>,
    pub rotating: Option<(usize, f64)>,
    /// Why the edit preview is invalid.
    pub preview_error: Option<&'a str>,
    pub connection_lost: bool,
    pub hints: String,
}

/// What the pointer and the keys do now, for the hint line.
pub fn hints(model: &Model, drag: Drag) -> String {
    if model.replay.is_some() {
        return "replay (read-only): the timeline below plays and seeks · drag: orbit · \
                shift/right drag: pan · wheel: zoom"
            .into();
    }
    if !model.can_control {
        return OBSERVER_HINTS.into();
    }
    if !model.controls_enabled() {
        return "not connected: the controls are off until the session is back · drag: orbit · wheel: zoom".into();
    }
    let base = hints_for_drag(drag);
    if model.state.as_ref().is_some_and(|s| s.approaching) {
        return format!("approaching the guide gently (≤ 30 N, ≤ 0.25 m/s) · {base}");
    }
    base
}

fn hints_for_drag(drag: Drag) -> String {
    match drag {
        Drag::Hand(g) => format!(
            "moving the hand in the {} · shift: vertical · ctrl: horizontal · space: record · release: let go",
            g.constraint.name()
        ),
        Drag::Rotate(g) => format!(
            "turning the hand about the tool's {} axis · sweep around the tool · space: record · release: let go",
            AXIS_NAMES[g.ring]
        ),
        _ => HINTS.into(),
    }
}

/// Draws the overlays; returns the number of key point labels drawn.
pub fn draw(painter: &Painter, rect: Rect, o: Overlays<'_>) -> usize {
    let labels = key_point_labels(painter, o.key_points_px, o.selected);
    if let Some(mesh) = o.gizmo {
        painter.add(egui::Shape::mesh(mesh));
    }
    if let Some(r) = o.rings {
        rings(painter, r, o.hot_ring, o.rotating);
    }
    if let Some(e) = o.preview_error {
        painter.text(
            rect.left_bottom() + vec2(10.0, -26.0),
            Align2::LEFT_BOTTOM,
            e,
            FontId::proportional(14.0),
            Color32::RED,
        );
    }
    if o.connection_lost {
        connection_lost(painter, rect);
    }
    // On a backdrop: over the arm or the board the grey text could not be read.
    let galley =
        painter.layout_no_wrap(o.hints, FontId::proportional(11.0), Color32::from_gray(60));
    let at = rect.right_bottom() + vec2(-10.0 - galley.size().x, -8.0 - galley.size().y);
    let backdrop = Rect::from_min_size(at, galley.size()).expand(3.0);
    painter.rect_filled(
        backdrop,
        3.0,
        Color32::from_rgba_unmultiplied(255, 255, 255, 215),
    );
    painter.galley(at, galley, Color32::from_gray(60));
    labels
}

/// Which key point labels to draw: the selected one first, then in order, each only if its
/// box does not overlap one already placed (hundreds of close key points never become a
/// blob of digits).
pub fn placed_labels(key_points_px: &[(f32, f32)], selected: Option<usize>) -> Vec<usize> {
    let mut placed: Vec<(usize, Rect)> = Vec::new();
    let order = selected
        .into_iter()
        .chain((0..key_points_px.len()).filter(|i| Some(*i) != selected));
    for i in order {
        let Some(&(x, y)) = key_points_px.get(i) else {
            continue;
        };
        if x < 0.0 {
            continue;
        }
        let r = label_rect(i, (x, y));
        if placed.iter().all(|(_, p)| !p.intersects(r)) {
            placed.push((i, r));
        }
    }
    placed.into_iter().map(|(i, _)| i).collect()
}

/// The box of key point `i`'s label at screen position `p`, with a small margin.
fn label_rect(i: usize, (x, y): (f32, f32)) -> Rect {
    let w = LABEL_CHAR_W * i.to_string().len() as f32;
    Rect::from_min_size(Pos2::new(x + 7.0, y - 8.0 - LABEL_H), vec2(w, LABEL_H)).expand(1.5)
}

fn key_point_labels(
    painter: &Painter,
    key_points_px: &[(f32, f32)],
    selected: Option<usize>,
) -> usize {
    let shown = placed_labels(key_points_px, selected);
    for &i in &shown {
        let (x, y) = key_points_px[i];
        painter.text(
            Pos2::new(x + 8.0, y - 8.0),
            Align2::LEFT_BOTTOM,
            i.to_string(),
            FontId::monospace(11.0),
            Color32::from_rgb(40, 40, 60),
        );
    }
    shown.len()
}

fn rings(painter: &Painter, r: &Rings, hot: Option<usize>, rotating: Option<(usize, f64)>) {
    for (i, ring) in r.rings.iter().enumerate() {
        let n = ring.points_px.len();
        let width = if hot == Some(i) { 3.0 } else { 1.6 };
        for k in 0..n {
            let (a, front) = ring.points_px[k];
            let (b, _) = ring.points_px[(k + 1) % n];
            let c = if front {
                RING_COLORS[i]
            } else {
                RING_COLORS[i].gamma_multiply(0.35)
            };
            painter.line_segment(
                [Pos2::new(a.0, a.1), Pos2::new(b.0, b.1)],
                Stroke::new(width, c),
            );
        }
        let g = Pos2::new(ring.grab_px.0, ring.grab_px.1);
        painter.circle_filled(g, 3.5, RING_COLORS[i]);
    }
    if let Some((i, angle)) = rotating {
        painter.text(
            Pos2::new(r.center_px.0 + 56.0, r.center_px.1 - 56.0),
            Align2::LEFT_BOTTOM,
            format!("{}: {:+.1}°", AXIS_NAMES[i], angle.to_degrees()),
            FontId::proportional(14.0),
            RING_COLORS[i],
        );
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
        "connection lost — reconnecting… (controls are off)",
        FontId::proportional(16.0),
        Color32::from_rgb(200, 90, 20),
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::fixtures;
    use crate::panels::testing::Harness;

    fn overlays(kps: &[(f32, f32)]) -> Overlays<'_> {
        Overlays {
            key_points_px: kps,
            selected: None,
            gizmo: None,
            rings: None,
            hot_ring: None,
            rotating: None,
            preview_error: Some("too close"),
            connection_lost: true,
            hints: HINTS.into(),
        }
    }

    #[test]
    fn labels_skip_points_behind_the_camera_and_a_lost_connection_is_framed() {
        let mut h = Harness::new();
        h.run(|ui| {
            let rect = ui.max_rect();
            let kps = [(100.0, 100.0), (-1.0, -1.0), (200.0, 100.0)];
            assert_eq!(draw(&ui.painter_at(rect), rect, overlays(&kps)), 2);
            Vec::new()
        });
        let texts = h.texts();
        for t in [
            "0",
            "2",
            "too close",
            "connection lost — reconnecting… (controls are off)",
            HINTS,
        ] {
            assert!(texts.iter().any(|s| s == t), "{t} not drawn: {texts:?}");
        }
        assert!(!texts.iter().any(|s| s == "1"));
    }

    /// The new user's refinement: 878 key points, their labels a blob.
    #[test]
    fn hundreds_of_close_key_points_get_a_readable_number_of_labels() {
        let kps: Vec<(f32, f32)> = (0..878)
            .map(|i| {
                let t = i as f32 / 878.0 * 6.0;
                (400.0 + 150.0 * t.cos(), 300.0 + 100.0 * t.sin())
            })
            .collect();
        let shown = placed_labels(&kps, Some(500));
        assert_eq!(shown[0], 500);
        assert!(shown.len() < 80, "{} labels", shown.len());
        assert!(shown.len() > 10);
        // No two drawn labels overlap.
        for (a, &i) in shown.iter().enumerate() {
            for &j in &shown[a + 1..] {
                assert!(!label_rect(i, kps[i]).intersects(label_rect(j, kps[j])));
            }
        }
        // Well-spaced key points are all labelled.
        let spaced: Vec<_> = (0..10).map(|i| (50.0 + 60.0 * i as f32, 100.0)).collect();
        assert_eq!(placed_labels(&spaced, None).len(), 10);
    }

    /// The new user's observer page offered "drag the tool: move the hand".
    #[test]
    fn observers_are_not_offered_what_they_cannot_do() {
        let mut m = fixtures::operator();
        assert_eq!(hints(&m, Drag::None), HINTS);
        m.can_control = false;
        let h = hints(&m, Drag::None);
        assert!(h.starts_with("observer") && !h.contains("tool") && !h.contains("record"));
        let mut m = fixtures::operator();
        m.connected = false;
        assert!(hints(&m, Drag::None).starts_with("not connected"));
    }

    /// Engaging a guided mode far from the guide approaches it slowly: the viewer says so.
    #[test]
    fn an_approach_to_the_guide_is_announced() {
        let mut m = fixtures::operator();
        let mut st = fixtures::state([0.4, 0.1, 0.3]);
        st.approaching = true;
        m.state = Some(st);
        assert!(hints(&m, Drag::None).starts_with("approaching the guide"));
        m.state.as_mut().unwrap().approaching = false;
        assert_eq!(hints(&m, Drag::None), HINTS);
    }
}
