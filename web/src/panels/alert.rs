//! The alert banner at the top of the 3D view: a refused record or edit, a conflict and how
//! it was resolved, in large type where the user is looking; it goes after a while or with
//! its close button.

use super::controls::mark;
use crate::action::Action;
use crate::model::{Alert, AlertLevel};
use egui::Color32;

/// Draws `alert` across the top of `ui`; returns the dismissal.
pub fn show(ui: &mut egui::Ui, alert: &Alert) -> Vec<Action> {
    let mut actions = Vec::new();
    let (fill, stroke) = match alert.level {
        AlertLevel::Error => (
            Color32::from_rgb(255, 232, 228),
            Color32::from_rgb(200, 50, 40),
        ),
        AlertLevel::Info => (
            Color32::from_rgb(232, 242, 255),
            Color32::from_rgb(50, 100, 200),
        ),
    };
    egui::Frame::new()
        .fill(fill)
        .stroke(egui::Stroke::new(1.5, stroke))
        .inner_margin(8.0)
        .corner_radius(4.0)
        .show(ui, |ui| {
            ui.horizontal(|ui| {
                let r = ui.small_button("✕");
                if mark(ui, "alert:close", r).clicked() {
                    actions.push(Action::DismissAlert);
                }
                ui.add(
                    egui::Label::new(egui::RichText::new(&alert.text).size(15.0).color(stroke))
                        .wrap(),
                );
            });
        });
    actions
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::panels::testing::Harness;

    #[test]
    fn the_banner_shows_the_message_and_can_be_closed() {
        let a = Alert {
            level: AlertLevel::Error,
            text: "the tool is within 2 mm of the previous key point (too_close)".into(),
            since_s: 0.0,
        };
        let mut h = Harness::new();
        h.run(|ui| show(ui, &a));
        assert!(h.texts().contains(&a.text));
        assert_eq!(h.click("✕", |ui| show(ui, &a)), [Action::DismissAlert]);
    }
}
