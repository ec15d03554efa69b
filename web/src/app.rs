//! The eframe app: `logic` (network, model updates, status for tests) and `ui` (panels and
//! the 3D view with the gizmo, tool dragging and key point picking).

use crate::camera::{OrbitCamera, Viewport, ray_plane};
use crate::model::{GuideView, Model};
use crate::net::{Net, Tag, WsUpdate};
use crate::pacing::MainThreadProbe;
use crate::render::{SceneCallback, SceneFrame, SceneGpu};
use crate::scene;
use eframe::egui::{self, Color32, Pos2, Sense, Stroke};
use eframe::egui_wgpu;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use serde_json::{Value, json};
use std::sync::Arc;
use transform_gizmo::{Gizmo, GizmoConfig, GizmoInteraction, GizmoMode, GizmoOrientation, mint};
use vguide_shared::KeyPoint;
use vguide_shared::protocol::{ClientMessage, Gains, HandPose, Mode, Scenario, VersionSummary};

/// Frame rate asked of the server, Hz.
const RATE_HZ: f64 = 60.0;
/// Pick radius on screen, points.
const PICK_PX: f32 = 12.0;

#[derive(Clone, Copy, Debug, PartialEq)]
enum Drag {
    None,
    Orbit,
    Pan,
    /// Dragging the tool: the hand moves in the plane through `anchor` facing the camera.
    Hand {
        anchor: Vector3<f64>,
        offset: Vector3<f64>,
    },
    Gizmo,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum GizmoKind {
    Translate,
    Rotate,
}

pub struct App {
    model: Model,
    net: Net,
    camera: OrbitCamera,
    gizmo: Gizmo,
    gizmo_kind: GizmoKind,
    drag: Drag,
    /// Pending edited key point (gizmo drag in progress).
    editing: Option<(usize, KeyPoint)>,
    last_hand_sent_s: f64,
    gains: Gains,
    sessions: Vec<Value>,
    continuous: bool,
    first_frame_ms: Option<f64>,
    key_points_px: Vec<(f32, f32)>,
    tool_px: Option<(f32, f32)>,
    viewport: Viewport,
    edits_sent: u32,
    /// Unix time (ms) at which the shown guide version last changed (test hook).
    guide_changed_unix_ms: f64,
    shown_version: Option<u32>,
    /// Frames drawn, and the smoothed time between two frames, ms.
    render_frames: u64,
    frame_interval_ms: f64,
    last_frame_ms: f64,
    /// Smoothed CPU time of `logic` + `ui`, ms, and the scene's triangle count.
    cpu_ms: f64,
    logic_start_ms: f64,
    triangles: usize,
    /// Resolution scale of the offscreen scene (`?scene_scale=`; 0 hides the 3D view).
    scene_scale: f32,
    /// Where an orbit drag started (a click without motion deselects).
    press_pos: Option<Pos2>,
    /// Measures the main thread's real cost of a frame (see [`MainThreadProbe`]).
    probe: MainThreadProbe,
    /// The pause requested before the next routine frame, ms.
    pace_ms: f64,
    /// WebSocket connections opened so far (test hook: a reconnect counts).
    connections_opened: u32,
}

/// `performance.now()`, ms.
pub(crate) fn now_ms() -> f64 {
    web_sys::window()
        .and_then(|w| w.performance())
        .map_or(0.0, |p| p.now())
}

fn unix_ms() -> f64 {
    js_sys::Date::now()
}

fn query_param(name: &str) -> Option<String> {
    let search = web_sys::window()?.location().search().ok()?;
    search
        .trim_start_matches('?')
        .split('&')
        .filter_map(|kv| kv.split_once('='))
        .find(|(k, _)| *k == name)
        .map(|(_, v)| v.to_string())
        .filter(|v| !v.is_empty())
}

fn kp_pose(kp: &KeyPoint) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::from(kp.p()),
        UnitQuaternion::from_quaternion(kp.q()),
    )
}

fn row_major(m: &nalgebra::Matrix4<f64>) -> mint::RowMatrix4<f64> {
    let r = |i: usize| mint::Vector4 {
        x: m[(i, 0)],
        y: m[(i, 1)],
        z: m[(i, 2)],
        w: m[(i, 3)],
    };
    mint::RowMatrix4 {
        x: r(0),
        y: r(1),
        z: r(2),
        w: r(3),
    }
}

impl App {
    pub fn new(cc: &eframe::CreationContext<'_>) -> Self {
        if let Some(rs) = cc.wgpu_render_state.as_ref() {
            let gpu = SceneGpu::new(&rs.device, rs.target_format);
            rs.renderer.write().callback_resources.insert(gpu);
        }
        let origin = web_sys::window()
            .and_then(|w| w.location().origin().ok())
            .unwrap_or_else(|| "http://127.0.0.1:8080".into());
        let net = Net::new(origin, cc.egui_ctx.clone());
        let model = Model {
            session_id: query_param("session"),
            token: query_param("token"),
            ..Default::default()
        };
        let app = Self {
            model,
            net,
            camera: OrbitCamera::default(),
            gizmo: Gizmo::default(),
            gizmo_kind: GizmoKind::Translate,
            drag: Drag::None,
            editing: None,
            last_hand_sent_s: 0.0,
            gains: Gains::default(),
            sessions: Vec::new(),
            continuous: false,
            first_frame_ms: None,
            key_points_px: Vec::new(),
            tool_px: None,
            viewport: Viewport {
                x: 0.0,
                y: 0.0,
                w: 1.0,
                h: 1.0,
            },
            edits_sent: 0,
            guide_changed_unix_ms: 0.0,
            shown_version: None,
            render_frames: 0,
            frame_interval_ms: 0.0,
            last_frame_ms: 0.0,
            cpu_ms: 0.0,
            logic_start_ms: 0.0,
            triangles: 0,
            press_pos: None,
            probe: MainThreadProbe::new(),
            pace_ms: 16.0,
            connections_opened: 0,
            scene_scale: query_param("scene_scale")
                .and_then(|v| v.parse().ok())
                .unwrap_or(1.0_f32)
                .clamp(0.0, 2.0),
        };
        if app.model.session_id.is_none() {
            app.net.request(
                ehttp::Method::GET,
                "/api/v1/sessions",
                None,
                None,
                Tag::Sessions,
            );
        }
        app
    }

