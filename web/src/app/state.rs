//! [`AppState`]: everything the app holds but the eframe glue, host-testable.

use crate::api::ApiClient;
use crate::model::Model;
use crate::panels::PanelState;
use crate::source::DataSource;
use crate::status::Status;
use crate::timing::FrameTiming;
use crate::view3d::View3d;

pub struct AppState {
    pub model: Model,
    pub panels: PanelState,
    pub view3d: View3d,
    pub(super) api: ApiClient,
    /// The session's data, once a session is known.
    pub(super) source: Option<Box<dyn DataSource>>,
    /// Connections the source opened (a reconnect counts).
    pub connections_opened: u32,
    /// Guide edits sent.
    pub edits_sent: u32,
    /// Unix time at which the shown guide version last changed, ms.
    pub guide_changed_unix_ms: f64,
    shown_version: Option<u32>,
}

impl AppState {
    /// Starts with `model` (the session and token of the URL, if any); without a session,
    /// asks for the server's sessions.
    pub fn new(model: Model, api: ApiClient) -> Self {
        let state = Self {
            model,
            panels: PanelState::default(),
            view3d: View3d::default(),
            api,
            source: None,
            connections_opened: 0,
            edits_sent: 0,
            guide_changed_unix_ms: 0.0,
            shown_version: None,
        };
        if state.model.session_id.is_none() {
            state.api.list_sessions();
        }
        state
    }

    /// The session (and operator token) to open a source for, while there is none.
    pub fn wants_source(&self) -> Option<(&str, Option<&str>)> {
        match (&self.source, &self.model.session_id) {
            (None, Some(id)) => Some((id, self.model.token.as_deref())),
            _ => None,
        }
    }

    pub fn set_source(&mut self, source: Box<dyn DataSource>) {
        self.source = Some(source);
    }

    /// Takes in what the source and the REST client delivered since the last frame.
    /// `now_s` is the viewer's clock, `now_unix_ms` the wall clock.
    pub fn update(&mut self, now_s: f64, now_unix_ms: f64) {
        let events = self
            .source
            .as_mut()
            .map(|s| s.poll(now_s))
            .unwrap_or_default();
        for ev in events {
            self.on_source_event(ev, now_s, now_unix_ms);
        }
        for reply in self.api.poll() {
            self.on_reply(reply, now_s);
        }
        if self.model.guide_version() != self.shown_version {
            self.shown_version = self.model.guide_version();
            self.guide_changed_unix_ms = now_unix_ms;
        }
    }

    /// `vguideStatus` for this frame.
    pub fn status(&self, timing: &FrameTiming, frame_cost_ms: f64) -> Status {
        let m = &self.model;
        Status {
            connected: m.connected,
            connections_opened: self.connections_opened,
            frames: m.frames,
            guide_version: m.guide_version(),
            session: m.session_id.clone(),
            key_points_px: self.view3d.key_points_px.clone(),
            tool_px: self.view3d.tool_px,
            selected: m.selected,
            first_frame_ms: timing.first_frame_ms,
            can_control: m.can_control,
            guide_changed_unix_ms: self.guide_changed_unix_ms,
            event_arrived_unix_ms: self
                .source
                .as_ref()
                .map_or(0.0, |s| s.event_arrived_unix_ms()),
            drag: self.view3d.drag.name(),
            render_frames: timing.render_frames,
            frame_interval_ms: timing.frame_interval_ms,
            cpu_ms: timing.cpu_ms,
            frame_cost_ms,
            pace_ms: timing.pace_ms,
            triangles: self.view3d.triangles,
            edits_sent: self.edits_sent,
        }
    }
}
