//! The session recording control in the top bar (MCAP, docs/recordings.md): `record session`
//! / `stop recording`
//! for the operator, `● REC t s` for everyone while it runs, and a link to the file of the
//! recording that ended last.

use super::controls::mark;
use crate::action::Action;
use crate::model::Model;

/// Width of the REC slot, points (`● REC 1234.5 s`), so what follows does not move.
const REC_W: f32 = 96.0;

pub fn show(ui: &mut egui::Ui, model: &Model) -> Vec<Action> {
    let mut actions = Vec::new();
    let Some(st) = &model.state else {
        return actions;
    };
    // The button first, so that it stays under the pointer from record to stop.
    match (&st.session_recording, model.can_control) {
        (Some(_), true) => {
            let b = ui.button("stop recording");
            if mark(ui, "session_record", b).clicked() {
                actions.push(Action::StopSessionRecording);
            }
        }
        (None, true) => {
            let b = ui
                .button("record session")
                .on_hover_text("record this session as an MCAP file (Foxglove opens it)");
            if mark(ui, "session_record", b).clicked() {
                actions.push(Action::StartSessionRecording);
            }
        }
        _ => {}
    }
    if let Some(r) = &st.session_recording {
        let secs = st.tick.saturating_sub(r.first_tick) as f64 / 1000.0;
        let text = egui::RichText::new(format!("● REC {secs:.1} s"))
            .color(egui::Color32::from_rgb(200, 40, 40));
        super::top_bar::fixed(ui, REC_W, egui::Label::new(text));
    }
    if let Some(id) = &model.last_session_recording {
        let r = ui.hyperlink_to(
            format!("recording {} (MCAP)", super::session::short_id(id)),
            format!("/api/v1/recordings/{id}"),
        );
        mark(ui, "session_recording_download", r);
    }
    actions
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::fixtures;
    use crate::panels::testing::Harness;

    #[test]
    fn record_and_stop_are_actions_and_the_file_is_linked() {
        let mut m = fixtures::operator();
        let mut h = Harness::new();
        h.run(|ui| show(ui, &m));
        assert_eq!(
            h.click("record session", |ui| show(ui, &m)),
            [Action::StartSessionRecording]
        );
        if let Some(st) = m.state.as_mut() {
            st.session_recording = Some(vguide_shared::protocol::ActiveRecording {
                id: "0123abcd-ef".into(),
                first_tick: 0,
                rate_hz: 100.0,
            });
        }
        h.run(|ui| show(ui, &m));
        assert!(
            h.texts().iter().any(|t| t == "● REC 0.0 s"),
            "{:?}",
            h.texts()
        );
        assert_eq!(
            h.click("stop recording", |ui| show(ui, &m)),
            [Action::StopSessionRecording]
        );
        m.last_session_recording = Some("0123abcd-ef".into());
        h.run(|ui| show(ui, &m));
        assert!(
            h.texts().iter().any(|t| t == "recording 0123abcd (MCAP)"),
            "{:?}",
            h.texts()
        );
    }

    #[test]
    fn observers_see_the_recording_but_no_buttons() {
        let mut m = fixtures::operator();
        m.can_control = false;
        let mut h = Harness::new();
        h.run(|ui| show(ui, &m));
        assert!(
            !h.texts().iter().any(|t| t == "record session"),
            "{:?}",
            h.texts()
        );
    }
}
