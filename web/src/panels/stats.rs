//! Session and timing: clock and tick, the control loop's tick time and lateness, missed
//! deadlines, faults, state frames and their latency; an external plant's bridge; the reset
//! button (a simulated arm only).

use crate::action::Action;
use crate::model::Model;

pub fn show(ui: &mut egui::Ui, model: &Model) -> Vec<Action> {
    let Some(st) = &model.state else {
        return Vec::new();
    };
    let mut actions = Vec::new();
    ui.label(format!("clock {:?}, tick {}", st.clock, st.tick));
    let s = &st.stats;
    ui.label(format!(
        "tick µs p50 {:.1} p99 {:.1} max {:.1}",
        s.tick_us.p50, s.tick_us.p99, s.tick_us.max
    ));
    ui.label(format!(
        "lateness µs p50 {:.0} p99 {:.0} max {:.0}",
        s.lateness_us.p50, s.lateness_us.p99, s.lateness_us.max
    ));
    ui.label(format!(
        "missed deadlines {} / {}",
        s.missed_deadlines, s.ticks
    ));
    ui.label(format!("faults {}", st.fault_count));
    ui.label(format!(
        "frames {} (latency {:.1} ms)",
        model.frames, model.frame_latency_ms
    ));
    if let Some(b) = &st.bridge {
        ui.label(format!(
            "external plant: {}{}",
            b.client.as_deref().unwrap_or("waiting for its driver"),
            if b.hold { ", HOLD (no state)" } else { "" }
        ));
        ui.label(format!(
            "bridge states {} · lost {} · late {} · rejected {} · malformed {}",
            b.accepted,
            b.lost,
            b.late,
            b.rejected,
            b.malformed + b.wrong_version
        ));
    } else {
        ui.horizontal(|ui| {
            if ui
                .add_enabled(model.can_control, egui::Button::new("reset arm"))
                .clicked()
            {
                actions.push(Action::ResetArm);
            }
        });
    }
    actions
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::fixtures;
    use crate::panels::testing::Harness;

    #[test]
    fn reset_arm_is_an_action() {
        let m = fixtures::operator();
        let mut h = Harness::new();
        h.run(|ui| show(ui, &m));
        assert!(h.texts().iter().any(|t| t == "clock Realtime, tick 1"));
        assert_eq!(h.click("reset arm", |ui| show(ui, &m)), [Action::ResetArm]);
    }

    #[test]
    fn an_external_plant_shows_its_bridge_and_no_reset() {
        let mut m = fixtures::operator();
        if let Some(st) = m.state.as_mut() {
            st.bridge = Some(vguide_shared::protocol::BridgeStatus {
                client: Some("127.0.0.1:5000".into()),
                hold: true,
                accepted: 42,
                ..Default::default()
            });
        }
        let mut h = Harness::new();
        h.run(|ui| show(ui, &m));
        let texts = h.texts();
        assert!(
            texts
                .iter()
                .any(|t| t == "external plant: 127.0.0.1:5000, HOLD (no state)"),
            "{texts:?}"
        );
        assert!(!texts.iter().any(|t| t == "reset arm"));
    }
}
