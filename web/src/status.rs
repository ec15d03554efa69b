//! `window.vguideStatus`: a read-only snapshot of the viewer for browser tests
//! (`tests/tests/browser.rs` reads it), rebuilt every frame in `App::logic`.

/// A value of one status field.
#[derive(Clone, Debug, PartialEq)]
pub enum StatusValue {
    Null,
    Bool(bool),
    Number(f64),
    Text(String),
    /// A screen position, CSS px: `[x, y]`.
    Point(f32, f32),
    /// Screen positions, CSS px: `[[x, y], …]`.
    Points(Vec<(f32, f32)>),
    /// Numbers: `[a, b, …]`.
    Numbers(Vec<f64>),
    /// Named rectangles, CSS px: `{ name: [x, y, w, h], … }`.
    Rects(Vec<(String, [f32; 4])>),
}

impl From<bool> for StatusValue {
    fn from(v: bool) -> Self {
        Self::Bool(v)
    }
}

impl From<f64> for StatusValue {
    fn from(v: f64) -> Self {
        Self::Number(v)
    }
}

impl<T: Into<StatusValue>> From<Option<T>> for StatusValue {
    fn from(v: Option<T>) -> Self {
        v.map_or(Self::Null, Into::into)
    }
}

impl From<String> for StatusValue {
    fn from(v: String) -> Self {
        Self::Text(v)
    }
}

impl From<&'static str> for StatusValue {
    fn from(v: &'static str) -> Self {
        Self::Text(v.into())
    }
}

impl<const N: usize> From<[f64; N]> for StatusValue {
    fn from(v: [f64; N]) -> Self {
        Self::Numbers(v.to_vec())
    }
}