    fn token(&self) -> Option<&str> {
        self.model.token.as_deref()
    }

    fn session_path(&self, rest: &str) -> Option<String> {
        self.model
            .session_id
            .as_ref()
            .map(|id| format!("/api/v1/sessions/{id}{rest}"))
    }

    fn session_call(&self, method: ehttp::Method, rest: &str, body: Option<&Value>) {
        if let Some(p) = self.session_path(rest) {
            self.net
                .request(method, &p, self.token(), body, Tag::Other("session"));
        }
    }

    fn guide_edit(
        &mut self,
        method: ehttp::Method,
        rest: &str,
        body: Option<&Value>,
        undo: bool,
        redo: bool,
    ) {
        let Some(g) = &self.model.guide else { return };
        let path = format!(
            "/api/v1/guides/{}{rest}?base_version={}",
            g.version.id, g.version.version
        );
        let tag = Tag::GuideEdit {
            from: g.version.version,
            undo,
            redo,
        };
        self.net.request(method, &path, self.token(), body, tag);
        self.edits_sent += 1;
    }

    fn fetch_versions(&self) {
        if let Some(g) = &self.model.guide {
            let p = format!("/api/v1/guides/{}/versions", g.version.id);
            self.net
                .request(ehttp::Method::GET, &p, None, None, Tag::Versions);
        }
    }

    fn handle_replies(&mut self, now_s: f64) {
        for r in self.net.poll_replies() {
            let ok = (200..300).contains(&r.status);
            match (&r.tag, &r.body) {
                (Tag::GuideEdit { from, undo, redo }, Ok(v)) if ok => {
                    if let Ok(gv) =
                        serde_json::from_value::<vguide_shared::protocol::GuideVersion>(v.clone())
                    {
                        if *undo {
                            self.model.redo.push(*from);
                        } else {
                            self.model.undo.push(*from);
                            if !*redo {
                                self.model.redo.clear();
                            }
                        }
                        let undo_stack = std::mem::take(&mut self.model.undo);
                        let redo_stack = std::mem::take(&mut self.model.redo);
                        self.model.set_guide(Some(gv), now_s);
                        self.model.undo = undo_stack;
                        self.model.redo = redo_stack;
                        self.fetch_versions();
                    }
                }
                (Tag::Versions, Ok(v)) if ok => {
                    if let Ok(list) = serde_json::from_value::<Vec<VersionSummary>>(v.clone()) {
                        self.model.versions = list;
                    }
                }
                (Tag::Scenario, Ok(v)) if ok => {
                    self.model.scenario = serde_json::from_value::<Scenario>(v.clone()).ok();
                }
                (Tag::Sessions, Ok(Value::Array(list))) if ok => self.sessions = list.clone(),
                (Tag::CreatedSession, Ok(v)) if ok => {
                    self.model.session_id = v["id"].as_str().map(String::from);
                    self.model.token = v["operator_token"].as_str().map(String::from);
                }
                (tag, body) => {
                    if !ok {
                        let msg = match body {
                            Ok(v) => v["error"]["message"]
                                .as_str()
                                .map_or_else(|| v.to_string(), String::from),
                            Err(e) => e.clone(),
                        };
                        if matches!(tag, Tag::GuideEdit { .. }) {
                            // The server refused the edit: drop the preview.
                            self.model.preview = None;
                        }
                        self.model
                            .note(format!("{} ({}): {msg}", tag_name(tag), r.status));
                    }
                }
            }
        }
    }

