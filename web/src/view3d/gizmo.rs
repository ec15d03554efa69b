//! The key point gizmo: transform-gizmo 0.9 (core) fed with egui's pointer and drawn with
//! egui's painter (README: `transform-gizmo-egui` has no egui 0.37 release).

use super::{Drag, GizmoKind, PointerInput};
use crate::camera::{OrbitCamera, Viewport};
use nalgebra::{Matrix4, UnitQuaternion, Vector3};
use transform_gizmo::math::Transform;
use transform_gizmo::{
    EnumSet, Gizmo, GizmoConfig, GizmoInteraction, GizmoMode, GizmoOrientation, mint,
};
use vguide_shared::KeyPoint;

#[derive(Default)]
pub struct KeyPointGizmo {
    gizmo: Gizmo,
}

impl KeyPointGizmo {
    /// Updates the gizmo on `base` (the key point, or its edit in progress) for this frame's
    /// input; returns whether the pointer is on the gizmo, and the key point it moved to.
    pub fn update(
        &mut self,
        camera: &OrbitCamera,
        rect: egui::Rect,
        pixels_per_point: f32,
        kind: GizmoKind,
        base: &KeyPoint,
        input: &PointerInput,
        drag: Drag,
    ) -> (bool, Option<KeyPoint>) {
        self.gizmo
            .update_config(config(camera, rect, pixels_per_point, kind));
        let cursor = input.pos.unwrap_or((0.0, 0.0));
        let dragging = drag == Drag::Gizmo;
        let hot = (input.pos.is_some() && self.gizmo.pick_preview(cursor)) || dragging;
        let idle = drag == Drag::None;
        let interaction = GizmoInteraction {
            cursor_pos: cursor,
            hovered: (input.hovered || input.dragged) && (hot || dragging),
            drag_started: input.primary_pressed && hot && idle,
            dragging: input.primary_down && (dragging || (hot && idle)),
        };
        let moved = self
            .gizmo
            .update(interaction, &[target(base)])
            .and_then(|(_, transforms)| transforms.first().map(key_point));
        (hot, moved)
    }

    /// The gizmo's triangles for egui's painter.
    pub fn mesh(&self) -> egui::Mesh {
        let data = self.gizmo.draw();
        let mut m = egui::Mesh::default();
        for (p, c) in data.vertices.iter().zip(&data.colors) {
            m.vertices.push(egui::epaint::Vertex {
                pos: egui::Pos2::new(p[0], p[1]),
                uv: egui::epaint::WHITE_UV,
                color: egui::Rgba::from_rgba_premultiplied(c[0], c[1], c[2], c[3]).into(),
            });
        }
        m.indices = data.indices;
        m
    }
}

fn modes(kind: GizmoKind) -> EnumSet<GizmoMode> {
    match kind {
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
            GizmoMode::RotateX | GizmoMode::RotateY | GizmoMode::RotateZ | GizmoMode::RotateView
        }
    }
}

fn config(camera: &OrbitCamera, rect: egui::Rect, ppp: f32, kind: GizmoKind) -> GizmoConfig {
    let vp: Viewport = super::viewport(rect);
    GizmoConfig {
        view_matrix: row_major(&camera.view()),
        projection_matrix: row_major(&camera.projection_gl(vp.aspect())),
        viewport: transform_gizmo::Rect::from_min_max(
            transform_gizmo::math::Pos2::new(rect.min.x, rect.min.y),
            transform_gizmo::math::Pos2::new(rect.max.x, rect.max.y),
        ),
        modes: modes(kind),
        orientation: GizmoOrientation::Global,
        pixels_per_point: ppp,
        ..Default::default()
    }
}

/// world_from_key_point as the gizmo's transform.
fn target(kp: &KeyPoint) -> Transform {
    let p = kp.p();
    let q = UnitQuaternion::from_quaternion(kp.q());
    Transform::from_scale_rotation_translation(
        mint::Vector3 {
            x: 1.0,
            y: 1.0,
            z: 1.0,
        },
        mint::Quaternion {
            v: mint::Vector3 {
                x: q.i,
                y: q.j,
                z: q.k,
            },
            s: q.w,
        },
        mint::Vector3 {
            x: p.x,
            y: p.y,
            z: p.z,
        },
    )
}

/// The key point at the gizmo's transform.
fn key_point(t: &Transform) -> KeyPoint {
    let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
        t.rotation.s,
        t.rotation.v.x,
        t.rotation.v.y,
        t.rotation.v.z,
    ));
    KeyPoint::new(
        Vector3::new(t.translation.x, t.translation.y, t.translation.z),
        *q.quaternion(),
    )
}

fn row_major(m: &Matrix4<f64>) -> mint::RowMatrix4<f64> {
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
