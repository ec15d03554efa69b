//! The session picker, shown without a session in the URL.

use crate::action::Action;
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
    if ui.button("new realtime session").clicked() {
        actions.push(Action::CreateSession);
    }
    actions
}

#[cfg(test)]
mod tests {
    use super::*;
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
        }];
        let mut h = Harness::new();
        let ui = |ui: &mut egui::Ui| show(ui, &sessions);
        assert!(h.run(ui).is_empty());
        assert_eq!(
            h.click("watch 01234567 (guided)", ui),
            [Action::WatchSession("0123456789abcdef".into())]
        );
        assert_eq!(h.click("new realtime session", ui), [Action::CreateSession]);
    }
}
