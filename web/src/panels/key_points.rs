//! The key point table: select, edit numerically (mm, roll / pitch / yaw °), insert after,
//! delete. One user edit is one version: a typed value is sent on Enter or when the field
//! loses focus (not on every keystroke), a dragged value when the drag is released (the 3D
//! view previews it meanwhile). Until the server's new version arrives the row shows the
//! edited values.

use super::controls::mark;
use crate::action::Action;
use crate::model::Model;
use nalgebra::{UnitQuaternion, Vector3};
use vguide_shared::KeyPoint;

const HEADER: [&str; 8] = ["#", "x mm", "y mm", "z mm", "r°", "p°", "y°", ""];
/// Names of the value columns (`vguideStatus.controls` names cells `kp:{row}:{column}`).
pub const COLUMNS: [&str; 6] = ["x", "y", "z", "roll", "pitch", "yaw"];
/// Drag speed of the values, per point of mouse motion (mm or °).
const DRAG_SPEED: f64 = 0.5;
/// Width of a value cell, points (fixed: typing does not widen the table).
const CELL_W: f32 = 40.0;
const CELL_H: f32 = 18.0;
/// A guide keeps at least this many key points.
const MIN_KEY_POINTS: usize = 2;

/// A key point edited in the table and not yet in a version of the server.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KpDraft {
    pub index: usize,
    /// The version it edits.
    pub base_version: u32,
    pub key_point: KeyPoint,
    /// Sent; waiting for the new version.
    pub committed: bool,
}

/// `draft` is the panel's edit in progress, kept between frames.
pub fn show(ui: &mut egui::Ui, model: &Model, draft: &mut Option<KpDraft>) -> Vec<Action> {
    let Some(g) = &model.guide else {
        ui.label("no guide attached");
        return Vec::new();
    };
    let version = g.version.version;
    if draft.is_some_and(|d| d.base_version != version) {
        // The new version (ours, or someone else's) replaces the edit.
        *draft = None;
    }
    let kps = &g.version.key_points;
    let editable = model.controls_enabled();
    let mut actions = Vec::new();
    egui::ScrollArea::horizontal()
        .id_salt("kps-scroll")
        .show(ui, |ui| {
            egui::Grid::new("kps")
                .striped(true)
                .num_columns(HEADER.len())
                .show(ui, |ui| {
                    for h in HEADER {
                        ui.small(h);
                    }
                    ui.end_row();
                    for (i, kp) in kps.iter().enumerate() {
                        let r = ui.selectable_label(model.selected == Some(i), i.to_string());
                        if mark(ui, format!("kp:{i}"), r).clicked() {
                            actions.push(Action::Select(Some(i)));
                        }
                        let shown = draft.filter(|d| d.index == i).map_or(*kp, |d| d.key_point);
                        match values(ui, i, &shown, editable) {
                            Cell::Unchanged => {}
                            Cell::Dragging(key_point) => {
                                *draft = Some(KpDraft {
                                    index: i,
                                    base_version: version,
                                    key_point,
                                    committed: false,
                                });
                                actions.push(Action::PreviewKeyPoint {
                                    index: i,
                                    key_point,
                                });
                            }
                            Cell::Commit(key_point) if key_point != *kp => {
                                *draft = Some(KpDraft {
                                    index: i,
                                    base_version: version,
                                    key_point,
                                    committed: true,
                                });
                                actions.push(Action::MoveKeyPoint {
                                    index: i,
                                    key_point,
                                });
                            }
                            Cell::Commit(_) => {
                                if draft.is_some_and(|d| d.index == i && !d.committed) {
                                    *draft = None;
                                }
                            }
                        }
                        ui.horizontal(|ui| {
                            let insert = egui::Button::new("+").small();
                            let r = ui
                                .add_enabled(editable, insert)
                                .on_hover_text("insert after");
                            if mark(ui, format!("kp:{i}:insert"), r).clicked() {
                                actions.push(Action::InsertKeyPoint {
                                    index: i + 1,
                                    key_point: inserted_after(kps, i),
                                });
                            }
                            let delete = egui::Button::new("−").small();
                            let r = ui
                                .add_enabled(editable && kps.len() > MIN_KEY_POINTS, delete)
                                .on_hover_text("delete");
                            if mark(ui, format!("kp:{i}:delete"), r).clicked() {
                                actions.push(Action::DeleteKeyPoint { index: i });
                            }
                        });
                        ui.end_row();
                    }
                });
        });
    actions
}

