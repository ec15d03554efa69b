//! The top bar: connection, session and role, session time, and the mode buttons.

use super::session::short_id;
use crate::action::Action;
use crate::model::Model;
use egui::Color32;
use vguide_shared::protocol::{ClientMessage, Mode};

/// The modes, in the order of their buttons.
const MODES: [Mode; 4] = [
    Mode::Free,
    Mode::Guided,
    Mode::GuidedTranslation,
    Mode::Soft,
];

pub fn show(ui: &mut egui::Ui, model: &Model) -> Vec<Action> {
    let mut actions = Vec::new();
    ui.horizontal(|ui| {
        ui.strong("vguide");
        connection(ui, model);
        if let Some(id) = &model.session_id {
            ui.separator();
            ui.monospace(short_id(id));
            ui.label(if model.can_control {
                "operator"
            } else {
                "observer (read-only)"
            });
        }
        if let Some(st) = &model.state {
            ui.separator();
            ui.label(format!("t = {:.2} s", st.time_s));
            ui.separator();
            let mut mode = st.mode;
            ui.add_enabled_ui(model.can_control, |ui| {
                for m in MODES {
                    if ui.selectable_value(&mut mode, m, m.as_str()).clicked() {
                        actions.push(Action::Send(ClientMessage::Mode { mode: m }));
                    }
                }
            });
        }
    });
    actions
}

fn connection(ui: &mut egui::Ui, model: &Model) {
    let (dot, text) = if model.connected {
        (Color32::from_rgb(40, 180, 80), "connected")
    } else if model.session_id.is_some() {
        (Color32::from_rgb(220, 120, 30), "connecting…")
    } else {
        (Color32::GRAY, "no session")
    };
    ui.colored_label(dot, "●");
    ui.label(text);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::fixtures;
    use crate::panels::testing::Harness;

    #[test]
    fn mode_buttons_send_the_mode_for_operators_only() {
        let m = fixtures::operator();
        let mut h = Harness::new();
        h.run(|ui| show(ui, &m));
        assert!(h.texts().iter().any(|t| t == "operator"));
        assert_eq!(
            h.click("guided", |ui| show(ui, &m)),
            [Action::Send(ClientMessage::Mode { mode: Mode::Guided })]
        );
        let mut observer = fixtures::operator();
        observer.can_control = false;
        h.run(|ui| show(ui, &observer));
        assert!(h.click("guided", |ui| show(ui, &observer)).is_empty());
    }
}
