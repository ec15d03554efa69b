//! The gains panel: edits a copy of the gains (translation and rotation stiffness and
//! damping, the virtual mechanism's K_s and B_s, the soft guide's d_max) and applies it.

use crate::action::Action;
use vguide_shared::protocol::Gains;

/// `draft` is the panel's copy, kept between frames.
pub fn show(ui: &mut egui::Ui, draft: &mut Gains, can_control: bool) -> Vec<Action> {
    let mut actions = Vec::new();
    edit(ui, draft);
    ui.horizontal(|ui| {
        if ui
            .add_enabled(can_control, egui::Button::new("apply"))
            .clicked()
        {
            actions.push(Action::ApplyGains(*draft));
        }
        if ui.button("paper defaults").clicked() {
            *draft = Gains::default();
        }
    });
    actions
}

fn row(ui: &mut egui::Ui, label: &str, v: &mut f64, speed: f64) {
    ui.horizontal(|ui| {
        ui.label(label);
        ui.add(egui::DragValue::new(v).speed(speed));
    });
}

/// The value rows; translation and rotation gains are the same on each axis.
fn edit(ui: &mut egui::Ui, g: &mut Gains) {
    let (mut kt, mut kr, mut bt, mut br) =
        (g.stiffness[0], g.stiffness[3], g.damping[0], g.damping[3]);
    row(ui, "K translation N/m", &mut kt, 100.0);
    row(ui, "K rotation N·m/rad", &mut kr, 50.0);
    row(ui, "B translation N·s/m", &mut bt, 1.0);
    row(ui, "B rotation N·m·s/rad", &mut br, 0.5);
    row(ui, "K_s N/m", &mut g.vm_stiffness, 50.0);
    row(ui, "B_s N·s/m", &mut g.vm_damping, 0.1);
    let mut d_max_mm = g.d_max_m * 1e3;
    row(ui, "d_max mm", &mut d_max_mm, 0.1);
    g.d_max_m = d_max_mm / 1e3;
    g.stiffness = [kt, kt, kt, kr, kr, kr];
    g.damping = [bt, bt, bt, br, br, br];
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
        h.run(|ui| show(ui, &mut draft, true));
        let a = h.click("apply", |ui| show(ui, &mut draft, true));
        assert_eq!(a, [Action::ApplyGains(draft)]);
        assert!(
            h.click("apply", |ui| show(ui, &mut draft, false))
                .is_empty()
        );
        assert!(
            h.click("paper defaults", |ui| show(ui, &mut draft, false))
                .is_empty()
        );
        assert_eq!(draft, Gains::default());
    }
}
