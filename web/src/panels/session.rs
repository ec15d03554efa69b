//! The session picker (without a session in the URL), and what the page says when its
//! session is gone (the server answers 404 for it: removed, or not restored after a restart):
//! the page says so and offers a new session on the same guide.

use super::controls::mark;
use crate::action::Action;
use crate::model::Model;
use vguide_shared::protocol::SessionInfo;

/// Shown length of a session id.
pub const SHORT_ID: usize = 8;

/// The first [`SHORT_ID`] characters of a session id.
pub fn short_id(id: &str) -> &str {
    id.get(..SHORT_ID).unwrap_or(id)
}

pub fn show(ui: &mut egui::Ui, sessions: &[SessionInfo]) -> Vec<Action> {
    let mut actions = Vec::new();
    ui.heading("Sessions");
    ui.label("Open a session with /?session=ID (add &token=… to control it).");
    for s in sessions {
        let label = format!("watch {} ({})", short_id(&s.id), s.mode.as_str());
        if ui.button(label).clicked() {
            actions.push(Action::WatchSession(s.id.clone()));
        }
    }
    let r = ui.button("new realtime session");
    if mark(ui, "new_session", r).clicked() {
        actions.push(Action::CreateSession {
            guide_id: None,
            scenario: None,
        });
    }
    actions
}

/// The label of the button that replaces a gone session.
pub fn new_session_label(model: &Model) -> String {
    let on = match (&model.guide, &model.scenario_name) {
        (Some(g), Some(s)) => format!(" on “{}” (guide {}, {s})", g.version.name, g.version.id),
        (Some(g), None) => format!(" on “{}” (guide {})", g.version.name, g.version.id),
        (None, Some(s)) => format!(" ({s})"),
        (None, None) => String::new(),
    };
    format!("new session{on}")
}

/// The notice over the 3D view when the session is gone.
pub fn gone(ui: &mut egui::Ui, model: &Model) -> Vec<Action> {
    let mut actions = Vec::new();
    let id = model.session_id.as_deref().unwrap_or("");
    ui.heading(
        egui::RichText::new("This session is gone").color(egui::Color32::from_rgb(190, 40, 40)),
    );
    ui.label(format!(
        "The server has no session {}: it was removed, or it could not be restored after a restart. \
         Its guide and versions are kept.",
        short_id(id)
    ));
    ui.add_space(6.0);
    ui.horizontal(|ui| {
        let r = ui.button(new_session_label(model));
        if mark(ui, "new_session", r).clicked() {
            actions.push(Action::CreateSession {
                guide_id: model.guide.as_ref().map(|g| g.version.id),
                scenario: model.scenario_name.clone(),
            });
        }
        let r = ui.button("choose another session");
        if mark(ui, "pick_session", r).clicked() {
            actions.push(Action::PickSession);
        }
    });
    actions
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::fixtures;
    use crate::panels::testing::Harness;
    use vguide_shared::protocol::{ClockKind, Mode};

    #[test]
    fn a_listed_session_can_be_watched_and_a_new_one_created() {
        let sessions = vec![SessionInfo {
            id: "0123456789abcdef".into(),
            clock: ClockKind::Realtime,
            mode: Mode::Guided,
            guide: None,
            tick: 5,
            scenario: None,
            instance: "http://127.0.0.1:8080".into(),
            ws_url: "ws://127.0.0.1:8080/api/v1/sessions/0123456789abcdef/ws".into(),
        }];
        let mut h = Harness::new();
        let ui = |ui: &mut egui::Ui| show(ui, &sessions);
        assert!(h.run(ui).is_empty());
        assert_eq!(
            h.click("watch 01234567 (guided)", ui),
            [Action::WatchSession("0123456789abcdef".into())]
        );
        assert_eq!(
            h.click("new realtime session", ui),
            [Action::CreateSession {
                guide_id: None,
                scenario: None
            }]
        );
    }

    #[test]
    fn a_gone_session_offers_a_new_one_on_the_same_guide() {
        let mut m = fixtures::operator();
        m.session_gone = true;
        m.scenario_name = Some("contour".into());
        let mut h = Harness::new();
        h.run(|ui| gone(ui, &m));
        let label = "new session on “g” (guide 1, contour)";
        assert!(h.texts().iter().any(|t| t == "This session is gone"));
        assert_eq!(
            h.click(label, |ui| gone(ui, &m)),
            [Action::CreateSession {
                guide_id: Some(1),
                scenario: Some("contour".into())
            }]
        );
        assert_eq!(
            h.click("choose another session", |ui| gone(ui, &m)),
            [Action::PickSession]
        );
    }
}
