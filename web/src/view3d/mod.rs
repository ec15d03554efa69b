//! The 3D view: the scene (`paint.rs`, drawn by `render.rs`), what the pointer does on it
//! (`interaction.rs`: camera, picking, tool drag and its constraints in `tool_drag.rs`, the
//! hand's rotation rings in `rotate_handle.rs`; `gizmo.rs`: the key point gizmo), the
//! toolbar above it (view buttons, the TCP readout: `toolbar.rs`) and the 2D overlays on top
//! (`overlays.rs`). Like the panels, it draws the model and returns actions; only its own
//! interaction state (camera, drag, gizmo) changes while drawing.

#[cfg(target_arch = "wasm32")]
mod gizmo;
pub mod interaction;
pub mod overlays;
#[cfg(target_arch = "wasm32")]
mod paint;
pub mod picking;
pub mod rotate_handle;
pub mod tool_drag;
pub mod toolbar;

pub use interaction::{Drag, PointerInput};

use crate::camera::{OrbitCamera, Viewport};
use crate::model::Model;
use nalgebra::Vector3;
use rotate_handle::Rings;
use tool_drag::Constraint;
use vguide_shared::KeyPoint;

/// What the gizmo does to the selected key point.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum GizmoKind {
    #[default]
    Translate,
    Rotate,
}

/// The 3D view's own state.
pub struct View3d {
    pub camera: OrbitCamera,
    pub gizmo_kind: GizmoKind,
    pub drag: Drag,
    /// The key point being edited with the gizmo (committed on release).
    editing: Option<(usize, KeyPoint)>,
    /// Where an orbit drag started (a click without motion deselects), points.
    press_pos: Option<(f32, f32)>,
    /// Screen positions of the shown key points and the tool, points (this frame's).
    pub key_points_px: Vec<(f32, f32)>,
    pub tool_px: Option<(f32, f32)>,
    /// Screen positions of the robot's base, link origins and tool, points (this frame's).
    pub robot_px: Vec<(f32, f32)>,
    /// The session the camera was last fitted to the robot for ([`Self::fit_robot`]).
    fitted_for: Option<String>,
    /// The rotation rings around the tool (operators, no key point selected).
    pub rings: Option<Rings>,
    /// Screen positions of the scenario's reference path, points (this frame's).
    pub reference_px: Vec<(f32, f32)>,
    /// Per guide of the set: its VM and the end of its path on screen, CSS px
    /// (`(-1, -1)` when not on screen).
    pub set_vm_px: Vec<(f32, f32)>,
    pub set_end_px: Vec<(f32, f32)>,
    /// The hand's last position sent during a drag, world, m.
    last_hand_m: Option<Vector3<f64>>,
    /// Key point labels drawn in the last frame (the rest were too close to others).
    pub labels_drawn: usize,
    /// Where the view is on screen, points.
    rect: egui::Rect,
    /// The gizmo was updated, and is drawn, this frame.
    #[cfg(target_arch = "wasm32")]
    gizmo_shown: bool,
    /// Viewer time of the last hand pose sent, s.
    last_hand_sent_s: f64,
    /// Triangles of the last scene drawn.
    pub triangles: usize,
    #[cfg(target_arch = "wasm32")]
    gizmo: gizmo::KeyPointGizmo,
}

impl Default for View3d {
    fn default() -> Self {
        Self {
            camera: OrbitCamera::default(),
            gizmo_kind: GizmoKind::default(),
            drag: Drag::None,
            editing: None,
            press_pos: None,
            key_points_px: Vec::new(),
            tool_px: None,
            robot_px: Vec::new(),
            fitted_for: None,
            rings: None,
            reference_px: Vec::new(),
            set_vm_px: Vec::new(),
            set_end_px: Vec::new(),
            last_hand_m: None,
            labels_drawn: 0,
            rect: egui::Rect::from_min_size(egui::Pos2::ZERO, egui::vec2(1.0, 1.0)),
            #[cfg(target_arch = "wasm32")]
            gizmo_shown: false,
            last_hand_sent_s: 0.0,
            triangles: 0,
            #[cfg(target_arch = "wasm32")]
            gizmo: Default::default(),
        }
    }
}

impl View3d {
    pub fn set_rect(&mut self, rect: egui::Rect) {
        self.rect = rect;
    }

    /// Where the view is on screen, points.
    pub fn rect(&self) -> egui::Rect {
        self.rect
    }

    /// The camera's viewport (the view's rectangle).
    pub fn viewport(&self) -> Viewport {
        viewport(self.rect)
    }

    /// Once per session, on its first state: when the default view does not show the whole
    /// arm (another robot than the default, a home elsewhere), aim at the middle of the arm
    /// from its front-left, far enough to see base and tool (docs/robots.md "Drawing").
    fn fit_robot(&mut self, model: &Model) {
        let (Some(st), Some(session)) = (&model.state, &model.session_id) else {
            return;
        };
        if self.fitted_for.as_ref() == Some(session) {
            return;
        }
        self.fitted_for = Some(session.clone());
        let vp = self.viewport();
        let r = self.rect;
        let inside = |p: &nalgebra::Vector3<f64>| {
            self.camera.project(p, &vp).is_some_and(|(x, y)| {
                let (fx, fy) = ((x - r.min.x) / r.width(), (y - r.min.y) / r.height());
                (0.15..=0.85).contains(&fx) && (0.05..=0.95).contains(&fy)
            })
        };
        let points: Vec<nalgebra::Vector3<f64>> = std::iter::once(nalgebra::Vector3::zeros())
            .chain(st.links.iter().map(|l| l.p()))
            .chain(std::iter::once(st.tool.p()))
            .collect();
        if points.iter().all(inside) {
            return;
        }
        let reach = points.iter().map(|p| p.norm()).fold(0.0, f64::max);
        let tool = st.tool.p();
        self.camera.target = nalgebra::Vector3::new(tool.x * 0.5, tool.y * 0.5, reach * 0.35);
        self.camera.yaw_rad = tool.y.atan2(tool.x) + 0.35;
        self.camera.distance_m = (2.2 * reach).max(1.35);
    }