/// Everything `vguideStatus` shows.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Status {
    pub connected: bool,
    /// WebSocket connections opened so far (a reconnect counts).
    pub connections_opened: u32,
    /// State frames received.
    pub frames: u64,
    pub guide_version: Option<u32>,
    pub session: Option<String>,
    /// Screen positions of the shown key points (`(-1, -1)` behind the camera) and the tool.
    pub key_points_px: Vec<(f32, f32)>,
    pub tool_px: Option<(f32, f32)>,
    /// The robot's base, link origins and tool on screen, CSS px.
    pub robot_px: Vec<(f32, f32)>,
    pub selected: Option<usize>,
    /// `performance.now()` when the first state frame was drawn, ms.
    pub first_frame_ms: Option<f64>,
    pub can_control: bool,
    /// Unix time at which the shown guide version last changed, ms.
    pub guide_changed_unix_ms: f64,
    /// Unix time at which the last event (not a state frame) reached the page, ms.
    pub event_arrived_unix_ms: f64,
    /// `none`, `orbit`, `pan`, `hand` or `gizmo`.
    pub drag: &'static str,
    pub render_frames: u64,
    pub frame_interval_ms: f64,
    /// Smoothed CPU time of `logic` + `ui`, ms.
    pub cpu_ms: f64,
    /// Smoothed main-thread time per frame, ms (`pacing::MainThreadProbe`).
    pub frame_cost_ms: f64,
    /// The pause requested before the next routine frame, ms.
    pub pace_ms: f64,
    pub triangles: usize,
    /// Guide edits sent over REST.
    pub edits_sent: u32,
    /// The controls that change the session work (operator, connected, session exists).
    pub controls_enabled: bool,
    /// The server said the session does not exist.
    pub session_gone: bool,
    /// The alert banner's text.
    pub alert: Option<String>,
    /// Camera yaw and pitch, degrees.
    pub camera_deg: [f64; 2],
    /// The 3D view, CSS px: `[x, y, w, h]`.
    pub view_rect: [f32; 4],
    /// TCP position, mm, and orientation `[w, x, y, z]` (what the readout shows).
    pub tcp_mm: Option<[f64; 3]>,
    pub tool_q: Option<[f64; 4]>,
    /// A hand holds the tool (the server's state).
    pub hand: bool,
    /// The constraint of the tool drag in progress (`view plane`, `vertical`, `horizontal`).
    pub hand_constraint: Option<&'static str>,
    /// The ring being dragged and the angle turned so far, degrees.
    pub rotating: Option<(&'static str, f64)>,
    /// The TCP against the scenario's reference: distance, height, tilt, orientation error,
    /// and the reference's ideal orientation there.
    pub reference_distance_mm: Option<f64>,
    pub reference_dz_mm: Option<f64>,
    pub tilt_deg: Option<f64>,
    pub rule_error_deg: Option<f64>,
    pub rule_q: Option<[f64; 4]>,
    /// The reference path on screen (every 5 mm), CSS px.
    pub reference_px: Vec<(f32, f32)>,
    /// Grab points of the rotation rings (tool x, y, z) and their centre, CSS px.
    pub rings_px: Vec<(f32, f32)>,
    pub rings_center_px: Option<(f32, f32)>,
    /// Continuous sampling runs; points in the recording; the recording in words.
    pub sampling: bool,
    pub recorded: usize,
    pub recording_line: String,
    /// Key point labels drawn (the others overlapped).
    pub labels_drawn: usize,
    /// Triangles of the robot's meshes once loaded (docs/robots.md "Meshes"); null while
    /// the robot is drawn by its fallback shapes.
    pub robot_mesh_triangles: Option<usize>,
    /// The version an undo would revert to.
    pub undo_target: Option<u32>,
    /// Named controls, CSS px (`record`, `finish`, `mode:free`, `kp:3:z`, `view:top`, …).
    pub controls: Vec<(String, [f32; 4])>,
    /// The tick of the state shown.
    pub tick: Option<u64>,
    /// The guide set (docs/blending.md): ids, weights, the followed index, the edited guide,
    /// each guide's VM and path end on screen.
    pub set_ids: Vec<f64>,
    pub set_weights: Vec<f64>,
    pub set_followed: Option<usize>,
    pub edited_guide: Option<i64>,
    pub set_vm_px: Vec<(f32, f32)>,
    pub set_end_px: Vec<(f32, f32)>,
    /// The library the set came from, and the last demonstration clustered into it: the
    /// decision (`merged` / `new_guide`), the guide and version it made, the reason.
    pub library: Option<i64>,
    pub cluster_decision: Option<&'static str>,
    pub cluster_guide: Option<i64>,
    pub cluster_version: Option<u32>,
    pub cluster_reason: Option<String>,
    /// A replay's timeline (`replay_*` fields; all null for a live session).
    pub replay: Option<crate::source::replay::Timeline>,
}