    fn publish_status(&self) {
        let Some(window) = web_sys::window() else {
            return;
        };
        let o = js_sys::Object::new();
        let set = |k: &str, v: wasm_bindgen::JsValue| {
            let _ = js_sys::Reflect::set(&o, &k.into(), &v);
        };
        set("connected", self.model.connected.into());
        set("connections_opened", self.connections_opened.into());
        set("frames", (self.model.frames as f64).into());
        set(
            "guide_version",
            self.model
                .guide_version()
                .map_or(wasm_bindgen::JsValue::NULL, |v| f64::from(v).into()),
        );
        set(
            "session",
            self.model
                .session_id
                .as_deref()
                .map_or(wasm_bindgen::JsValue::NULL, Into::into),
        );
        // Test hooks: screen positions (CSS px) of the key points and the tool, timings.
        let kps = js_sys::Array::new();
        for (x, y) in &self.key_points_px {
            let p = js_sys::Array::of2(&f64::from(*x).into(), &f64::from(*y).into());
            kps.push(&p);
        }
        set("key_points_px", kps.into());
        set(
            "tool_px",
            self.tool_px.map_or(wasm_bindgen::JsValue::NULL, |(x, y)| {
                js_sys::Array::of2(&f64::from(x).into(), &f64::from(y).into()).into()
            }),
        );
        set(
            "selected",
            self.model
                .selected
                .map_or(wasm_bindgen::JsValue::NULL, |s| (s as f64).into()),
        );
        set(
            "first_frame_ms",
            self.first_frame_ms
                .map_or(wasm_bindgen::JsValue::NULL, Into::into),
        );
        set("can_control", self.model.can_control.into());
        set("guide_changed_unix_ms", self.guide_changed_unix_ms.into());
        set(
            "event_arrived_unix_ms",
            self.net.event_arrived_unix_ms().into(),
        );
        let drag = match self.drag {
            Drag::None => "none",
            Drag::Orbit => "orbit",
            Drag::Pan => "pan",
            Drag::Hand { .. } => "hand",
            Drag::Gizmo => "gizmo",
        };
        set("drag", drag.into());
        set("render_frames", (self.render_frames as f64).into());
        set("frame_interval_ms", self.frame_interval_ms.into());
        set("cpu_ms", self.cpu_ms.into());
        set("frame_cost_ms", self.probe.busy_ms().into());
        set("pace_ms", self.pace_ms.into());
        set("triangles", (self.triangles as f64).into());
        set("edits_sent", f64::from(self.edits_sent).into());
        js_sys::Object::freeze(&o);
        let _ = js_sys::Reflect::set(&window, &"vguideStatus".into(), &o);
    }
}

fn tag_name(t: &Tag) -> &'static str {
    match t {
        Tag::GuideEdit { .. } => "edit",
        Tag::Versions => "versions",
        Tag::Scenario => "scenario",
        Tag::Sessions => "sessions",
        Tag::CreatedSession => "create session",
        Tag::Other(s) => s,
    }
}

impl eframe::App for App {
    fn logic(&mut self, ctx: &egui::Context, _frame: &mut eframe::Frame) {
        self.logic_start_ms = now_ms();
        self.probe.frame_started(self.logic_start_ms);
        let now_s = ctx.input(|i| i.time);
        if let Some(id) = self.model.session_id.clone() {
            let token = self.model.token.clone();
            self.net
                .ensure_connected(&id, token.as_deref(), RATE_HZ, now_s);
        }
        for u in self.net.poll_ws(now_s) {
            match u {
                WsUpdate::Opened => {
                    self.connections_opened += 1;
                    self.model.connected = true;
                    self.model.note("connected");
                }
                WsUpdate::Closed(why) => {
                    if self.model.connected {
                        self.model
                            .note(format!("connection lost ({why}); reconnecting"));
                    }
                    self.model.connected = false;
                }
                WsUpdate::Message(m) => {
                    let hello = matches!(m, vguide_shared::protocol::ServerMessage::Hello { .. });
                    if self.model.apply(m, now_s, unix_ms()) {
                        self.fetch_versions();
                    }
                    if hello
                        && self.model.scenario.is_none()
                        && let Some(name) = &self.model.scenario_name
                    {
                        let path = format!("/api/v1/scenarios/{name}");
                        self.net
                            .request(ehttp::Method::GET, &path, None, None, Tag::Scenario);
                    }
                }
            }
        }
        self.handle_replies(now_s);
        if self.model.guide_version() != self.shown_version {
            self.shown_version = self.model.guide_version();
            self.guide_changed_unix_ms = unix_ms();
        }
        if self.first_frame_ms.is_none() && self.model.state.is_some() {
            self.first_frame_ms = Some(now_ms());
        }
        self.publish_status();
        // State frames arrive at 60 Hz; draw them at up to 60 fps, but when frames are
        // expensive (software WebGL) leave the main thread idle two thirds of the time, so
        // that events (a new guide version) and input are handled at once. Input and events
        // still repaint immediately.
        self.pace_ms = if self.model.connected {
            (3.0 * self.probe.busy_ms()).clamp(16.0, 400.0)
        } else {
            250.0
        };
        ctx.request_repaint_after(std::time::Duration::from_secs_f64(self.pace_ms / 1e3));
    }

    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        let t = now_ms();
        if self.render_frames > 0 {
            self.frame_interval_ms = 0.9 * self.frame_interval_ms + 0.1 * (t - self.last_frame_ms);
        }
        self.last_frame_ms = t;
        self.render_frames += 1;
        egui::Panel::top("top").show(ui, |ui| self.top_bar(ui));
        egui::Panel::left("panels")
            .resizable(true)
            .default_size(330.0)
            .show(ui, |ui| {
                egui::ScrollArea::vertical().show(ui, |ui| self.side_panels(ui));
            });
        egui::CentralPanel::default()
            .frame(egui::Frame::NONE)
            .show(ui, |ui| self.view_3d(ui));
        self.cpu_ms = 0.9 * self.cpu_ms + 0.1 * (now_ms() - self.logic_start_ms);
    }
}

