//! Applying what the data source and the REST client deliver.

use super::AppState;
use crate::api::{ApiReply, Call, Failure};
use crate::source::SourceEvent;
use vguide_shared::protocol::ServerMessage;

impl AppState {
    pub(super) fn on_source_event(&mut self, ev: SourceEvent, now_s: f64, now_unix_ms: f64) {
        match ev {
            SourceEvent::Opened => {
                self.connections_opened += 1;
                self.model.connected = true;
                self.model.note("connected");
            }
            SourceEvent::Closed(why) => {
                if self.model.connected {
                    self.model
                        .note(format!("connection lost ({why}); reconnecting"));
                }
                self.model.connected = false;
            }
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
            }
        }
    }

    pub(super) fn on_reply(&mut self, reply: Result<ApiReply, Failure>, now_s: f64) {
        match reply {
            Ok(ApiReply::GuideEdited {
                from,
                origin,
                version,
            }) => {
                self.model.apply_edit(from, origin, version, now_s);
                self.fetch_versions();
            }
            Ok(ApiReply::Versions(list)) => self.model.versions = list,
            Ok(ApiReply::Scenario(s)) => self.model.scenario = Some(s),
            Ok(ApiReply::Sessions(list)) => self.model.sessions = list,
            Ok(ApiReply::SessionCreated(created)) => {
                self.model.session_id = Some(created.id);
                self.model.token = Some(created.operator_token);
                self.api.set_token(self.model.token.clone());
            }
            Ok(ApiReply::Done(_)) => {}
            Err(f) => {
                if matches!(f.call, Call::GuideEdit { .. }) {
                    // The server refused the edit: drop the preview.
                    self.model.preview = None;
                }
                self.model.note(f.to_string());
            }
        }
    }

    fn fetch_versions(&self) {
        if let Some(g) = &self.model.guide {
            self.api.versions(g.version.id);
        }
    }
}