impl Status {
    /// The fields, by their names in `vguideStatus`.
    pub fn entries(&self) -> Vec<(&'static str, StatusValue)> {
        let n = |v: f64| StatusValue::Number(v);
        let mut e = vec![
            ("connected", self.connected.into()),
            ("connections_opened", n(self.connections_opened.into())),
            ("frames", n(self.frames as f64)),
            ("guide_version", self.guide_version.map(f64::from).into()),
            ("session", self.session.clone().into()),
            (
                "key_points_px",
                StatusValue::Points(self.key_points_px.clone()),
            ),
            (
                "tool_px",
                self.tool_px
                    .map_or(StatusValue::Null, |(x, y)| StatusValue::Point(x, y)),
            ),
            ("robot_px", StatusValue::Points(self.robot_px.clone())),
            ("selected", self.selected.map(|s| s as f64).into()),
            ("first_frame_ms", self.first_frame_ms.into()),
            ("can_control", self.can_control.into()),
            ("guide_changed_unix_ms", n(self.guide_changed_unix_ms)),
            ("event_arrived_unix_ms", n(self.event_arrived_unix_ms)),
            ("drag", StatusValue::Text(self.drag.into())),
            ("render_frames", n(self.render_frames as f64)),
            ("frame_interval_ms", n(self.frame_interval_ms)),
            ("cpu_ms", n(self.cpu_ms)),
            ("frame_cost_ms", n(self.frame_cost_ms)),
            ("pace_ms", n(self.pace_ms)),
            ("triangles", n(self.triangles as f64)),
            ("edits_sent", n(self.edits_sent.into())),
            ("controls_enabled", self.controls_enabled.into()),
            ("session_gone", self.session_gone.into()),
            ("alert", self.alert.clone().into()),
            ("camera_deg", self.camera_deg.into()),
            (
                "view_rect",
                StatusValue::Numbers(self.view_rect.iter().map(|&v| v.into()).collect()),
            ),
            ("tcp_mm", self.tcp_mm.into()),
            ("tool_q", self.tool_q.into()),
            ("hand", self.hand.into()),
            ("hand_constraint", self.hand_constraint.into()),
            ("rotating_axis", self.rotating.map(|r| r.0).into()),
            ("rotating_deg", self.rotating.map(|r| r.1).into()),
            ("reference_distance_mm", self.reference_distance_mm.into()),
            ("reference_dz_mm", self.reference_dz_mm.into()),
            ("tilt_deg", self.tilt_deg.into()),
            ("rule_error_deg", self.rule_error_deg.into()),
            ("rule_q", self.rule_q.into()),
            (
                "reference_px",
                StatusValue::Points(self.reference_px.clone()),
            ),
            ("rings_px", StatusValue::Points(self.rings_px.clone())),
            (
                "rings_center_px",
                self.rings_center_px
                    .map_or(StatusValue::Null, |(x, y)| StatusValue::Point(x, y)),
            ),
            ("sampling", self.sampling.into()),
            ("recorded", n(self.recorded as f64)),
            ("recording_line", self.recording_line.clone().into()),
            ("labels_drawn", n(self.labels_drawn as f64)),
            (
                "robot_mesh_triangles",
                self.robot_mesh_triangles.map(|t| t as f64).into(),
            ),
            ("undo_target", self.undo_target.map(f64::from).into()),
            ("controls", StatusValue::Rects(self.controls.clone())),
            ("tick", self.tick.map(|t| t as f64).into()),
            ("set_ids", StatusValue::Numbers(self.set_ids.clone())),
            (
                "set_weights",
                StatusValue::Numbers(self.set_weights.clone()),
            ),
            ("set_followed", self.set_followed.map(|i| i as f64).into()),
            ("edited_guide", self.edited_guide.map(|i| i as f64).into()),
            ("set_vm_px", StatusValue::Points(self.set_vm_px.clone())),
            ("set_end_px", StatusValue::Points(self.set_end_px.clone())),
            ("library", self.library.map(|i| i as f64).into()),
            ("cluster_decision", self.cluster_decision.into()),
            ("cluster_guide", self.cluster_guide.map(|i| i as f64).into()),
            (
                "cluster_version",
                self.cluster_version.map(f64::from).into(),
            ),
            ("cluster_reason", self.cluster_reason.clone().into()),
        ];
        let r = self.replay.as_ref();
        e.extend([
            ("replay_recording", r.map(|t| t.recording.clone()).into()),
            ("replay_loaded", r.map(|t| t.loaded).into()),
            ("replay_error", r.and_then(|t| t.error.clone()).into()),
            ("replay_position_s", r.map(|t| t.position_s).into()),
            ("replay_duration_s", r.map(|t| t.duration_s).into()),
            ("replay_playing", r.map(|t| t.playing).into()),
            ("replay_speed", r.map(|t| t.speed).into()),
            ("replay_frame", r.map(|t| t.frame as f64).into()),
            ("replay_frames", r.map(|t| t.frames as f64).into()),
            ("replay_marks", r.map(|t| t.marks.len() as f64).into()),
            ("replay_load_ms", r.map(|t| t.load_ms).into()),
            ("replay_truncated", r.map(|t| t.truncated).into()),
        ]);
        e
    }

