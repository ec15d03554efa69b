//! The replay's timeline (docs/recordings.md, "Replay"): play / pause, a frame back and
//! forward, the speed, the time, and a scrubber with the recording's events on it (guide
//! versions blue, modes green, faults red, the rest grey). Clicking or dragging on the
//! scrubber seeks.

use super::controls::mark;
use crate::action::Action;
use crate::source::replay::{ReplayControl, SPEEDS, Timeline, TimelineMark};
use egui::{Color32, Sense, Stroke, pos2, vec2};

/// Height of the scrubber, points.
pub const SCRUBBER_H: f32 = 26.0;
/// A mark is named in the tooltip when the pointer is this close to it, points.
const MARK_HOVER_PX: f32 = 5.0;

fn mark_colour(kind: &str) -> Color32 {
    match kind {
        "guide_changed" => Color32::from_rgb(60, 140, 255),
        "mode_changed" => Color32::from_rgb(60, 190, 90),
        "fault" => Color32::from_rgb(230, 60, 60),
        _ => Color32::from_gray(150),
    }
}

pub fn show(ui: &mut egui::Ui, t: &Timeline) -> Vec<Action> {
    let mut actions = Vec::new();
    if let Some(e) = &t.error {
        ui.colored_label(Color32::from_rgb(230, 60, 60), e);
        return actions;
    }
    if !t.loaded {
        ui.label(format!("loading recording {}…", t.recording));
        return actions;
    }
    ui.horizontal(|ui| {
        let (text, c) = if t.playing {
            ("⏸ pause", ReplayControl::Pause)
        } else {
            ("▶ play", ReplayControl::Play)
        };
        let play = ui.button(text);
        if mark(ui, "replay:play", play).clicked() {
            actions.push(Action::Replay(c));
        }
        let back = ui.button("◀ frame").on_hover_text("one frame back");
        if mark(ui, "replay:step_back", back).clicked() {
            actions.push(Action::Replay(ReplayControl::Step(-1)));
        }
        let fwd = ui.button("frame ▶").on_hover_text("one frame forward");
        if mark(ui, "replay:step_forward", fwd).clicked() {
            actions.push(Action::Replay(ReplayControl::Step(1)));
        }
        ui.separator();
        for s in SPEEDS {
            let r = ui.selectable_label(t.speed == s, format!("{s}×"));
            if mark(ui, format!("replay:speed:{s}"), r).clicked() {
                actions.push(Action::Replay(ReplayControl::Speed(s)));
            }
        }
        ui.separator();
        ui.monospace(format!(
            "{:8.2} / {:.2} s   frame {} / {}",
            t.position_s,
            t.duration_s,
            t.frame + 1,
            t.frames
        ));
        ui.separator();
        ui.label(format!(
            "recording {} ({:.1} MB, loaded in {:.0} ms)",
            super::session::short_id(&t.recording),
            t.bytes as f64 / 1e6,
            t.load_ms
        ));
        if t.truncated {
            ui.colored_label(
                Color32::from_rgb(220, 120, 30),
                "cut short: the server stopped while recording",
            );
        }
    });
    actions.extend(scrubber(ui, t));
    actions
}

/// The time axis: the part played filled, the events as ticks, the playhead.
fn scrubber(ui: &mut egui::Ui, t: &Timeline) -> Option<Action> {
    let w = ui.available_width();
    let (rect, resp) = ui.allocate_exact_size(vec2(w, SCRUBBER_H), Sense::click_and_drag());
    let resp = mark(ui, "replay:scrubber", resp);
    let span = t.duration_s.max(1e-9);
    let x_of = |s: f64| rect.left() + (s / span).clamp(0.0, 1.0) as f32 * rect.width();
    let p = ui.painter_at(rect);
    p.rect_filled(rect, 3.0, Color32::from_gray(40));
    let played = egui::Rect::from_min_max(rect.min, pos2(x_of(t.position_s), rect.max.y));
    p.rect_filled(played, 3.0, Color32::from_rgb(50, 70, 100));
    for m in t.marks.iter() {
        let x = x_of(m.t_s);
        p.line_segment(
            [pos2(x, rect.top() + 3.0), pos2(x, rect.bottom() - 3.0)],
            Stroke::new(2.0, mark_colour(&m.kind)),
        );
    }
    let x = x_of(t.position_s);
    p.line_segment(
        [pos2(x, rect.top()), pos2(x, rect.bottom())],
        Stroke::new(2.0, Color32::WHITE),
    );
    p.circle_filled(pos2(x, rect.center().y), 5.0, Color32::WHITE);
    let seek = (resp.clicked() || resp.dragged())
        .then(|| resp.interact_pointer_pos())
        .flatten()
        .map(|pos| {
            let f = ((pos.x - rect.left()) / rect.width()).clamp(0.0, 1.0) as f64;
            Action::Replay(ReplayControl::Seek(f * t.duration_s))
        });
    if let Some(hover) = resp.hover_pos()
        && let Some(m) = nearest_mark(&t.marks, hover.x, x_of)
    {
        resp.on_hover_text(format!("{:.2} s: {}", m.t_s, m.label));
    }
    seek
}

/// The mark nearest to `x` within [`MARK_HOVER_PX`].
fn nearest_mark(
    marks: &[TimelineMark],
    x: f32,
    x_of: impl Fn(f64) -> f32,
) -> Option<&TimelineMark> {
    marks
        .iter()
        .map(|m| ((x_of(m.t_s) - x).abs(), m))
        .filter(|(d, _)| *d <= MARK_HOVER_PX)
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, m)| m)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::panels::testing::Harness;
    use std::sync::Arc;

    fn timeline() -> Timeline {
        Timeline {
            loaded: true,
            duration_s: 10.0,
            position_s: 2.5,
            frames: 1001,
            frame: 250,
            marks: Arc::from(vec![TimelineMark {
                t_s: 5.0,
                kind: "guide_changed".into(),
                label: "guide 1 v2".into(),
            }]),
            ..Timeline::loading("0123abcd-ef", None)
        }
    }

    #[test]
    fn buttons_play_step_and_set_the_speed() {
        let t = timeline();
        let mut h = Harness::new();
        h.run(|ui| show(ui, &t));
        assert_eq!(
            h.click("▶ play", |ui| show(ui, &t)),
            [Action::Replay(ReplayControl::Play)]
        );
        assert_eq!(
            h.click("◀ frame", |ui| show(ui, &t)),
            [Action::Replay(ReplayControl::Step(-1))]
        );
        assert_eq!(
            h.click("4×", |ui| show(ui, &t)),
            [Action::Replay(ReplayControl::Speed(4.0))]
        );
        let playing = Timeline {
            playing: true,
            ..timeline()
        };
        h.run(|ui| show(ui, &playing));
        assert_eq!(
            h.click("⏸ pause", |ui| show(ui, &playing)),
            [Action::Replay(ReplayControl::Pause)]
        );
        assert!(
            h.texts().iter().any(|s| s.contains("2.50 / 10.00 s")),
            "{:?}",
            h.texts()
        );
    }

    #[test]
    fn loading_and_failure_say_so() {
        let mut h = Harness::new();
        let t = Timeline::loading("abc", None);
        h.run(|ui| show(ui, &t));
        assert!(h.texts().iter().any(|s| s == "loading recording abc…"));
        let t = Timeline::loading("abc", Some("cannot replay recording abc: no".into()));
        h.run(|ui| show(ui, &t));
        assert!(h.texts().iter().any(|s| s.starts_with("cannot replay")));
    }
}
