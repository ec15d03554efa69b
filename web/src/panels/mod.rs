//! The viewer's panels (in the style of rerun's `re_viewer` `ui/` modules): each is a
//! function of the [`Model`] (and of its own small edit state) that draws and returns the
//! [`Action`]s the user asked for; the app applies them after the frame is drawn.

pub mod alert;
pub mod controls;
pub mod footer;
pub mod gains;
pub mod guide_set;
pub mod key_points;
pub mod plots;
pub mod recording;
pub mod session;
pub mod stats;
pub mod teaching;
pub mod timeline;
pub mod top_bar;
pub mod versions;

#[cfg(test)]
pub(crate) mod testing;

use crate::action::Action;
use crate::model::Model;
use crate::view3d::GizmoKind;
use vguide_shared::protocol::Gains;

/// The panels' own state: what the user is editing before it is applied.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PanelState {
    /// Gains being edited (sent with "apply").
    pub gains: Gains,
    /// The key point edited in the table, until its version arrives.
    pub kp_draft: Option<key_points::KpDraft>,
}

/// The side panel: the session picker without a session, else the collapsible panels and
/// the messages.
pub fn side_panels(
    ui: &mut egui::Ui,
    model: &Model,
    state: &mut PanelState,
    gizmo_kind: GizmoKind,
) -> Vec<Action> {
    if model.session_id.is_none() && model.replay.is_none() {
        return session::show(ui, &model.sessions);
    }
    let mut actions = Vec::new();
    actions.extend(section(ui, "Teaching", true, |ui| {
        teaching::show(ui, model)
    }));
    if model.set.is_active() {
        actions.extend(section(ui, "Guides followed", true, |ui| {
            guide_set::show(ui, model)
        }));
    }
    actions.extend(section(ui, "Guide and versions", true, |ui| {
        versions::show(ui, model, gizmo_kind)
    }));
    actions.extend(section(ui, "Key points", false, |ui| {
        key_points::show(ui, model, &mut state.kp_draft)
    }));
    actions.extend(section(ui, "Plots (last 10 s)", true, |ui| {
        plots::show(ui, &model.plots)
    }));
    actions.extend(section(ui, "Gains", false, |ui| {
        gains::show(
            ui,
            &mut state.gains,
            model.can_control,
            model.controls_enabled(),
        )
    }));
    actions.extend(section(ui, "Session and timing", false, |ui| {
        stats::show(ui, model)
    }));
    ui.separator();
    footer::show(ui, &model.messages);
    actions
}

/// A collapsible section.
fn section(
    ui: &mut egui::Ui,
    title: &str,
    default_open: bool,
    add: impl FnOnce(&mut egui::Ui) -> Vec<Action>,
) -> Vec<Action> {
    let r = egui::CollapsingHeader::new(title)
        .default_open(default_open)
        .show(ui, add);
    controls::mark(ui, format!("section:{title}"), r.header_response);
    r.body_returned.unwrap_or_default()
}
