//! [`AppState`]: everything the app holds but the eframe glue, host-testable.

use crate::api::ApiClient;
use crate::model::Model;
use crate::panels::PanelState;
use crate::panels::controls::Controls;
use crate::source::DataSource;
use crate::status::Status;
use crate::timing::FrameTiming;
use crate::view3d::View3d;
use crate::view3d::rotate_handle::AXIS_NAMES;
use vguide_shared::KeyPoint;
use vguide_shared::protocol::ClusterDecision;

/// While disconnected, the session is looked up this often, s.
pub const SESSION_CHECK_S: f64 = 2.0;

/// A user's guide edit (sent with the version it is based on).
#[derive(Clone, Debug, PartialEq)]
pub enum Edit {
    Move { index: usize, key_point: KeyPoint },
    Insert { index: usize, key_point: KeyPoint },
    Delete { index: usize },
    Revert { version: u32 },
}

/// An edit sent and not answered yet: if the server says its base is stale (409), the
/// latest version is fetched and the edit re-applied on it, unless the key point it edits
/// changed meanwhile (then the user is told what changed).
#[derive(Clone, Debug, PartialEq)]
pub struct SentEdit {
    pub guide: i64,
    pub base: u32,
    pub edit: Edit,
    /// The key points of the base version.
    pub base_key_points: Vec<KeyPoint>,
}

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
    /// User edits in flight.
    pub(super) sent_edits: Vec<SentEdit>,
    /// A stale edit waiting for the latest version.
    pub(super) resolving: Option<SentEdit>,
    /// The last request for the robot's meshes (`meshes.rs`).
    pub(super) meshes_fetch: Option<super::meshes::MeshFetch>,
    /// Mesh requests sent (numbers them).
    pub(super) meshes_fetches: u32,
    /// `?meshes=off`: draw robots by their description's shapes only (slow machines, tests).
    pub meshes_enabled: bool,
    /// When the session was last looked up while disconnected (viewer clock, s).
    pub(super) last_session_check_s: f64,
    /// The page's URL query to show (`?session=…&token=…`), set when the session changes.
    pub url_query: Option<String>,
    /// The controls drawn in the last frame.
    pub controls: Controls,
    /// The 3D view's rectangle, points.
    pub view_rect: [f32; 4],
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
            sent_edits: Vec::new(),
            resolving: None,
            meshes_fetch: None,
            meshes_fetches: 0,
            meshes_enabled: true,
            last_session_check_s: f64::NEG_INFINITY,
            url_query: None,
            controls: Controls::default(),
            view_rect: [0.0; 4],
        };
        if state.model.session_id.is_none() {
            state.api.list_sessions();
        }
        state
    }

    /// The session (and operator token) to open a source for, while there is none.
    pub fn wants_source(&self) -> Option<(&str, Option<&str>)> {
        match (&self.source, &self.model.session_id) {
            (None, Some(id)) if !self.model.session_gone => Some((id, self.model.token.as_deref())),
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
        self.model.replay = self.source.as_ref().and_then(|s| s.timeline());
        for reply in self.api.poll() {
            self.on_reply(reply, now_s);
        }
        self.check_session(now_s);
        if self.model.guide_version() != self.shown_version {
            self.shown_version = self.model.guide_version();
            self.guide_changed_unix_ms = now_unix_ms;
        }
    }

    /// While disconnected, asks the server whether the session still exists.
    fn check_session(&mut self, now_s: f64) {
        let down = self.source.is_some() && !self.model.connected && !self.model.session_gone;
        if let (true, Some(id)) = (down, &self.model.session_id)
            && now_s - self.last_session_check_s >= SESSION_CHECK_S
        {
            self.last_session_check_s = now_s;
            self.api.check_session(id);
        }
    }

    /// The record key (space): records as the button would, when it is enabled.
    pub fn record_key(&mut self) {
        use vguide_shared::protocol::{ClientMessage, Mode};
        let m = &self.model;
        let sampling = m.recording().is_some_and(|r| r.sampling);
        let mode = m.state.as_ref().map(|s| s.mode);
        if m.controls_enabled() && !sampling && mode.is_some_and(|md| md != Mode::Guided) {
            self.apply(crate::action::Action::Send(ClientMessage::Record {
                request: None,
            }));
        }
    }

    /// `vguideStatus` for this frame.
    pub fn status(&self, timing: &FrameTiming, frame_cost_ms: f64) -> Status {
        let m = &self.model;
        let v = &self.view3d;
        let st = m.state.as_ref();
        let readout = m.readout();
        Status {
            connected: m.connected,
            connections_opened: self.connections_opened,
            frames: m.frames,
            guide_version: m.guide_version(),
            session: m.session_id.clone(),
            key_points_px: v.key_points_px.clone(),
            tool_px: v.tool_px,
            robot_px: v.robot_px.clone(),
            selected: m.selected,
            first_frame_ms: timing.first_frame_ms,
            can_control: m.can_control,
            guide_changed_unix_ms: self.guide_changed_unix_ms,
            event_arrived_unix_ms: self
                .source
                .as_ref()
                .map_or(0.0, |s| s.event_arrived_unix_ms()),
            drag: v.drag.name(),
            render_frames: timing.render_frames,
            frame_interval_ms: timing.frame_interval_ms,
            cpu_ms: timing.cpu_ms,
            frame_cost_ms,
            pace_ms: timing.pace_ms,
            triangles: v.triangles,
            edits_sent: self.edits_sent,
            controls_enabled: m.controls_enabled(),
            session_gone: m.session_gone,
            alert: m.alert.as_ref().map(|a| a.text.clone()),
            camera_deg: [
                v.camera.yaw_rad.to_degrees(),
                v.camera.pitch_rad.to_degrees(),
            ],
            view_rect: self.view_rect,
            tcp_mm: st.map(|s| s.tool.position.map(|x| x * 1e3)),
            tool_q: st.map(|s| s.tool.orientation),
            hand: st.is_some_and(|s| s.operator.hand_pose.is_some()),
            hand_constraint: v.hand_constraint().map(|c| c.name()),
            rotating: v.rotating().map(|(i, a)| (AXIS_NAMES[i], a.to_degrees())),
            reference_distance_mm: readout.map(|r| r.distance_m * 1e3),
            reference_dz_mm: readout.map(|r| r.dz_m * 1e3),
            tilt_deg: readout.map(|r| r.tilt_rad.to_degrees()),
            rule_error_deg: readout.map(|r| r.rule_error_rad.to_degrees()),
            rule_q: readout.map(|r| vguide_shared::quat::to_wxyz(&r.rule_q)),
            reference_px: v.reference_px.clone(),
            rings_px: v
                .rings
                .as_ref()
                .map(|r| r.rings.iter().map(|g| g.grab_px).collect())
                .unwrap_or_default(),
            rings_center_px: v.rings.as_ref().map(|r| r.center_px),
            sampling: m.recording().is_some_and(|r| r.sampling),
            recorded: m.recording().map_or(0, |r| r.points.len()),
            recording_line: m.recording_line(),
            labels_drawn: v.labels_drawn,
            robot_mesh_triangles: m.robot_meshes.as_ref().map(|r| r.triangles()),
            undo_target: m.history.undo_target(),
            controls: self
                .controls
                .0
                .iter()
                .map(|(k, r)| (k.clone(), [r.min.x, r.min.y, r.width(), r.height()]))
                .collect(),
            tick: st.map(|s| s.tick),
            replay: m.replay.clone(),
            set_ids: m
                .set
                .members
                .iter()
                .map(|g| g.view.version.id as f64)
                .collect(),
            set_weights: m
                .set
                .members
                .iter()
                .map(|g| g.weights.back().map_or(0.0, |w| w[1]))
                .collect(),
            set_followed: st.and_then(|s| s.blend.as_ref()).map(|b| b.followed),
            edited_guide: m.guide.as_ref().map(|g| g.version.id),
            set_vm_px: v.set_vm_px.clone(),
            set_end_px: v.set_end_px.clone(),
            library: m.set.library,
            cluster_decision: m.set.last_cluster.as_ref().map(|(_, c)| match c.decision {
                ClusterDecision::Merged => "merged",
                ClusterDecision::NewGuide => "new_guide",
            }),
            cluster_guide: m.set.last_cluster.as_ref().map(|(g, _)| g.id),
            cluster_version: m.set.last_cluster.as_ref().map(|(g, _)| g.version),
            cluster_reason: m.set.last_cluster.as_ref().map(|(_, c)| c.reason.clone()),
        }
    }
}