impl App {
    fn top_bar(&mut self, ui: &mut egui::Ui) {
        ui.horizontal(|ui| {
            ui.strong("vguide");
            let (dot, text) = if self.model.connected {
                (Color32::from_rgb(40, 180, 80), "connected")
            } else if self.model.session_id.is_some() {
                (Color32::from_rgb(220, 120, 30), "connecting…")
            } else {
                (Color32::GRAY, "no session")
            };
            ui.colored_label(dot, "●");
            ui.label(text);
            if let Some(id) = &self.model.session_id {
                ui.separator();
                ui.monospace(&id[..id.len().min(8)]);
                ui.label(if self.model.can_control {
                    "operator"
                } else {
                    "observer (read-only)"
                });
            }
            if let Some(st) = &self.model.state {
                ui.separator();
                ui.label(format!("t = {:.2} s", st.time_s));
                ui.separator();
                let mut mode = st.mode;
                ui.add_enabled_ui(self.model.can_control, |ui| {
                    for m in [
                        Mode::Free,
                        Mode::Guided,
                        Mode::GuidedTranslation,
                        Mode::Soft,
                    ] {
                        if ui.selectable_value(&mut mode, m, m.as_str()).clicked() {
                            self.net.send(&ClientMessage::Mode { mode: m });
                        }
                    }
                });
            }
        });
    }

    fn side_panels(&mut self, ui: &mut egui::Ui) {
        if self.model.session_id.is_none() {
            self.session_picker(ui);
            return;
        }
        egui::CollapsingHeader::new("Teaching")
            .default_open(true)
            .show(ui, |ui| self.teaching_panel(ui));
        egui::CollapsingHeader::new("Guide and versions")
            .default_open(true)
            .show(ui, |ui| self.guide_panel(ui));
        egui::CollapsingHeader::new("Key points")
            .default_open(false)
            .show(ui, |ui| self.key_point_table(ui));
        egui::CollapsingHeader::new("Plots (last 10 s)")
            .default_open(true)
            .show(ui, |ui| self.plots(ui));
        egui::CollapsingHeader::new("Gains")
            .default_open(false)
            .show(ui, |ui| self.gains_panel(ui));
        egui::CollapsingHeader::new("Session and timing")
            .default_open(false)
            .show(ui, |ui| self.stats_panel(ui));
        ui.separator();
        for m in self.model.messages.iter().rev() {
            ui.small(m);
        }
    }

    fn session_picker(&mut self, ui: &mut egui::Ui) {
        ui.heading("Sessions");
        ui.label("Open a session with /?session=ID (add &token=… to control it).");
        for s in self.sessions.clone() {
            let id = s["id"].as_str().unwrap_or("").to_string();
            if ui
                .button(format!("watch {} ({})", &id[..id.len().min(8)], s["mode"]))
                .clicked()
            {
                self.model.session_id = Some(id);
            }
        }
        if ui.button("new realtime session").clicked() {
            self.net.request(
                ehttp::Method::POST,
                "/api/v1/sessions",
                None,
                Some(&json!({ "clock": "realtime" })),
                Tag::CreatedSession,
            );
        }
    }

    fn teaching_panel(&mut self, ui: &mut egui::Ui) {
        ui.label(self.model.phase());
        let rec = self.model.recording().cloned();
        if let Some(r) = &rec {
            ui.label(format!("{:?}: {} recorded", r.kind, r.points.len()));
        }
        if let Some(t) = self.model.programming_time_s() {
            ui.label(format!("programming time {t:.1} s"));
        }
        ui.add_enabled_ui(self.model.can_control, |ui| {
            ui.horizontal(|ui| {
                if ui.button("● record").clicked() {
                    self.net.send(&ClientMessage::Record { request: None });
                }
                ui.checkbox(&mut self.continuous, "continuous");
                if self.continuous && ui.button("start sampling").clicked() {
                    self.net.send(&ClientMessage::Record {
                        request: Some(vguide_shared::protocol::RecordRequest {
                            kind: None,
                            sample_period_s: Some(0.02),
                        }),
                    });
                }
            });
            ui.horizontal(|ui| {
                if ui
                    .add_enabled(rec.is_some(), egui::Button::new("✔ finish"))
                    .clicked()
                {
                    self.net.send(&ClientMessage::Finish { request: None });
                }
                if ui
                    .add_enabled(rec.is_some(), egui::Button::new("✖ cancel"))
                    .clicked()
                {
                    self.net.send(&ClientMessage::Cancel);
                }
                if ui.button("release tool").clicked() {
                    self.net.send(&ClientMessage::Release);
                }
            });
        });
        if let Some(m) = self.model.state.as_ref().and_then(|s| s.metrics) {
            ui.separator();
            ui.label(format!(
                "contour metrics: d_RMSE {:.2} mm, δ_RMSE {:.2}°, d_max {:.2} mm, {} key points",
                m.d_rmse_m * 1e3,
                m.delta_rmse_rad.to_degrees(),
                m.d_max_m * 1e3,
                m.key_points
            ));
            if let Some(t) = m.programming_time_s {
                ui.label(format!("programming time {t:.1} s"));
            }
        }
    }

