//! The key point table: select, edit numerically (mm, roll / pitch / yaw °), insert after,
//! delete. An edit is sent as soon as a value changes.

use crate::action::Action;
use crate::model::Model;
use nalgebra::{UnitQuaternion, Vector3};
use vguide_shared::KeyPoint;

const HEADER: [&str; 8] = ["#", "x mm", "y mm", "z mm", "r°", "p°", "y°", ""];
/// Drag speed of the values, per point of mouse motion (mm or °).
const DRAG_SPEED: f64 = 0.5;
/// A guide keeps at least this many key points.
const MIN_KEY_POINTS: usize = 2;

pub fn show(ui: &mut egui::Ui, model: &Model) -> Vec<Action> {
    let Some(g) = &model.guide else {
        return Vec::new();
    };
    let kps = &g.version.key_points;
    let editable = model.can_control;
    let mut actions = Vec::new();
    egui::Grid::new("kps")
        .striped(true)
        .num_columns(HEADER.len())
        .show(ui, |ui| {
            for h in HEADER {
                ui.small(h);
            }
            ui.end_row();
            for (i, kp) in kps.iter().enumerate() {
                if ui
                    .selectable_label(model.selected == Some(i), i.to_string())
                    .clicked()
                {
                    actions.push(Action::Select(Some(i)));
                }
                if let Some(key_point) = values(ui, kp, editable) {
                    actions.push(Action::MoveKeyPoint {
                        index: i,
                        key_point,
                    });
                }
                ui.horizontal(|ui| {
                    let insert = egui::Button::new("+").small();
                    if ui
                        .add_enabled(editable, insert)
                        .on_hover_text("insert after")
                        .clicked()
                    {
                        actions.push(Action::InsertKeyPoint {
                            index: i + 1,
                            key_point: inserted_after(kps, i),
                        });
                    }
                    let delete = egui::Button::new("−").small();
                    if ui
                        .add_enabled(editable && kps.len() > MIN_KEY_POINTS, delete)
                        .on_hover_text("delete")
                        .clicked()
                    {
                        actions.push(Action::DeleteKeyPoint { index: i });
                    }
                });
                ui.end_row();
            }
        });
    actions
}

/// The six value cells of a key point; the edited key point if one changed.
fn values(ui: &mut egui::Ui, kp: &KeyPoint, editable: bool) -> Option<KeyPoint> {
    let mut p_mm = kp.position.map(|v| v * 1e3);
    let (r, p, y) = UnitQuaternion::from_quaternion(kp.q()).euler_angles();
    let mut rpy_deg = [r.to_degrees(), p.to_degrees(), y.to_degrees()];
    let mut changed = false;
    for v in p_mm.iter_mut().chain(rpy_deg.iter_mut()) {
        let cell = egui::DragValue::new(v).speed(DRAG_SPEED).max_decimals(1);
        changed |= ui.add_enabled(editable, cell).changed();
    }
    changed.then(|| {
        let [r, p, y] = rpy_deg.map(f64::to_radians);
        let q = UnitQuaternion::from_euler_angles(r, p, y);
        KeyPoint::new(Vector3::from(p_mm.map(|v| v / 1e3)), *q.quaternion())
    })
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
    use crate::panels::testing::Harness;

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
        let mut h = Harness::new();
        h.run(|ui| show(ui, &m));
        assert_eq!(h.click("2", |ui| show(ui, &m)), [Action::Select(Some(2))]);
        let a = h.click("+", |ui| show(ui, &m));
        assert!(
            matches!(a.as_slice(), [Action::InsertKeyPoint { index: 1, .. }]),
            "{a:?}"
        );
        let a = h.click("−", |ui| show(ui, &m));
        assert_eq!(a, [Action::DeleteKeyPoint { index: 0 }]);
    }
}