    /// Sets `window.vguideStatus` to a frozen object of [`Self::entries`].
    #[cfg(target_arch = "wasm32")]
    pub fn publish(&self) {
        use wasm_bindgen::JsValue;
        let Some(window) = web_sys::window() else {
            return;
        };
        let point = |x: f32, y: f32| -> JsValue {
            js_sys::Array::of2(&f64::from(x).into(), &f64::from(y).into()).into()
        };
        let o = js_sys::Object::new();
        for (key, value) in self.entries() {
            let v: JsValue = match value {
                StatusValue::Null => JsValue::NULL,
                StatusValue::Bool(b) => b.into(),
                StatusValue::Number(x) => x.into(),
                StatusValue::Text(s) => s.into(),
                StatusValue::Point(x, y) => point(x, y),
                StatusValue::Points(ps) => {
                    let a = js_sys::Array::new();
                    for (x, y) in ps {
                        a.push(&point(x, y));
                    }
                    a.into()
                }
                StatusValue::Numbers(xs) => {
                    let a = js_sys::Array::new();
                    for x in xs {
                        a.push(&x.into());
                    }
                    a.into()
                }
                StatusValue::Rects(rs) => {
                    let obj = js_sys::Object::new();
                    for (name, r) in rs {
                        let a = js_sys::Array::new();
                        for v in r {
                            a.push(&f64::from(v).into());
                        }
                        let _ = js_sys::Reflect::set(&obj, &name.into(), &a);
                    }
                    obj.into()
                }
            };
            let _ = js_sys::Reflect::set(&o, &key.into(), &v);
        }
        js_sys::Object::freeze(&o);
        let _ = js_sys::Reflect::set(&window, &"vguideStatus".into(), &o);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_field_the_browser_tests_read_is_published() {
        let st = Status {
            guide_version: Some(3),
            tool_px: Some((1.0, 2.0)),
            drag: "none",
            ..Default::default()
        };
        let entries = st.entries();
        let names: Vec<_> = entries.iter().map(|(k, _)| *k).collect();
        assert_eq!(
            names,
            [
                "connected",
                "connections_opened",
                "frames",
                "guide_version",
                "session",
                "key_points_px",
                "tool_px",
                "robot_px",
                "selected",
                "first_frame_ms",
                "can_control",
                "guide_changed_unix_ms",
                "event_arrived_unix_ms",
                "drag",
                "render_frames",
                "frame_interval_ms",
                "cpu_ms",
                "frame_cost_ms",
                "pace_ms",
                "triangles",
                "edits_sent",
                "controls_enabled",
                "session_gone",
                "alert",
                "camera_deg",
                "view_rect",
                "tcp_mm",
                "tool_q",
                "hand",
                "hand_constraint",
                "rotating_axis",
                "rotating_deg",
                "reference_distance_mm",
                "reference_dz_mm",
                "tilt_deg",
                "rule_error_deg",
                "rule_q",
                "reference_px",
                "rings_px",
                "rings_center_px",
                "sampling",
                "recorded",
                "recording_line",
                "labels_drawn",
                "robot_mesh_triangles",
                "undo_target",
                "controls",
                "tick",
                "set_ids",
                "set_weights",
                "set_followed",
                "edited_guide",
                "set_vm_px",
                "set_end_px",
                "library",
                "cluster_decision",
                "cluster_guide",
                "cluster_version",
                "cluster_reason",
                "replay_recording",
                "replay_loaded",
                "replay_error",
                "replay_position_s",
                "replay_duration_s",
                "replay_playing",
                "replay_speed",
                "replay_frame",
                "replay_frames",
                "replay_marks",
                "replay_load_ms",
                "replay_truncated",
            ]
        );
        assert_eq!(entries[3].1, StatusValue::Number(3.0));
        assert_eq!(entries[4].1, StatusValue::Null);
        assert_eq!(entries[6].1, StatusValue::Point(1.0, 2.0));
    }
}
