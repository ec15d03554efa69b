//! Applying the user's actions (returned by the panels and the 3D view after drawing).

use super::AppState;
use super::state::{Edit, SentEdit};
use crate::action::Action;
use crate::history::EditOrigin;
use vguide_shared::protocol::{
    ClientMessage, ClockKind, CreateSession, InsertKeyPoint, ResetRequest, StartSessionRecording,
};

impl AppState {
    pub fn apply_all(&mut self, actions: Vec<Action>) {
        for a in actions {
            self.apply(a);
        }
    }

    pub fn apply(&mut self, action: Action) {
        match action {
            Action::WatchSession(id) => self.model.session_id = Some(id),
            Action::CreateSession { guide_id, scenario } => {
                self.api.create_session(&CreateSession {
                    clock: Some(ClockKind::Realtime),
                    guide_id,
                    scenario,
                    ..Default::default()
                });
            }
            Action::PickSession => self.leave_session(),
            Action::DismissAlert => self.model.alert = None,
            Action::Send(msg) => self.send(&msg),
            Action::Select(i) => self.model.selected = i,
            Action::PreviewKeyPoint { index, key_point } => {
                self.model.preview_key_point(index, key_point);
            }
            Action::MoveKeyPoint { index, key_point } => {
                self.edit(Edit::Move { index, key_point });
            }
            Action::InsertKeyPoint { index, key_point } => {
                self.edit(Edit::Insert { index, key_point });
            }
            Action::DeleteKeyPoint { index } => {
                self.edit(Edit::Delete { index });
                self.model.selected = None;
            }
            Action::RevertTo { version } => self.edit(Edit::Revert { version }),
            Action::Undo => self.undo_redo(EditOrigin::Undo),
            Action::Redo => self.undo_redo(EditOrigin::Redo),
            Action::SetGizmoKind(k) => self.view3d.gizmo_kind = k,
            Action::ApplyGains(gains) => {
                if let Some(id) = &self.model.session_id {
                    self.api.set_gains(id, &gains);
                }
            }
            Action::ResetArm => {
                if let Some(id) = &self.model.session_id {
                    self.api.reset(id, &ResetRequest::default());
                }
            }
            Action::StartSessionRecording => {
                if let Some(id) = &self.model.session_id {
                    self.api
                        .start_session_recording(id, &StartSessionRecording::default());
                }
            }
            Action::EditMember { id } => {
                if self.model.edit_member(id) {
                    self.fetch_versions();
                }
            }
            Action::Replay(c) => {
                if let Some(s) = &mut self.source {
                    s.control(c);
                }
            }
            Action::StopSessionRecording => {
                if let Some(id) = &self.model.session_id {
                    self.api.stop_session_recording(id);
                }
            }
        }
    }

    /// Sends a message to the session (dropped without a source).
    fn send(&mut self, msg: &ClientMessage) {
        if let Some(s) = &mut self.source {
            s.send(msg);
        }
    }

    /// Sends a user's edit based on the shown version, remembering it until it is answered.
    pub(super) fn edit(&mut self, edit: Edit) {
        let Some(g) = &self.model.guide else { return };
        let sent = SentEdit {
            guide: g.version.id,
            base: g.version.version,
            edit,
            base_key_points: g.version.key_points.clone(),
        };
        self.send_edit(sent);
    }

    pub(super) fn send_edit(&mut self, sent: SentEdit) {
        let (guide, base) = (sent.guide, sent.base);
        self.edits_sent += 1;
        match &sent.edit {
            Edit::Move { index, key_point } => {
                self.api.move_key_point(guide, *index, base, key_point);
            }
            Edit::Insert { index, key_point } => {
                let req = InsertKeyPoint {
                    index: *index,
                    key_point: *key_point,
                };
                self.api.insert_key_point(guide, base, &req);
            }
            Edit::Delete { index } => self.api.delete_key_point(guide, *index, base),
            Edit::Revert { version } => {
                self.api.revert(guide, base, *version, EditOrigin::User);
            }
        }
        self.sent_edits.retain(|e| e.base != base);
        self.sent_edits.push(sent);
    }

    /// Undo or redo: a revert to the top of its stack, which keeps it until the answer.
    fn undo_redo(&mut self, origin: EditOrigin) {
        let Some(g) = &self.model.guide else { return };
        let (guide, base) = (g.version.id, g.version.version);
        if self.model.history.busy() {
            return;
        }
        if let Some(target) = self.model.history.begin(origin, base) {
            self.edits_sent += 1;
            self.api.revert(guide, base, target, origin);
        }
    }

    /// Back to the session picker.
    fn leave_session(&mut self) {
        self.source = None;
        self.model = crate::model::Model::default();
        self.panels.kp_draft = None;
        self.url_query = Some(String::new());
        self.api.set_token(None);
        self.api.list_sessions();
    }
}
