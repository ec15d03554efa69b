//! Applying what the data source and the REST client deliver.

use super::AppState;
use super::state::{Edit, SentEdit};
use crate::api::{ApiReply, Call, Failure};
use crate::history::EditOrigin;
use crate::model::{AlertLevel, Model};
use crate::panels::versions::change_label;
use crate::source::SourceEvent;
use vguide_shared::protocol::{GuideVersion, ServerMessage};

impl AppState {
    pub(super) fn on_source_event(&mut self, ev: SourceEvent, now_s: f64, now_unix_ms: f64) {
        match ev {
            SourceEvent::Opened => {
                self.connections_opened += 1;
                self.model.connected = true;
                self.model.server_unreachable = false;
                self.model.note(if self.model.replay.is_some() {
                    "recording loaded"
                } else {
                    "connected"
                });
            }
            SourceEvent::Closed(why) => {
                if self.model.connected {
                    self.model
                        .note(format!("connection lost ({why}); reconnecting"));
                    // Look the session up at once: it may be gone.
                    self.last_session_check_s = f64::NEG_INFINITY;
                }
                self.model.connected = false;
                // A drag in progress cannot continue.
                self.view3d.drag = crate::view3d::Drag::None;
            }
            SourceEvent::Rewound => self.model.plots = crate::model::Plots::default(),
            SourceEvent::Message(m) => {
                let hello = matches!(m, ServerMessage::Hello { .. });
                if self.model.apply(m, now_s, now_unix_ms) {
                    self.fetch_versions();
                }
                if hello
                    && self.model.scenario.is_none()
                    && let Some(name) = &self.model.scenario_name
                {
                    self.api.scenario(name);
                }
                if hello {
                    self.fetch_meshes();
                }
            }
        }
    }

    pub(super) fn on_reply(&mut self, reply: Result<ApiReply, Failure>, now_s: f64) {
        match reply {
            Ok(ApiReply::GuideEdited { from, version, .. }) => {
                self.sent_edits.retain(|e| e.base != from);
                self.model.apply_edit(version, now_s);
                self.fetch_versions();
            }
            Ok(ApiReply::LatestGuide(latest)) => self.resolve_stale(latest, now_s),
            Ok(ApiReply::Versions(list)) => self.model.versions = list,
            Ok(ApiReply::Scenario(s)) => self.model.scenario = Some(s),
            Ok(ApiReply::Sessions(list)) => self.model.sessions = list,
            Ok(ApiReply::SessionCreated(created)) => {
                // A new session (on the gone one's guide, or from the picker): start over
                // on it, and put it in the URL.
                let query = format!("?session={}&token={}", created.id, created.operator_token);
                self.source = None;
                self.model = Model {
                    session_id: Some(created.id),
                    token: Some(created.operator_token),
                    ..Default::default()
                };
                self.model.note("new session created");
                self.panels.kp_draft = None;
                self.api.set_token(self.model.token.clone());
                self.url_query = Some(query);
            }
            Ok(ApiReply::RobotMeshes { fetch, meshes }) => self.on_meshes(fetch, meshes),
            Ok(ApiReply::Done(Call::SessionCheck)) => self.model.server_unreachable = false,
            Ok(ApiReply::Done(_)) => {}
            Err(f) => self.on_failure(f, now_s),
        }
    }

    fn on_failure(&mut self, f: Failure, now_s: f64) {
        match f.call {
            Call::SessionCheck if f.status == 404 => {
                // The server is up and does not have the session: stop reconnecting, and say
                // so where the user looks (the notice over the 3D view).
                self.model.session_gone = true;
                self.model.connected = false;
                self.source = None;
                self.model
                    .note("the server has no such session (removed, or not restored)");
            }
            Call::SessionCheck => self.model.server_unreachable = f.status == 0,
            Call::RobotMeshes { fetch } => self.on_meshes_failed(fetch, &f, now_s),
            Call::GuideEdit { from, origin } => {
                self.model.preview = None;
                match origin {
                    EditOrigin::Undo | EditOrigin::Redo => {
                        self.model.history.failed();
                        let what = if origin == EditOrigin::Undo {
                            "undo"
                        } else {
                            "redo"
                        };
                        self.model.alert(
                            AlertLevel::Error,
                            format!("{what} refused ({}): {}", f.status, f.message),
                            now_s,
                        );
                    }
                    EditOrigin::User => {
                        let sent = self.sent_edits.iter().position(|e| e.base == from);
                        let sent = sent.map(|i| self.sent_edits.remove(i));
                        match sent {
                            Some(s) if f.status == 409 => {
                                // Someone else's version came first: look at it.
                                self.api.latest_guide(s.guide);
                                self.resolving = Some(s);
                            }
                            _ => {
                                self.panels.kp_draft = None;
                                self.model.alert(
                                    AlertLevel::Error,
                                    format!("edit refused ({}): {}", f.status, f.message),
                                    now_s,
                                );
                            }
                        }
                    }
                }
            }
            _ => self.model.note(f.to_string()),
        }
    }

    /// A user's edit was based on a stale version; `latest` is the guide now. The edit is
    /// re-applied on it unless the key point it edits changed (then the user is told).
    fn resolve_stale(&mut self, latest: GuideVersion, now_s: f64) {
        let Some(sent) = self.resolving.take() else {
            return;
        };
        let base = &sent.base_key_points;
        let same_len = latest.key_points.len() == base.len();
        let (conflict, what) = match &sent.edit {
            Edit::Move { index, .. } | Edit::Delete { index } => (
                !same_len || latest.key_points.get(*index) != base.get(*index),
                format!("key point {index}"),
            ),
            Edit::Insert { index, .. } => (!same_len, format!("the insertion at {index}")),
            Edit::Revert { version } => (false, format!("the revert to v{version}")),
        };
        let others = format!(
            "v{} had been replaced by v{} ({})",
            sent.base,
            latest.version,
            change_label(&latest.change)
        );
        let version = latest.version;
        self.model.set_guide(Some(latest), now_s);
        if conflict {
            self.panels.kp_draft = None;
            self.model.alert(
                AlertLevel::Error,
                format!(
                    "{others}, which changed {what}: your edit was not applied. The table shows v{version}; edit again if needed."
                ),
                now_s,
            );
        } else {
            if let (Some(d), Edit::Move { index, .. }) = (&mut self.panels.kp_draft, &sent.edit)
                && d.index == *index
            {
                d.base_version = version;
            }
            self.model.alert(
                AlertLevel::Info,
                format!("{others}: your edit of {what} was applied on top of it."),
                now_s,
            );
            self.send_edit(SentEdit {
                base: version,
                base_key_points: self
                    .model
                    .guide
                    .as_ref()
                    .map(|g| g.version.key_points.clone())
                    .unwrap_or_default(),
                ..sent
            });
        }
        self.fetch_versions();
    }

    pub(super) fn fetch_versions(&self) {
        if let Some(g) = &self.model.guide {
            self.api.versions(g.version.id);
        }
    }
}