    fn guide_panel(&mut self, ui: &mut egui::Ui) {
        let Some(g) = &self.model.guide else {
            ui.label("no guide attached");
            return;
        };
        let v = g.version.clone();
        ui.label(format!(
            "{} — guide {} v{} ({} key points, s_max {:.3} m, {})",
            v.name,
            v.id,
            v.version,
            v.key_points.len(),
            v.s_max,
            v.parameterization.as_str()
        ));
        let editable = self.model.can_control;
        ui.horizontal(|ui| {
            let undo = self.model.undo.last().copied();
            let redo = self.model.redo.last().copied();
            if ui
                .add_enabled(editable && undo.is_some(), egui::Button::new("↶ undo"))
                .clicked()
                && let Some(u) = undo
            {
                self.model.undo.pop();
                self.guide_edit(
                    ehttp::Method::POST,
                    "/revert",
                    Some(&json!({ "version": u })),
                    true,
                    false,
                );
            }
            if ui
                .add_enabled(editable && redo.is_some(), egui::Button::new("↷ redo"))
                .clicked()
                && let Some(r) = redo
            {
                self.model.redo.pop();
                self.guide_edit(
                    ehttp::Method::POST,
                    "/revert",
                    Some(&json!({ "version": r })),
                    false,
                    true,
                );
            }
            ui.separator();
            ui.radio_value(&mut self.gizmo_kind, GizmoKind::Translate, "move");
            ui.radio_value(&mut self.gizmo_kind, GizmoKind::Rotate, "rotate");
        });
        let current = v.version;
        let versions = self.model.versions.clone();
        egui::ScrollArea::vertical()
            .max_height(140.0)
            .id_salt("versions")
            .show(ui, |ui| {
                for vs in versions.iter().rev() {
                    ui.horizontal(|ui| {
                        let label = format!("v{} {}", vs.version, change_label(&vs.change));
                        if vs.version == current {
                            ui.strong(label);
                        } else {
                            ui.label(label);
                            if ui
                                .add_enabled(editable, egui::Button::new("revert").small())
                                .clicked()
                            {
                                self.guide_edit(
                                    ehttp::Method::POST,
                                    "/revert",
                                    Some(&json!({ "version": vs.version })),
                                    false,
                                    false,
                                );
                            }
                        }
                        if let Some(t) = vs.programming_time_s {
                            ui.small(format!("{t:.0} s"));
                        }
                    });
                }
            });
    }

    fn key_point_table(&mut self, ui: &mut egui::Ui) {
        let Some(g) = &self.model.guide else { return };
        let kps = g.version.key_points.clone();
        let editable = self.model.can_control;
        let mut commit: Option<(usize, KeyPoint)> = None;
        let mut insert: Option<usize> = None;
        let mut delete: Option<usize> = None;
        egui::Grid::new("kps")
            .striped(true)
            .num_columns(8)
            .show(ui, |ui| {
                for h in ["#", "x mm", "y mm", "z mm", "r°", "p°", "y°", ""] {
                    ui.small(h);
                }
                ui.end_row();
                for (i, kp) in kps.iter().enumerate() {
                    if ui
                        .selectable_label(self.model.selected == Some(i), i.to_string())
                        .clicked()
                    {
                        self.model.selected = Some(i);
                    }
                    let mut p = kp.position.map(|v| v * 1e3);
                    let (r, pi, y) = UnitQuaternion::from_quaternion(kp.q()).euler_angles();
                    let mut rpy = [r.to_degrees(), pi.to_degrees(), y.to_degrees()];
                    let mut changed = false;
                    for v in &mut p {
                        changed |= ui
                            .add_enabled(
                                editable,
                                egui::DragValue::new(v).speed(0.5).max_decimals(1),
                            )
                            .changed();
                    }
                    for v in &mut rpy {
                        changed |= ui
                            .add_enabled(
                                editable,
                                egui::DragValue::new(v).speed(0.5).max_decimals(1),
                            )
                            .changed();
                    }
                    if changed {
                        let q = UnitQuaternion::from_euler_angles(
                            rpy[0].to_radians(),
                            rpy[1].to_radians(),
                            rpy[2].to_radians(),
                        );
                        commit = Some((
                            i,
                            KeyPoint::new(Vector3::from(p.map(|v| v / 1e3)), *q.quaternion()),
                        ));
                    }
                    ui.horizontal(|ui| {
                        if ui
                            .add_enabled(editable, egui::Button::new("+").small())
                            .on_hover_text("insert after")
                            .clicked()
                        {
                            insert = Some(i);
                        }
                        if ui
                            .add_enabled(editable && kps.len() > 2, egui::Button::new("−").small())
                            .on_hover_text("delete")
                            .clicked()
                        {
                            delete = Some(i);
                        }
                    });
                    ui.end_row();
                }
            });
        if let Some((i, kp)) = commit {
            self.guide_edit(
                ehttp::Method::PUT,
                &format!("/key_points/{i}"),
                serde_json::to_value(kp).ok().as_ref(),
                false,
                false,
            );
        }
        if let Some(i) = insert {
            // Midway to the next key point (or past the last one).
            let a = kps[i];
            let b = kps.get(i + 1).copied();
            let kp = match b {
                Some(b) => KeyPoint::new(
                    (a.p() + b.p()) / 2.0,
                    vguide_shared::quat::slerp(0.5, &a.q(), &b.q()),
                ),
                None => KeyPoint::new(a.p() + (a.p() - kps[i - 1].p()) * 0.5, a.q()),
            };
            self.guide_edit(
                ehttp::Method::POST,
                "/key_points",
                Some(&json!({ "index": i + 1, "key_point": kp })),
                false,
                false,
            );
        }
        if let Some(i) = delete {
            self.guide_edit(
                ehttp::Method::DELETE,
                &format!("/key_points/{i}"),
                None,
                false,
                false,
            );
            self.model.selected = None;
        }
    }

