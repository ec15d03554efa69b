//! The 3D scene of a frame: built from the model (`scene.rs`) and handed to the renderer
//! (`render.rs`) as an egui paint callback.

use crate::camera::OrbitCamera;
use crate::model::Model;
use crate::render::{SceneCallback, SceneFrame};
use crate::robot_mesh::RobotFrame;
use crate::scene;
use eframe::egui_wgpu;
use std::sync::Arc;

/// Background of the scene (linear RGBA).
const CLEAR: [f64; 4] = [0.93, 0.94, 0.96, 1.0];

/// Builds the scene and, when `visible`, paints it on `rect`; returns its triangle count
/// (the robot's meshes included, drawn from their own buffer: `robot_mesh.rs`).
pub fn scene(
    ui: &egui::Ui,
    rect: egui::Rect,
    camera: &OrbitCamera,
    model: &Model,
    now_s: f64,
    visible: bool,
) -> usize {
    let sc = scene::build(model, now_s);
    let robot = RobotFrame::of(model);
    let triangles = sc.opaque.triangles()
        + sc.transparent.triangles()
        + robot.as_ref().map_or(0, |r| r.meshes.triangles());
    let mut mesh = sc.opaque;
    let opaque_indices = mesh.indices.len() as u32;
    mesh.append(&sc.transparent);
    let aspect = super::viewport(rect).aspect();
    let clip_from_world = camera.projection_wgpu(aspect) * camera.view();
    let clip_from_world: nalgebra::Matrix4<f32> = clip_from_world.cast();
    let ppp = ui.ctx().pixels_per_point();
    let frame = SceneFrame {
        mesh,
        opaque_indices,
        view_proj: clip_from_world.into(),
        size_px: [
            (rect.width() * ppp).round() as u32,
            (rect.height() * ppp).round() as u32,
        ],
        clear: CLEAR,
        robot,
    };
    if visible {
        ui.painter().add(egui_wgpu::Callback::new_paint_callback(
            rect,
            SceneCallback {
                frame: Arc::new(frame),
            },
        ));
    }
    triangles
}
