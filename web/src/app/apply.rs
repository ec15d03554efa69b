//! Applying the user's actions (returned by the panels and the 3D view after drawing).

use super::AppState;
use crate::action::Action;
use crate::history::EditOrigin;
use vguide_shared::protocol::{
    ClientMessage, ClockKind, CreateSession, InsertKeyPoint, ResetRequest,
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
            Action::CreateSession => self.api.create_session(&CreateSession {
                clock: Some(ClockKind::Realtime),
                ..Default::default()
            }),
            Action::Send(msg) => self.send(&msg),
            Action::Select(i) => self.model.selected = i,
            Action::PreviewKeyPoint { index, key_point } => {
                self.model.preview_key_point(index, key_point);
            }
            Action::MoveKeyPoint { index, key_point } => {
                if let Some((guide, base)) = self.edit_base() {
                    self.api.move_key_point(guide, index, base, &key_point);
                }
            }
            Action::InsertKeyPoint { index, key_point } => {
                if let Some((guide, base)) = self.edit_base() {
                    let req = InsertKeyPoint { index, key_point };
                    self.api.insert_key_point(guide, base, &req);
                }
            }
            Action::DeleteKeyPoint { index } => {
                if let Some((guide, base)) = self.edit_base() {
                    self.api.delete_key_point(guide, index, base);
                }
                self.model.selected = None;
            }
            Action::RevertTo { version } => self.revert(version, EditOrigin::User),
            Action::Undo => {
                if let Some(v) = self.model.history.take_undo() {
                    self.revert(v, EditOrigin::Undo);
                }
            }
            Action::Redo => {
                if let Some(v) = self.model.history.take_redo() {
                    self.revert(v, EditOrigin::Redo);
                }
            }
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
        }
    }

    /// Sends a message to the session (dropped without a source).
    fn send(&mut self, msg: &ClientMessage) {
        if let Some(s) = &mut self.source {
            s.send(msg);
        }
    }

    /// Guide id and version an edit is based on (the shown version), counting the edit.
    fn edit_base(&mut self) -> Option<(i64, u32)> {
        let g = self.model.guide.as_ref()?;
        self.edits_sent += 1;
        Some((g.version.id, g.version.version))
    }

    fn revert(&mut self, version: u32, origin: EditOrigin) {
        if let Some((guide, base)) = self.edit_base() {
            self.api.revert(guide, base, version, origin);
        }
    }
}