    fn plots(&mut self, ui: &mut egui::Ui) {
        use egui_plot::{Line, Plot, PlotPoints};
        let p = &self.model.plots;
        let series = |ys: &std::collections::VecDeque<f64>, scale: f64| -> PlotPoints<'static> {
            p.time_s
                .iter()
                .zip(ys)
                .filter(|(_, y)| y.is_finite())
                .map(|(t, y)| [*t, y * scale])
                .collect()
        };
        for (name, ys, scale, color) in [
            ("|F| N", &p.force_n, 1.0, Color32::from_rgb(220, 80, 60)),
            (
                "deviation mm",
                &p.deviation_m,
                1e3,
                Color32::from_rgb(60, 120, 220),
            ),
            ("s_vm cm", &p.s_vm_m, 100.0, Color32::from_rgb(60, 170, 90)),
        ] {
            Plot::new(name)
                .height(70.0)
                .show_axes([false, true])
                .allow_drag(false)
                .allow_zoom(false)
                .allow_scroll(false)
                .show(ui, |pu| {
                    pu.line(Line::new(name, series(ys, scale)).color(color))
                });
        }
    }

    fn gains_panel(&mut self, ui: &mut egui::Ui) {
        let g = &mut self.gains;
        let row = |ui: &mut egui::Ui, label: &str, v: &mut f64, speed: f64| {
            ui.horizontal(|ui| {
                ui.label(label);
                ui.add(egui::DragValue::new(v).speed(speed));
            });
        };
        let (mut kt, mut kr, mut bt, mut br) =
            (g.stiffness[0], g.stiffness[3], g.damping[0], g.damping[3]);
        row(ui, "K translation N/m", &mut kt, 100.0);
        row(ui, "K rotation N·m/rad", &mut kr, 50.0);
        row(ui, "B translation N·s/m", &mut bt, 1.0);
        row(ui, "B rotation N·m·s/rad", &mut br, 0.5);
        row(ui, "K_s N/m", &mut g.vm_stiffness, 50.0);
        row(ui, "B_s N·s/m", &mut g.vm_damping, 0.1);
        let mut dmax_mm = g.d_max_m * 1e3;
        row(ui, "d_max mm", &mut dmax_mm, 0.1);
        g.d_max_m = dmax_mm / 1e3;
        g.stiffness = [kt, kt, kt, kr, kr, kr];
        g.damping = [bt, bt, bt, br, br, br];
        ui.horizontal(|ui| {
            if ui
                .add_enabled(self.model.can_control, egui::Button::new("apply"))
                .clicked()
            {
                let body = serde_json::to_value(self.gains).ok();
                self.session_call(ehttp::Method::PUT, "/gains", body.as_ref());
            }
            if ui.button("paper defaults").clicked() {
                self.gains = Gains::default();
            }
        });
    }

    fn stats_panel(&mut self, ui: &mut egui::Ui) {
        let Some(st) = &self.model.state else { return };
        ui.label(format!("clock {:?}, tick {}", st.clock, st.tick));
        let s = &st.stats;
        ui.label(format!(
            "tick µs p50 {:.1} p99 {:.1} max {:.1}",
            s.tick_us.p50, s.tick_us.p99, s.tick_us.max
        ));
        ui.label(format!(
            "lateness µs p50 {:.0} p99 {:.0} max {:.0}",
            s.lateness_us.p50, s.lateness_us.p99, s.lateness_us.max
        ));
        ui.label(format!(
            "missed deadlines {} / {}",
            s.missed_deadlines, s.ticks
        ));
        ui.label(format!("faults {}", st.fault_count));
        ui.label(format!(
            "frames {} (latency {:.1} ms)",
            self.model.frames, self.model.frame_latency_ms
        ));
        ui.horizontal(|ui| {
            if ui
                .add_enabled(self.model.can_control, egui::Button::new("reset arm"))
                .clicked()
            {
                self.session_call(ehttp::Method::POST, "/reset", Some(&json!({})));
            }
        });
    }

    fn view_3d(&mut self, ui: &mut egui::Ui) {
        let rect = ui.available_rect_before_wrap();
        let response = ui.allocate_rect(rect, Sense::click_and_drag());
        let vp = Viewport {
            x: rect.min.x,
            y: rect.min.y,
            w: rect.width(),
            h: rect.height(),
        };
        self.viewport = vp;
        let ctx = ui.ctx().clone();
        let now_s = ctx.input(|i| i.time);
        let ppp = ctx.pixels_per_point();
        let pointer = ctx.input(|i| i.pointer.clone());
        let pos = pointer.hover_pos().or(pointer.interact_pos());
        let hovered = response.hovered() || response.dragged();

        // Screen positions for picking (and the test hooks).
        let shown = self.model.preview.as_ref().or(self.model.guide.as_ref());
        self.key_points_px = shown
            .map(|g| {
                g.version
                    .key_points
                    .iter()
                    .map(|kp| self.camera.project(&kp.p(), &vp).unwrap_or((-1.0, -1.0)))
                    .collect()
            })
            .unwrap_or_default();
        let tool = self.model.state.as_ref().map(|s| s.tool.p());
        self.tool_px = tool.and_then(|p| self.camera.project(&p, &vp));

        // Gizmo on the selected key point.
        let mut gizmo_hot = false;
        let selected_kp = self.model.selected.and_then(|i| {
            self.model
                .guide
                .as_ref()
                .and_then(|g| g.version.key_points.get(i).copied())
                .map(|kp| (i, kp))
        });
        if let (Some((i, kp)), true) = (selected_kp, self.model.can_control) {
            let modes = match self.gizmo_kind {
                GizmoKind::Translate => {
                    GizmoMode::TranslateX
                        | GizmoMode::TranslateY
                        | GizmoMode::TranslateZ
                        | GizmoMode::TranslateXY
                        | GizmoMode::TranslateXZ
                        | GizmoMode::TranslateYZ
                        | GizmoMode::TranslateView
                }
                GizmoKind::Rotate => {
                    GizmoMode::RotateX
                        | GizmoMode::RotateY
                        | GizmoMode::RotateZ
                        | GizmoMode::RotateView
                }
            };
            self.gizmo.update_config(GizmoConfig {
                view_matrix: row_major(&self.camera.view()),
                projection_matrix: row_major(&self.camera.projection_gl(vp.aspect())),
                viewport: transform_gizmo::Rect::from_min_max(
                    transform_gizmo::math::Pos2::new(rect.min.x, rect.min.y),
                    transform_gizmo::math::Pos2::new(rect.max.x, rect.max.y),
                ),
                modes,
                orientation: GizmoOrientation::Global,
                pixels_per_point: ppp,
                ..Default::default()
            });
            let base = self.editing.map_or(kp, |(_, e)| e);
            let pose = kp_pose(&base);
            let target = transform_gizmo::math::Transform::from_scale_rotation_translation(
                mint::Vector3 {
                    x: 1.0,
                    y: 1.0,
                    z: 1.0,
                },
                mint::Quaternion {
                    v: mint::Vector3 {
                        x: pose.rotation.i,
                        y: pose.rotation.j,
                        z: pose.rotation.k,
                    },
                    s: pose.rotation.w,
                },
                mint::Vector3 {
                    x: pose.translation.x,
                    y: pose.translation.y,
                    z: pose.translation.z,
                },
            );
            let cursor = pos.map_or((0.0, 0.0), |p| (p.x, p.y));
            gizmo_hot =
                pos.is_some_and(|_| self.gizmo.pick_preview(cursor)) || self.drag == Drag::Gizmo;
            let interaction = GizmoInteraction {
                cursor_pos: cursor,
                hovered: hovered && (gizmo_hot || self.drag == Drag::Gizmo),
                drag_started: pointer.primary_pressed() && gizmo_hot && self.drag == Drag::None,
                dragging: pointer.primary_down()
                    && (self.drag == Drag::Gizmo || (gizmo_hot && self.drag == Drag::None)),
            };
            if let Some((_, transforms)) = self.gizmo.update(interaction, &[target]) {
                self.drag = Drag::Gizmo;
                if let Some(t) = transforms.first() {
                    let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                        t.rotation.s,
                        t.rotation.v.x,
                        t.rotation.v.y,
                        t.rotation.v.z,
                    ));
                    let edited = KeyPoint::new(
                        Vector3::new(t.translation.x, t.translation.y, t.translation.z),
                        *q.quaternion(),
                    );
                    self.editing = Some((i, edited));
                    if let (Some(spec), Some(g)) =
                        (self.model.edited_spec(i, edited), &self.model.guide)
                    {
                        self.model.preview = Some(GuideView::preview(&g.version, &spec));
                    }
                }
            }
        }

        // Pointer interactions other than the gizmo.
        if pointer.primary_pressed() && response.hovered() && self.drag == Drag::None && !gizmo_hot
        {
            let p = pos.unwrap_or(Pos2::ZERO);
            let near = |(x, y): (f32, f32)| ((x - p.x).powi(2) + (y - p.y).powi(2)).sqrt();
            let key = self
                .key_points_px
                .iter()
                .enumerate()
                .map(|(i, &s)| (i, near(s)))
                .filter(|(_, d)| *d < PICK_PX)
                .min_by(|a, b| a.1.total_cmp(&b.1));
            let tool_d = self.tool_px.map_or(f32::INFINITY, near);
            // The tool and key points can overlap on screen: the closer one wins.
            let on_tool = tool_d < PICK_PX * 1.6
                && key.is_none_or(|(_, d)| tool_d < d)
                && self.model.can_control;
            let key = key.map(|(i, _)| i).filter(|_| !on_tool);
            if let Some(i) = key {
                self.model.selected = Some(i);
                self.editing = None;
            } else if on_tool {
                if let (Some(tp), Some((sx, sy))) = (tool, self.tool_px) {
                    let (o, d) = self.camera.ray(sx, sy, &vp);
                    let hit = ray_plane(
                        &o,
                        &d,
                        &tp,
                        &(self.camera.eye() - self.camera.target).normalize(),
                    )
                    .unwrap_or(tp);
                    self.drag = Drag::Hand {
                        anchor: tp,
                        offset: tp - hit,
                    };
                }
            } else if ctx.input(|i| i.modifiers.shift) {
                self.drag = Drag::Pan;
            } else {
                self.drag = Drag::Orbit;
                self.press_pos = Some(p);
            }
        }
        if pointer.secondary_pressed() && response.hovered() && self.drag == Drag::None {
            self.drag = Drag::Pan;
        }
        let delta = pointer.delta();
        match self.drag {
            Drag::Orbit if pointer.primary_down() => self.camera.orbit(delta.x, delta.y),
            Drag::Pan if pointer.any_down() => self.camera.pan(delta.x, delta.y, vp.h),
            Drag::Hand { anchor, offset } if pointer.primary_down() => {
                if let Some(p) = pos {
                    let (o, d) = self.camera.ray(p.x, p.y, &vp);
                    let n = (self.camera.eye() - self.camera.target).normalize();
                    if let Some(hit) = ray_plane(&o, &d, &anchor, &n)
                        && now_s - self.last_hand_sent_s > 1.0 / 60.0
                    {
                        self.last_hand_sent_s = now_s;
                        self.net.send(&ClientMessage::Hand {
                            hand_pose: HandPose {
                                position: (hit + offset).into(),
                                orientation: None,
                            },
                        });
                    }
                }
            }
            _ => {}
        }
        if ctx.input(|i| i.key_pressed(egui::Key::Escape)) {
            self.model.selected = None;
            self.editing = None;
        }
        if !pointer.any_down() && self.drag != Drag::None {
            match self.drag {
                // A click (no drag) on the background deselects.
                Drag::Orbit => {
                    if let (Some(a), Some(b)) = (self.press_pos.take(), pos)
                        && a.distance(b) < 3.0
                    {
                        self.model.selected = None;
                        self.editing = None;
                    }
                }
                Drag::Hand { .. } => self.net.send(&ClientMessage::Release),
                Drag::Gizmo => {
                    if let Some((i, kp)) = self.editing.take() {
                        let body = serde_json::to_value(kp).ok();
                        self.guide_edit(
                            ehttp::Method::PUT,
                            &format!("/key_points/{i}"),
                            body.as_ref(),
                            false,
                            false,
                        );
                    }
                }
                _ => {}
            }
            self.drag = Drag::None;
        }
        if response.hovered() {
            let scroll = ctx.input(|i| i.smooth_scroll_delta.y);
            if scroll != 0.0 {
                self.camera.zoom(scroll);
            }
        }

        // The scene.
        let sc = scene::build(&self.model, now_s);
        self.triangles = sc.opaque.triangles() + sc.transparent.triangles();
        let mut mesh = sc.opaque;
        let opaque_indices = mesh.indices.len() as u32;
        mesh.append(&sc.transparent);
        let vpm = self.camera.projection_wgpu(vp.aspect()) * self.camera.view();
        let vpm: nalgebra::Matrix4<f32> = vpm.cast();
        let frame = SceneFrame {
            mesh,
            opaque_indices,
            view_proj: vpm.into(),
            size_px: [
                (rect.width() * ppp).round() as u32,
                (rect.height() * ppp).round() as u32,
            ],
            clear: [0.93, 0.94, 0.96, 1.0],
        };
        if self.scene_scale > 0.0 {
            ui.painter().add(egui_wgpu::Callback::new_paint_callback(
                rect,
                SceneCallback {
                    frame: Arc::new(frame),
                },
            ));
        }

        // Overlays: key point indices, the gizmo, hints.
        let painter = ui.painter_at(rect);
        for (i, (x, y)) in self.key_points_px.iter().enumerate() {
            if *x >= 0.0 {
                painter.text(
                    Pos2::new(x + 8.0, y - 8.0),
                    egui::Align2::LEFT_BOTTOM,
                    i.to_string(),
                    egui::FontId::monospace(11.0),
                    Color32::from_rgb(40, 40, 60),
                );
            }
        }
        if selected_kp.is_some() && self.model.can_control {
            let data = self.gizmo.draw();
            let mut m = egui::Mesh::default();
            for (p, c) in data.vertices.iter().zip(&data.colors) {
                m.vertices.push(egui::epaint::Vertex {
                    pos: Pos2::new(p[0], p[1]),
                    uv: egui::epaint::WHITE_UV,
                    color: egui::Rgba::from_rgba_premultiplied(c[0], c[1], c[2], c[3]).into(),
                });
            }
            m.indices = data.indices.clone();
            painter.add(egui::Shape::mesh(m));
        }
        if let Some(p) = &self.model.preview
            && let Some(e) = &p.error
        {
            painter.text(
                rect.left_bottom() + egui::vec2(10.0, -10.0),
                egui::Align2::LEFT_BOTTOM,
                e,
                egui::FontId::proportional(13.0),
                Color32::RED,
            );
        }
        if !self.model.connected && self.model.session_id.is_some() {
            painter.rect_stroke(
                rect.shrink(2.0),
                0.0,
                Stroke::new(3.0, Color32::from_rgb(220, 120, 30)),
                egui::StrokeKind::Inside,
            );
            painter.text(
                rect.center_top() + egui::vec2(0.0, 20.0),
                egui::Align2::CENTER_TOP,
                "connection lost — reconnecting…",
                egui::FontId::proportional(16.0),
                Color32::from_rgb(200, 90, 20),
            );
        }
        painter.text(
            rect.right_bottom() + egui::vec2(-10.0, -8.0),
            egui::Align2::RIGHT_BOTTOM,
            "drag: orbit · shift/right drag: pan · wheel: zoom · drag the tool: move the hand · click a key point: edit",
            egui::FontId::proportional(11.0),
            Color32::from_gray(110),
        );
    }
}

fn change_label(c: &vguide_shared::protocol::Change) -> String {
    use vguide_shared::protocol::Change::*;
    match c {
        Created { source } => format!("created ({source:?})").to_lowercase(),
        Recorded { key_points } => format!("recorded ({key_points} kp)"),
        KeyPointMoved { index } => format!("moved kp {index}"),
        KeyPointInserted { index } => format!("inserted kp {index}"),
        KeyPointDeleted { index } => format!("deleted kp {index}"),
        Refined {
            first_replaced,
            last_replaced,
            ..
        } => format!("refined kp {first_replaced}‥{last_replaced}"),
        OrientationTaught { replaced, inserted } => {
            format!("orientations ({replaced} replaced, {inserted} inserted)")
        }
        Reverted { to_version } => format!("reverted to v{to_version}"),
    }
}
