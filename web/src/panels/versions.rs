//! The guide and its versions: the shown version, undo / redo, the gizmo's mode, and the
//! version list with a revert button on each earlier version.

use super::controls::mark;
use crate::action::Action;
use crate::model::Model;
use crate::view3d::GizmoKind;
use vguide_shared::protocol::{Change, GuideVersion, VersionSummary};

/// Height of the version list, points.
const LIST_HEIGHT: f32 = 110.0;

pub fn show(ui: &mut egui::Ui, model: &Model, gizmo_kind: GizmoKind) -> Vec<Action> {
    let Some(g) = &model.guide else {
        ui.label("no guide attached");
        return Vec::new();
    };
    let mut actions = Vec::new();
    let text = summary(&g.version);
    ui.add(egui::Label::new(&text).truncate())
        .on_hover_text(&text);
    let editable = model.controls_enabled();
    ui.horizontal(|ui| {
        let idle = editable && !model.history.busy();
        let can_undo = idle && model.history.undo_target().is_some();
        let can_redo = idle && model.history.redo_target().is_some();
        let undo_hover = model
            .history
            .undo_target()
            .map_or("nothing to undo".into(), |v| format!("back to v{v}"));
        let r = ui.add_enabled(can_undo, egui::Button::new("↶ undo"));
        if mark(ui, "undo", r.on_hover_text(undo_hover)).clicked() {
            actions.push(Action::Undo);
        }
        let r = ui.add_enabled(can_redo, egui::Button::new("↷ redo"));
        if mark(ui, "redo", r).clicked() {
            actions.push(Action::Redo);
        }
        ui.separator();
        let mut kind = gizmo_kind;
        ui.radio_value(&mut kind, GizmoKind::Translate, "move");
        ui.radio_value(&mut kind, GizmoKind::Rotate, "rotate");
        if kind != gizmo_kind {
            actions.push(Action::SetGizmoKind(kind));
        }
    });
    let current = g.version.version;
    // Always as high: new versions scroll in, they do not push the panels below down.
    egui::ScrollArea::vertical()
        .max_height(LIST_HEIGHT)
        .min_scrolled_height(LIST_HEIGHT)
        .auto_shrink([false, false])
        .id_salt("versions")
        .show(ui, |ui| {
            for vs in model.versions.iter().rev() {
                if let Some(a) = version_row(ui, vs, current, editable) {
                    actions.push(a);
                }
            }
        });
    actions
}

fn summary(v: &GuideVersion) -> String {
    format!(
        "{} — guide {} v{} ({} key points, s_max {:.3} m, {})",
        v.name,
        v.id,
        v.version,
        v.key_points.len(),
        v.s_max,
        v.parameterization.as_str()
    )
}

fn version_row(
    ui: &mut egui::Ui,
    vs: &VersionSummary,
    current: u32,
    editable: bool,
) -> Option<Action> {
    ui.horizontal(|ui| {
        let mut action = None;
        let label = format!("v{} {}", vs.version, change_label(&vs.change));
        if vs.version == current {
            ui.strong(label);
        } else {
            ui.label(label);
            let r = ui.add_enabled(editable, egui::Button::new("revert").small());
            if mark(ui, format!("revert:v{}", vs.version), r).clicked() {
                action = Some(Action::RevertTo {
                    version: vs.version,
                });
            }
        }
        if let Some(t) = vs.programming_time_s {
            ui.small(format!("{t:.0} s"));
        }
        action
    })
    .inner
}

/// What a version changed, in a few words.
pub fn change_label(c: &Change) -> String {
    match c {
        Change::Created { source } => format!("created ({source:?})").to_lowercase(),
        Change::Recorded { key_points } => format!("recorded ({key_points} kp)"),
        Change::KeyPointMoved { index } => format!("moved kp {index}"),
        Change::KeyPointInserted { index } => format!("inserted kp {index}"),
        Change::KeyPointDeleted { index } => format!("deleted kp {index}"),
        Change::Refined {
            first_replaced,
            last_replaced,
            ..
        } => format!("refined kp {first_replaced}‥{last_replaced}"),
        Change::OrientationTaught { replaced, inserted } => {
            format!("orientations ({replaced} replaced, {inserted} inserted)")
        }
        Change::Reverted { to_version } => format!("reverted to v{to_version}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::fixtures;
    use crate::panels::testing::Harness;
    use vguide_shared::protocol::GuideSource;

    fn row(version: u32, change: Change) -> VersionSummary {
        VersionSummary {
            version,
            created_at: String::new(),
            change,
            key_points: 4,
            programming_time_s: None,
        }
    }

    fn ui_fn(m: &Model) -> impl FnMut(&mut egui::Ui) -> Vec<Action> + '_ {
        move |ui| show(ui, m, GizmoKind::Translate)
    }

    #[test]
    fn undo_is_offered_after_an_edit_and_earlier_versions_can_be_reverted_to() {
        let mut m = fixtures::operator();
        m.versions = vec![
            row(
                1,
                Change::Created {
                    source: GuideSource::Api,
                },
            ),
            row(2, Change::KeyPointMoved { index: 1 }),
        ];
        let mut h = Harness::new();
        h.run(ui_fn(&m));
        assert!(h.click("↶ undo", ui_fn(&m)).is_empty());
        m.apply_edit(fixtures::version(2, 0.01), 0.0);
        h.run(ui_fn(&m));
        assert_eq!(h.click("↶ undo", ui_fn(&m)), [Action::Undo]);
        assert!(h.texts().iter().any(|t| t == "v2 moved kp 1"));
        assert_eq!(
            h.click("revert", ui_fn(&m)),
            [Action::RevertTo { version: 1 }]
        );
        assert_eq!(
            h.click("rotate", ui_fn(&m)),
            [Action::SetGizmoKind(GizmoKind::Rotate)]
        );
    }
}