/// What happened to a row's value cells this frame.
enum Cell {
    Unchanged,
    /// A value is being dragged: preview this.
    Dragging(KeyPoint),
    /// An edit is complete (Enter, focus loss, drag released): send this.
    Commit(KeyPoint),
}

/// The six value cells of key point `row`.
fn values(ui: &mut egui::Ui, row: usize, kp: &KeyPoint, editable: bool) -> Cell {
    let mut p_mm = kp.position.map(|v| v * 1e3);
    let (r, p, y) = UnitQuaternion::from_quaternion(kp.q()).euler_angles();
    let mut rpy_deg = [r.to_degrees(), p.to_degrees(), y.to_degrees()];
    let (mut changed, mut dragging, mut done) = (false, false, false);
    for (c, v) in p_mm.iter_mut().chain(rpy_deg.iter_mut()).enumerate() {
        let cell = egui::DragValue::new(v)
            .speed(DRAG_SPEED)
            .max_decimals(1)
            .update_while_editing(false)
            .clip_text(true);
        let r = ui.add_enabled_ui(editable, |ui| ui.add_sized([CELL_W, CELL_H], cell));
        let r = mark(ui, format!("kp:{row}:{}", COLUMNS[c]), r.inner);
        changed |= r.changed();
        dragging |= r.dragged() && !r.drag_stopped();
        // A typed value changes only on Enter or focus loss; a drag ends on release.
        done |= (r.changed() && !r.dragged()) || r.drag_stopped();
    }
    let edited = || {
        let [r, p, y] = rpy_deg.map(f64::to_radians);
        let q = UnitQuaternion::from_euler_angles(r, p, y);
        KeyPoint::new(Vector3::from(p_mm.map(|v| v / 1e3)), *q.quaternion())
    };
    if done {
        Cell::Commit(if changed { edited() } else { *kp })
    } else if changed || dragging {
        Cell::Dragging(edited())
    } else {
        Cell::Unchanged
    }
}