    /// Projects the key points, the tool, its rotation rings and the reference path for
    /// picking, the overlays and the test hooks.
    pub fn locate(&mut self, model: &Model) {
        let vp = self.viewport();
        self.fit_robot(model);
        (self.key_points_px, self.tool_px) = picking::screen_points(&self.camera, &vp, model);
        self.robot_px = model.state.as_ref().map_or_else(Vec::new, |st| {
            std::iter::once(nalgebra::Vector3::zeros())
                .chain(st.links.iter().map(|l| l.p()))
                .chain(std::iter::once(st.tool.p()))
                .filter_map(|p| self.camera.project(&p, &vp))
                .collect()
        });
        self.rings = match (&model.state, model.selected) {
            (Some(st), None) if model.controls_enabled() => {
                rotate_handle::rings(&self.camera, &vp, &st.tool, &self.key_points_px)
            }
            _ => None,
        };
        self.reference_px = model.scenario.as_ref().map_or_else(Vec::new, |s| {
            s.reference
                .iter()
                .filter_map(|r| self.camera.project(&Vector3::from(r.position), &vp))
                .collect()
        });
        let blend = model.state.as_ref().and_then(|s| s.blend.as_ref());
        let on_screen = |p: Option<Vector3<f64>>| {
            p.and_then(|p| self.camera.project(&p, &vp))
                .unwrap_or((-1.0, -1.0))
        };
        self.set_vm_px = model
            .set
            .members
            .iter()
            .map(|m| {
                let s = blend.and_then(|b| b.guides.iter().find(|g| g.id == m.view.version.id));
                on_screen(s.and_then(|g| crate::model::position_at(&m.view, g.s)))
            })
            .collect();
        self.set_end_px = model
            .set
            .members
            .iter()
            .map(|m| on_screen(m.view.samples.last().map(|s| s.0)))
            .collect();
    }

    /// The constraint of the tool drag in progress.
    pub fn hand_constraint(&self) -> Option<Constraint> {
        match self.drag {
            Drag::Hand(g) => Some(g.constraint),
            _ => None,
        }
    }

    /// The ring being dragged and the angle turned so far, rad.
    pub fn rotating(&self) -> Option<(usize, f64)> {
        match self.drag {
            Drag::Rotate(g) => Some((g.ring, g.angle_rad())),
            _ => None,
        }
    }
}

/// A viewport covering `rect`.
pub fn viewport(rect: egui::Rect) -> Viewport {
    Viewport {
        x: rect.min.x,
        y: rect.min.y,
        w: rect.width(),
        h: rect.height(),
    }
}

#[cfg(target_arch = "wasm32")]
impl View3d {
    /// The pointer on the view in the rest of `ui` (camera, picking, gizmo, tool drag);
    /// returns the actions, to be applied before [`Self::paint`] (so that a selection or a
    /// preview shows in this frame).
    pub fn interact(&mut self, ui: &mut egui::Ui, model: &Model) -> Vec<crate::action::Action> {
        let rect = ui.available_rect_before_wrap();
        let response = ui.allocate_rect(rect, egui::Sense::click_and_drag());
        self.set_rect(rect);
        let now_s = ui.ctx().input(|i| i.time);
        let input = PointerInput::read(ui, &response);
        self.locate(model);
        let mut actions = Vec::new();
        let gizmo_on = model
            .selected_key_point()
            .filter(|_| model.controls_enabled());
        self.gizmo_shown = gizmo_on.is_some();
        let mut gizmo_hot = false;
        if let Some((i, kp)) = gizmo_on {
            let base = self.editing.map_or(kp, |(_, e)| e);
            let ppp = ui.ctx().pixels_per_point();
            let (hot, moved) = self.gizmo.update(
                &self.camera,
                rect,
                ppp,
                self.gizmo_kind,
                &base,
                &input,
                self.drag,
            );
            gizmo_hot = hot;
            if let Some(edited) = moved {
                actions.push(self.gizmo_moved(i, edited));
            }
        }
        actions.extend(self.handle_input(&input, gizmo_hot, model, now_s));
        actions
    }

    /// Draws the scene and the overlays where [`Self::interact`] ran; `scene_visible` false
    /// skips the 3D scene (`?scene_scale=0`).
    pub fn paint(&mut self, ui: &egui::Ui, model: &Model, scene_visible: bool) {
        let rect = self.rect;
        let now_s = ui.ctx().input(|i| i.time);
        self.triangles = paint::scene(ui, rect, &self.camera, model, now_s, scene_visible);
        let hover = ui.ctx().pointer_hover_pos().map(|p| (p.x, p.y));
        let overlays = overlays::Overlays {
            key_points_px: &self.key_points_px,
            selected: model.selected,
            gizmo: self.gizmo_shown.then(|| self.gizmo.mesh()),
            rings: self.rings.as_ref(),
            hot_ring: self.rotating().map(|(i, _)| i).or_else(|| {
                self.rings
                    .as_ref()
                    .and_then(|r| hover.and_then(|p| r.pick(p)).map(|(i, _)| i))
            }),
            rotating: self.rotating(),
            preview_error: model.preview.as_ref().and_then(|p| p.error.as_deref()),
            connection_lost: !model.connected && model.session_id.is_some() && !model.session_gone,
            hints: overlays::hints(model, self.drag),
        };
        self.labels_drawn = overlays::draw(&ui.painter_at(rect), rect, overlays);
    }
}
