//! The teaching panel: the phase, the recording in progress and its buttons (record,
//! continuous sampling, finish, cancel, release), and the contour metrics.

use crate::action::Action;
use crate::model::Model;
use vguide_shared::protocol::{ClientMessage, GuideMetrics, RecordRequest};

/// Period of continuous sampling, s.
pub const SAMPLE_PERIOD_S: f64 = 0.02;

/// `continuous` is the panel's checkbox.
pub fn show(ui: &mut egui::Ui, model: &Model, continuous: &mut bool) -> Vec<Action> {
    let mut actions = Vec::new();
    ui.label(model.phase());
    let recording = model.recording();
    if let Some(r) = recording {
        ui.label(format!("{:?}: {} recorded", r.kind, r.points.len()));
    }
    if let Some(t) = model.programming_time_s() {
        ui.label(format!("programming time {t:.1} s"));
    }
    let mut send = |m| actions.push(Action::Send(m));
    ui.add_enabled_ui(model.can_control, |ui| {
        ui.horizontal(|ui| {
            if ui.button("● record").clicked() {
                send(ClientMessage::Record { request: None });
            }
            ui.checkbox(continuous, "continuous");
            if *continuous && ui.button("start sampling").clicked() {
                send(ClientMessage::Record {
                    request: Some(RecordRequest {
                        kind: None,
                        sample_period_s: Some(SAMPLE_PERIOD_S),
                    }),
                });
            }
        });
        ui.horizontal(|ui| {
            let recording = recording.is_some();
            if ui
                .add_enabled(recording, egui::Button::new("✔ finish"))
                .clicked()
            {
                send(ClientMessage::Finish { request: None });
            }
            if ui
                .add_enabled(recording, egui::Button::new("✖ cancel"))
                .clicked()
            {
                send(ClientMessage::Cancel);
            }
            if ui.button("release tool").clicked() {
                send(ClientMessage::Release);
            }
        });
    });
    if let Some(m) = model.state.as_ref().and_then(|s| s.metrics) {
        metrics(ui, &m);
    }
    actions
}

fn metrics(ui: &mut egui::Ui, m: &GuideMetrics) {
    ui.separator();
    ui.label(format!(
        "contour metrics: d_RMSE {:.2} mm, δ_RMSE {:.2}°, d_max {:.2} mm, {} key points",
        m.d_rmse_m * 1e3,
        m.delta_rmse_rad.to_degrees(),
        m.d_max_m * 1e3,
        m.key_points
    ));
    if let Some(t) = m.programming_time_s {
        ui.label(format!("programming time {t:.1} s"));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::fixtures;
    use crate::panels::testing::Harness;

    #[test]
    fn record_sends_a_record_and_finish_needs_a_recording() {
        let m = fixtures::operator();
        let mut continuous = false;
        let mut h = Harness::new();
        h.run(|ui| show(ui, &m, &mut continuous));
        assert_eq!(
            h.click("● record", |ui| show(ui, &m, &mut continuous)),
            [Action::Send(ClientMessage::Record { request: None })]
        );
        assert!(
            h.click("✔ finish", |ui| show(ui, &m, &mut continuous))
                .is_empty()
        );
        assert!(
            h.click("continuous", |ui| show(ui, &m, &mut continuous))
                .is_empty()
        );
        assert!(continuous);
        let a = h.click("start sampling", |ui| show(ui, &m, &mut continuous));
        let [Action::Send(ClientMessage::Record { request: Some(r) })] = a.as_slice() else {
            panic!("{a:?}");
        };
        assert_eq!(r.sample_period_s, Some(SAMPLE_PERIOD_S));
    }
}
