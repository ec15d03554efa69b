//! The eframe app around [`AppState`].

use super::AppState;
use crate::api::ApiClient;
use crate::api::http::HttpTransport;
use crate::model::Model;
use crate::pacing::MainThreadProbe;
use crate::panels;
use crate::platform::{now_ms, origin, query_param, set_url_query, unix_ms};
use crate::render::SceneGpu;
use crate::source::LiveSource;
use crate::source::replay::{ReplaySource, Timeline};
use crate::timing::FrameTiming;
use crate::view3d::toolbar;
use eframe::egui;

/// Frame rate asked of the server, Hz.
const RATE_HZ: f64 = 60.0;
/// Width of the side panel, points (fixed: its content never widens it).
const SIDE_PANEL_WIDTH: f32 = 340.0;
/// Width of the alert banner and of the gone-session notice, points.
const NOTICE_W: f32 = 560.0;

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
        let mut state = AppState::new(model, ApiClient::new(Box::new(transport), token));
        state.meshes_enabled = query_param("meshes").as_deref() != Some("off");
        // `/?recording=ID`: replay that recording instead of a live session.
        if let Some(id) = query_param("recording") {
            let replay = ReplaySource::new(&origin, &id, cc.egui_ctx.clone());
            state.set_source(Box::new(replay));
            state.model.replay = Some(Timeline::loading(&id, None));
        }
        Self {
            state,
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

/// The record key: space, unless a text field has the keyboard (with any modifiers: it is
/// pressed while dragging the tool with shift or ctrl held).
fn record_key_pressed(ctx: &egui::Context) -> bool {
    if ctx.egui_wants_keyboard_input() {
        return false;
    }
    ctx.input_mut(|i| {
        let before = i.events.len();
        i.events.retain(|e| {
            !matches!(
                e,
                egui::Event::Key {
                    key: egui::Key::Space,
                    pressed: true,
                    repeat: false,
                    ..
                }
            )
        });
        // The space's text event too, so that no button takes it as a click.
        i.events
            .retain(|e| !matches!(e, egui::Event::Text(t) if t == " "));
        i.events.len() != before
    })
}

impl eframe::App for App {
    fn logic(&mut self, ctx: &egui::Context, _frame: &mut eframe::Frame) {
        let start_ms = now_ms();
        self.timing.logic_started(start_ms);
        self.probe.frame_started(start_ms);
        self.ensure_source(ctx);
        self.state.update(ctx.input(|i| i.time), unix_ms());
        if let Some(q) = self.state.url_query.take() {
            set_url_query(&q);
        }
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
        let ctx = ui.ctx().clone();
        let st = &mut self.state;
        let mut actions = Vec::new();
        if record_key_pressed(&ctx) {
            st.record_key();
        }
        egui::Panel::top("top").show(ui, |ui| {
            actions.extend(panels::top_bar::show(ui, &st.model));
        });
        if let Some(t) = &st.model.replay {
            egui::Panel::bottom("timeline").show(ui, |ui| {
                ui.add_space(4.0);
                actions.extend(panels::timeline::show(ui, t));
                ui.add_space(4.0);
            });
        }
        egui::Panel::left("panels")
            .resizable(false)
            .exact_size(SIDE_PANEL_WIDTH)
            .show(ui, |ui| {
                egui::ScrollArea::vertical().show(ui, |ui| {
                    let kind = st.view3d.gizmo_kind;
                    actions.extend(panels::side_panels(ui, &st.model, &mut st.panels, kind));
                });
            });
        let scene_visible = self.scene_scale > 0.0;
        let now_s = ctx.input(|i| i.time);
        egui::CentralPanel::default()
            .frame(egui::Frame::NONE)
            .show(ui, |ui| {
                if st.model.session_id.is_some() {
                    ui.allocate_ui(egui::vec2(ui.available_width(), toolbar::HEIGHT), |ui| {
                        // Filled: the canvas behind is dark, and the readout's text was
                        // invisible on it.
                        egui::Frame::new()
                            .fill(ui.visuals().panel_fill)
                            .inner_margin(2.0)
                            .show(ui, |ui| {
                                ui.set_min_size(ui.available_size());
                                st.view3d.toolbar(ui, &st.model);
                            });
                    });
                }
                actions.extend(st.view3d.interact(ui, &st.model));
                let r = st.view3d.rect();
                st.view_rect = [r.min.x, r.min.y, r.width(), r.height()];
                // Applied before the scene is drawn, so that a selection or an edit preview
                // shows in this frame.
                st.apply_all(std::mem::take(&mut actions));
                st.view3d.paint(ui, &st.model, scene_visible);
                let top = r.center_top() + egui::vec2(-NOTICE_W / 2.0, 8.0);
                if let Some(alert) = st.model.shown_alert(now_s).cloned() {
                    egui::Area::new(egui::Id::unique("alert"))
                        .order(egui::Order::Foreground)
                        .fixed_pos(top)
                        .show(&ctx, |ui| {
                            ui.set_max_width(NOTICE_W);
                            actions.extend(panels::alert::show(ui, &alert));
                        });
                }
                if st.model.session_gone {
                    egui::Area::new(egui::Id::unique("gone"))
                        .order(egui::Order::Foreground)
                        .fixed_pos(r.center() - egui::vec2(NOTICE_W / 2.0, 60.0))
                        .show(&ctx, |ui| {
                            egui::Frame::popup(ui.style())
                                .inner_margin(14.0)
                                .show(ui, |ui| {
                                    ui.set_max_width(NOTICE_W);
                                    actions.extend(panels::session::gone(ui, &st.model));
                                });
                        });
                }
                st.apply_all(std::mem::take(&mut actions));
            });
        st.controls = panels::controls::take(&ctx);
        self.timing.frame_finished(now_ms());
    }
}
