//! The gains panel: an operator edits a copy of the gains (translation and rotation
//! stiffness and damping, the virtual mechanism's K_s and B_s, the soft guide's d_max) and
//! applies it; an observer sees the values as plain text (nothing looks editable).

use super::controls::mark;
use crate::action::Action;
use vguide_shared::protocol::Gains;

/// `draft` is the panel's copy, kept between frames; `editable` for an operator with the
/// controls on.
pub fn show(
    ui: &mut egui::Ui,
    draft: &mut Gains,
    can_control: bool,
    editable: bool,
) -> Vec<Action> {
    let mut actions = Vec::new();
    if !can_control {
        ui.small("observer: the session's gains are the operator's to change");
        rows(ui, draft, false);
        return actions;
    }
    rows(ui, draft, true);
    ui.horizontal(|ui| {
        let r = ui.add_enabled(editable, egui::Button::new("apply"));
        if mark(ui, "gains:apply", r).clicked() {
            actions.push(Action::ApplyGains(*draft));
        }
        if ui.button("paper defaults").clicked() {
            *draft = Gains::default();
        }
    });
    actions
}

fn row(ui: &mut egui::Ui, label: &str, v: &mut f64, speed: f64, editable: bool) {
    ui.horizontal(|ui| {
        ui.label(label);
        if editable {
            ui.add(egui::DragValue::new(v).speed(speed));
        } else {
            ui.label(format!("{v}"));
        }
    });
}

/// The value rows; translation and rotation gains are the same on each axis.
fn rows(ui: &mut egui::Ui, g: &mut Gains, editable: bool) {
    let (mut kt, mut kr, mut bt, mut br) =
        (g.stiffness[0], g.stiffness[3], g.damping[0], g.damping[3]);
    row(ui, "K translation N/m", &mut kt, 100.0, editable);
    row(ui, "K rotation N·m/rad", &mut kr, 50.0, editable);
    row(ui, "B translation N·s/m", &mut bt, 1.0, editable);
    row(ui, "B rotation N·m·s/rad", &mut br, 0.5, editable);
    row(ui, "K_s N/m", &mut g.vm_stiffness, 50.0, editable);
    row(ui, "B_s N·s/m", &mut g.vm_damping, 0.1, editable);
    let mut d_max_mm = g.d_max_m * 1e3;
    row(ui, "d_max mm", &mut d_max_mm, 0.1, editable);
    if editable {
        g.d_max_m = d_max_mm / 1e3;
        g.stiffness = [kt, kt, kt, kr, kr, kr];
        g.damping = [bt, bt, bt, br, br, br];
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::panels::testing::Harness;

    #[test]
    fn apply_sends_the_draft_and_defaults_reset_it() {
        let mut draft = Gains {
            vm_damping: 7.0,
            ..Default::default()
        };
        let mut h = Harness::new();
        h.run(|ui| show(ui, &mut draft, true, true));
        let a = h.click("apply", |ui| show(ui, &mut draft, true, true));
        assert_eq!(a, [Action::ApplyGains(draft)]);
        assert!(
            h.click("apply", |ui| show(ui, &mut draft, true, false))
                .is_empty()
        );
        assert!(
            h.click("paper defaults", |ui| show(ui, &mut draft, true, false))
                .is_empty()
        );
        assert_eq!(draft, Gains::default());
    }

    /// The new user's observer page: the gains fields looked editable.
    #[test]
    fn observers_see_the_gains_as_text_without_buttons() {
        let mut draft = Gains::default();
        let mut h = Harness::new();
        assert!(h.run(|ui| show(ui, &mut draft, false, false)).is_empty());
        let texts = h.texts();
        assert!(texts.iter().any(|t| t == "10000"), "{texts:?}");
        assert!(!texts.iter().any(|t| t == "apply" || t == "paper defaults"));
        assert!(texts.iter().any(|t| t.starts_with("observer")));
    }
}