/// A key point to insert after key point `i`: midway to the next one, or past the last one
/// by half the last step.
pub fn inserted_after(kps: &[KeyPoint], i: usize) -> KeyPoint {
    let a = kps[i];
    match kps.get(i + 1) {
        Some(b) => KeyPoint::new(
            (a.p() + b.p()) / 2.0,
            vguide_shared::quat::slerp(0.5, &a.q(), &b.q()),
        ),
        None => KeyPoint::new(a.p() + (a.p() - kps[i - 1].p()) * 0.5, a.q()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::fixtures;
    use crate::panels::controls;
    use crate::panels::testing::Harness;
    use egui::{Event, Key, Modifiers, PointerButton};

    #[test]
    fn inserted_key_points_go_midway_or_past_the_end() {
        let kps = fixtures::version(1, 0.0).key_points;
        let mid = inserted_after(&kps, 1);
        assert!((mid.p() - Vector3::new(0.475, 0.0, 0.3)).norm() < 1e-12);
        let end = inserted_after(&kps, 3);
        assert!((end.p() - Vector3::new(0.575, 0.0, 0.3)).norm() < 1e-12);
    }

    #[test]
    fn rows_select_insert_and_delete() {
        let m = fixtures::operator();
        let mut d = None;
        let mut h = Harness::new();
        h.run(|ui| show(ui, &m, &mut d));
        assert_eq!(
            h.click("2", |ui| show(ui, &m, &mut d)),
            [Action::Select(Some(2))]
        );
        let a = h.click("+", |ui| show(ui, &m, &mut d));
        assert!(
            matches!(a.as_slice(), [Action::InsertKeyPoint { index: 1, .. }]),
            "{a:?}"
        );
        let a = h.click("−", |ui| show(ui, &m, &mut d));
        assert_eq!(a, [Action::DeleteKeyPoint { index: 0 }]);
    }

    /// The new user typed `120` into z: it saved 1.0 mm, the next keystrokes were 409s.
    #[test]
    fn typing_a_value_makes_one_edit_on_enter() {
        let m = fixtures::operator();
        let mut d = None;
        let mut h = Harness::new();
        h.run(|ui| show(ui, &m, &mut d));
        let z = controls::take(h.ctx()).0["kp:1:z"].center();
        // Click into the cell (text editing), select all, type 1, 2, 0: nothing is sent.
        let mut actions = h.events(
            vec![
                Event::PointerMoved(z),
                Event::PointerButton {
                    pos: z,
                    button: PointerButton::Primary,
                    pressed: true,
                    modifiers: Modifiers::NONE,
                },
                Event::PointerButton {
                    pos: z,
                    button: PointerButton::Primary,
                    pressed: false,
                    modifiers: Modifiers::NONE,
                },
            ],
            |ui| show(ui, &m, &mut d),
        );
        for c in ["1", "2", "0"] {
            actions.extend(h.events(vec![Event::Text(c.into())], |ui| show(ui, &m, &mut d)));
        }
        assert!(actions.is_empty(), "sent while typing: {actions:?}");
        let a = h.events(vec![Harness::key(Key::Enter)], |ui| show(ui, &m, &mut d));
        let [
            Action::MoveKeyPoint {
                index: 1,
                key_point,
            },
        ] = a.as_slice()
        else {
            panic!("{a:?}");
        };
        assert!(
            (key_point.position[2] - 0.120).abs() < 1e-9,
            "{key_point:?}"
        );
        assert!(d.is_some_and(|d| d.committed));
        // The row shows the typed value until the new version arrives.
        assert!(h.run(|ui| show(ui, &m, &mut d)).is_empty());
        assert!(h.texts().iter().any(|t| t == "120.0"), "{:?}", h.texts());
    }

    /// The new user dragged a value 30 px: 9 versions.
    #[test]
    fn dragging_a_value_previews_and_makes_one_edit_on_release() {
        let m = fixtures::operator();
        let mut d = None;
        let mut h = Harness::new();
        h.run(|ui| show(ui, &m, &mut d));
        let x = controls::take(h.ctx()).0["kp:2:x"].center();
        let press = |pressed| Event::PointerButton {
            pos: x,
            button: PointerButton::Primary,
            pressed,
            modifiers: Modifiers::NONE,
        };
        let mut actions = h.events(vec![Event::PointerMoved(x), press(true)], |ui| {
            show(ui, &m, &mut d)
        });
        for k in 1..=10 {
            let to = x + egui::vec2(3.0 * k as f32, 0.0);
            actions.extend(h.events(vec![Event::PointerMoved(to)], |ui| show(ui, &m, &mut d)));
        }
        let moves = |a: &[Action]| {
            a.iter()
                .filter(|a| matches!(a, Action::MoveKeyPoint { .. }))
                .count()
        };
        assert_eq!(moves(&actions), 0, "{actions:?}");
        assert!(
            actions
                .iter()
                .any(|a| matches!(a, Action::PreviewKeyPoint { index: 2, .. }))
        );
        let done = h.events(
            vec![Event::PointerButton {
                pos: x + egui::vec2(30.0, 0.0),
                button: PointerButton::Primary,
                pressed: false,
                modifiers: Modifiers::NONE,
            }],
            |ui| show(ui, &m, &mut d),
        );
        assert_eq!(moves(&done), 1, "{done:?}");
        let Some(Action::MoveKeyPoint { key_point, .. }) = done.last() else {
            panic!("{done:?}");
        };
        let dx =
            key_point.position[0] - m.guide.as_ref().unwrap().version.key_points[2].position[0];
        assert!(dx > 0.005, "moved {dx} m");
        // The next version clears the draft.
        let mut m2 = fixtures::operator();
        m2.set_guide(Some(fixtures::version(2, 0.0)), 1.0);
        h.run(|ui| show(ui, &m2, &mut d));
        assert!(d.is_none());
    }
}
