//! The top bar: the mode buttons first (they never move), then the connection, the session
//! time, the session and the role, each in a slot of fixed width; for an external plant, its
//! link (docs/bridge.md); last, the session recording (`recording.rs`).

use super::controls::mark;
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

/// Width of the connection slot, points.
const CONNECTION_W: f32 = 118.0;
/// Width of the time slot, points (`t = 12345.67 s`).
const TIME_W: f32 = 104.0;
/// Width of an external plant's link slot, points (`external arm: waiting for its driver`).
const BRIDGE_W: f32 = 236.0;

pub fn show(ui: &mut egui::Ui, model: &Model) -> Vec<Action> {
    let mut actions = Vec::new();
    ui.horizontal(|ui| {
        ui.strong("vguide");
        ui.separator();
        let mode = model.state.as_ref().map(|s| s.mode);
        ui.add_enabled_ui(model.controls_enabled() && mode.is_some(), |ui| {
            for m in MODES {
                let r = ui.selectable_label(mode == Some(m), m.as_str());
                if mark(ui, format!("mode:{}", m.as_str()), r).clicked() && mode != Some(m) {
                    actions.push(Action::Send(ClientMessage::Mode { mode: m }));
                }
            }
        });
        ui.separator();
        connection(ui, model);
        ui.separator();
        let time = model
            .state
            .as_ref()
            .map_or("t = —".into(), |st| format!("t = {:.2} s", st.time_s));
        fixed(ui, TIME_W, egui::Label::new(time));
        if let Some(id) = &model.session_id {
            ui.separator();
            ui.monospace(short_id(id));
            ui.label(if model.replay.is_some() {
                "replay (read-only)"
            } else if model.can_control {
                "operator"
            } else {
                "observer (read-only)"
            });
        }
        if let Some(b) = model.state.as_ref().and_then(|s| s.bridge.as_ref()) {
            ui.separator();
            let (colour, text) = if b.hold {
                (
                    Color32::from_rgb(220, 120, 30),
                    "external arm: HOLD (no state)",
                )
            } else if b.client.is_none() {
                (Color32::GRAY, "external arm: waiting for its driver")
            } else {
                (Color32::from_rgb(40, 140, 200), "external arm")
            };
            // A slot of fixed width: the recording control after it does not move.
            fixed(
                ui,
                BRIDGE_W,
                egui::Label::new(egui::RichText::new(text).color(colour)),
            );
        }
        // A replay's state says the session was being recorded: that was then, not now.
        if model.session_id.is_some() && model.replay.is_none() {
            ui.separator();
            actions.extend(super::recording::show(ui, model));
        }
    });
    actions
}

/// A widget in a slot of fixed width (left-aligned), so that what follows does not move.
pub(super) fn fixed(ui: &mut egui::Ui, width: f32, widget: impl egui::Widget) {
    let h = ui.spacing().interact_size.y;
    ui.allocate_ui_with_layout(
        egui::vec2(width, h),
        egui::Layout::left_to_right(egui::Align::Center),
        |ui| {
            ui.set_min_width(width);
            ui.add(widget);
        },
    );
}

fn connection(ui: &mut egui::Ui, model: &Model) {
    let (dot, text) = if let Some(r) = &model.replay {
        let text = match (&r.error, r.loaded) {
            (Some(_), _) => "replay failed",
            (None, true) => "replay",
            (None, false) => "loading recording…",
        };
        (Color32::from_rgb(120, 120, 220), text)
    } else if model.session_gone {
        (Color32::from_rgb(200, 40, 40), "session gone")
    } else if model.connected {
        (Color32::from_rgb(40, 180, 80), "connected")
    } else if model.session_id.is_some() {
        (Color32::from_rgb(220, 120, 30), "connecting…")
    } else {
        (Color32::GRAY, "no session")
    };
    let text = egui::RichText::new(format!("● {text}"));
    fixed(ui, CONNECTION_W, egui::Label::new(text.color(dot)));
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

    #[test]
    fn an_external_arm_shows_its_link() {
        let mut m = fixtures::operator();
        let mut h = Harness::new();
        h.run(|ui| show(ui, &m));
        assert!(!h.texts().iter().any(|t| t.starts_with("external arm")));
        if let Some(st) = m.state.as_mut() {
            st.bridge = Some(vguide_shared::protocol::BridgeStatus {
                client: Some("127.0.0.1:5000".into()),
                ..Default::default()
            });
        }
        h.run(|ui| show(ui, &m));
        assert!(h.texts().iter().any(|t| t == "external arm"));
        if let Some(b) = m.state.as_mut().and_then(|s| s.bridge.as_mut()) {
            b.hold = true;
        }
        h.run(|ui| show(ui, &m));
        assert!(
            h.texts()
                .iter()
                .any(|t| t == "external arm: HOLD (no state)")
        );
    }

    /// The new user: the mode tabs shifted when the time gained a digit.
    #[test]
    fn the_mode_buttons_do_not_move_when_the_time_or_the_connection_changes() {
        let mut m = fixtures::operator();
        let mut h = Harness::new();
        h.run(|ui| show(ui, &m));
        let before = crate::panels::controls::take(h.ctx());
        m.state.as_mut().unwrap().time_s = 12345.67;
        m.connected = false;
        h.run(|ui| show(ui, &m));
        let after = crate::panels::controls::take(h.ctx());
        assert_eq!(before, after);
        assert!(after.0.contains_key("mode:guided_translation"));
        // Disconnected: the modes are off.
        assert!(h.click("soft", |ui| show(ui, &m)).is_empty());
    }
}
