//! The eframe app around [`AppState`].

use super::AppState;
use crate::api::ApiClient;
use crate::api::http::HttpTransport;
use crate::model::Model;
use crate::pacing::MainThreadProbe;
use crate::panels;
use crate::platform::{now_ms, origin, query_param, unix_ms};
use crate::render::SceneGpu;
use crate::source::LiveSource;
use crate::timing::FrameTiming;
use eframe::egui;

/// Frame rate asked of the server, Hz.
const RATE_HZ: f64 = 60.0;
/// Width of the side panel, points.
const SIDE_PANEL_WIDTH: f32 = 330.0;

pub struct App {
    state: AppState,
    timing: FrameTiming,
    /// Measures the main thread's real cost of a frame (see [`MainThreadProbe`]).
    probe: MainThreadProbe,
    /// Resolution scale of the offscreen scene (`?scene_scale=`; 0 hides the 3D view).
    scene_scale: f32,
    origin: String,
}

impl App {
    pub fn new(cc: &eframe::CreationContext<'_>) -> Self {
        if let Some(rs) = cc.wgpu_render_state.as_ref() {
            let gpu = SceneGpu::new(&rs.device, rs.target_format);
            rs.renderer.write().callback_resources.insert(gpu);
        }
        let origin = origin();
        let token = query_param("token");
        let transport = HttpTransport::new(origin.clone(), cc.egui_ctx.clone());
        let model = Model {
            session_id: query_param("session"),
            token: token.clone(),
            ..Default::default()
        };
        Self {
            state: AppState::new(model, ApiClient::new(Box::new(transport), token)),
            timing: FrameTiming::default(),
            probe: MainThreadProbe::new(),
            scene_scale: query_param("scene_scale")
                .and_then(|v| v.parse().ok())
                .unwrap_or(1.0_f32)
                .clamp(0.0, 2.0),
            origin,
        }
    }

    /// Opens the live source once the session is known.
    fn ensure_source(&mut self, ctx: &egui::Context) {
        if let Some((id, token)) = self.state.wants_source() {
            let live = LiveSource::new(&self.origin, id, token, RATE_HZ, ctx.clone());
            self.state.set_source(Box::new(live));
        }
    }
}

impl eframe::App for App {
    fn logic(&mut self, ctx: &egui::Context, _frame: &mut eframe::Frame) {
        let start_ms = now_ms();
        self.timing.logic_started(start_ms);
        self.probe.frame_started(start_ms);
        self.ensure_source(ctx);
        self.state.update(ctx.input(|i| i.time), unix_ms());
        if self.state.model.state.is_some() {
            self.timing.has_state(now_ms());
        }
        self.state
            .status(&self.timing, self.probe.busy_ms())
            .publish();
        let pace_ms = self
            .timing
            .pace(self.state.model.connected, self.probe.busy_ms());
        ctx.request_repaint_after(std::time::Duration::from_secs_f64(pace_ms / 1e3));
    }

    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        self.timing.frame_started(now_ms());
        let st = &mut self.state;
        let mut actions = Vec::new();
        egui::Panel::top("top").show(ui, |ui| {
            actions.extend(panels::top_bar::show(ui, &st.model));
        });
        egui::Panel::left("panels")
            .resizable(true)
            .default_size(SIDE_PANEL_WIDTH)
            .show(ui, |ui| {
                egui::ScrollArea::vertical().show(ui, |ui| {
                    let kind = st.view3d.gizmo_kind;
                    actions.extend(panels::side_panels(ui, &st.model, &mut st.panels, kind));
                });
            });
        let scene_visible = self.scene_scale > 0.0;
        egui::CentralPanel::default()
            .frame(egui::Frame::NONE)
            .show(ui, |ui| {
                actions.extend(st.view3d.interact(ui, &st.model));
                // Applied before the scene is drawn, so that a selection or an edit preview
                // shows in this frame.
                st.apply_all(std::mem::take(&mut actions));
                st.view3d.paint(ui, &st.model, scene_visible);
            });
        self.timing.frame_finished(now_ms());
    }
}
