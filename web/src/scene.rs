//! Builds the 3D scene's meshes from the [`Model`]: floor grid, board and reference path,
//! robot links, tool and VM frames with the spring between them (coloured by force), the guide
//! tube with orientation markers, key points, recorded points, the operator's hand, the edit
//! preview and the fading ghost of the previous version. The robot's meshes are not here:
//! they stay on the GPU (`robot_mesh.rs`).

use crate::mesh::Mesh;
use crate::model::readout::surface_below;
use crate::model::{GuideView, MEMBER_COLORS, Model, position_at};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use vguide_shared::KeyPoint;
use vguide_shared::quat;

pub const GUIDE_COLOR: [f32; 4] = [0.15, 0.45, 0.95, 1.0];
pub const PREVIEW_COLOR: [f32; 4] = [1.0, 0.55, 0.1, 1.0];
pub const KEY_COLOR: [f32; 4] = [0.98, 0.85, 0.2, 1.0];
pub const SELECTED_COLOR: [f32; 4] = [0.95, 0.2, 0.85, 1.0];
pub const RECORDED_COLOR: [f32; 4] = [0.9, 0.15, 0.15, 1.0];
pub const HAND_COLOR: [f32; 4] = [0.1, 0.8, 0.45, 1.0];
pub const REFERENCE_COLOR: [f32; 4] = [0.1, 0.55, 0.2, 1.0];
/// The side of the contour part, from the path down to the board.
pub const PART_COLOR: [f32; 4] = [0.85, 0.72, 0.5, 0.55];
pub const DROP_LINE_COLOR: [f32; 4] = [0.15, 0.15, 0.2, 1.0];
pub const SHADOW_COLOR: [f32; 4] = [0.05, 0.05, 0.1, 0.45];
/// Recorded points drawn as spheres at most; beyond, a line with every k-th sphere.
const RECORDED_SPHERES_MAX: usize = 60;

/// Key point sphere radius, m (also the picking radius in the world).
pub const KEY_RADIUS_M: f64 = 0.008;

/// Opaque and transparent triangles of one frame.
#[derive(Default)]
pub struct Scene {
    pub opaque: Mesh,
    pub transparent: Mesh,
}

fn pose(kp: &KeyPoint) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::from(kp.p()),
        UnitQuaternion::from_quaternion(kp.q()),
    )
}

/// Green (0 N) → yellow → red (≥ `full_n`).
pub fn force_color(f_n: f64, full_n: f64) -> [f32; 4] {
    let x = (f_n / full_n).clamp(0.0, 1.0) as f32;
    if x < 0.5 {
        [2.0 * x, 0.8, 0.15, 1.0]
    } else {
        [1.0, 0.8 * (2.0 - 2.0 * x), 0.15, 1.0]
    }
}

fn guide_tube(mesh: &mut Mesh, g: &GuideView, color: [f32; 4], radius: f64, markers: bool) {
    let pts: Vec<Vector3<f64>> = g.samples.iter().map(|s| s.0).collect();
    mesh.add_tube(&pts, &[color], radius, 8);
    if markers && pts.len() > 1 {
        // An orientation marker (the tool z axis) about every 2.5 cm.
        let mut acc = 0.0;
        for (i, w) in g.samples.windows(2).enumerate() {
            acc += (w[1].0 - w[0].0).norm();
            if acc >= 0.025 || i == 0 {
                acc = 0.0;
                let (p, q) = &g.samples[i];
                let z = quat::rotate(q, &Vector3::z());
                mesh.add_arrow(
                    p,
                    &(-z * 0.03),
                    0.0012,
                    [color[0] * 0.7, color[1] * 0.7, color[2], color[3]],
                );
                let x = quat::rotate(q, &Vector3::x());
                mesh.add_cylinder_between(
                    p,
                    &(p + x * 0.012),
                    0.001,
                    [0.9, 0.25, 0.25, color[3]],
                    6,
                    false,
                );
            }
        }
    }
}

/// Everything drawn for `model` at viewer time `now_s`.
pub fn build(model: &Model, now_s: f64) -> Scene {
    let mut sc = Scene::default();
    let o = &mut sc.opaque;
    o.add_grid(1.0, 0.1, 0.0008, [0.72, 0.74, 0.78, 1.0]);
    // Scenario: board and reference path.
    if let Some(s) = &model.scenario {
        let b = &s.board;
        let bp = Isometry3::from_parts(
            Translation3::from(Vector3::from(b.center)),
            UnitQuaternion::from_quaternion(quat::from_wxyz(b.orientation)),
        );
        o.add_box(&bp, b.size_m, [0.76, 0.6, 0.42, 1.0]);
        let pts: Vec<_> = s
            .reference
            .iter()
            .map(|r| Vector3::from(r.position))
            .collect();
        o.add_tube(&pts, &[REFERENCE_COLOR], 0.0015, 6);
        // The part's edge below the path, down to the board: where the path is in depth.
        let board_top = b.center[2] + b.size_m[2] / 2.0;
        sc.transparent.add_curtain(&pts, board_top, PART_COLOR);
    }
    // Robot: its primitive shapes here; its meshes, once loaded, are drawn by their own
    // pipeline (`robot_mesh.rs`, docs/robots.md "Meshes") and replace the fallback shapes.
    if let (Some(robot), Some(st)) = (&model.robot, &model.state) {
        let meshes = model.robot_meshes.is_some();
        for shape in robot.shapes.iter().filter(|s| !(s.fallback && meshes)) {
            let frame = if shape.link == 0 {
                Isometry3::identity()
            } else {
                match st.links.get(shape.link - 1) {
                    Some(l) => pose(l),
                    None => continue,
                }
            };
            let p = frame * pose(&shape.origin);
            let c = shape.rgba;
            match shape.shape.as_str() {
                "box" => o.add_box(&p, shape.size_m, c),
                "cylinder" => o.add_cylinder(&p, shape.size_m[0], shape.size_m[1], c, 20),
                _ => o.add_sphere(&p.translation.vector, shape.size_m[0], c, 10, 16),
            }
        }
        // Tool: a stylus from the flange to the TCP, and its frame.
        let tool = pose(&st.tool);
        if let Some(l6) = st.links.last() {
            o.add_cylinder_between(
                &pose(l6).translation.vector,
                &tool.translation.vector,
                0.006,
                [0.3, 0.3, 0.32, 1.0],
                12,
                true,
            );
        }
        o.add_frame(&tool, 0.06, 0.0025, 1.0);
        drop_line(&mut sc, model, &tool.translation.vector);
        let o = &mut sc.opaque;
        // Virtual mechanism and the spring to the tool, coloured by the guide's force.
        if let Some(vm) = &st.vm {
            let vmp = Isometry3::from_parts(
                Translation3::from(Vector3::from(vm.position)),
                UnitQuaternion::from_quaternion(quat::from_wxyz(vm.orientation)),
            );
            sc.transparent.add_frame(&vmp, 0.045, 0.002, 0.55);
            let f = Vector3::new(st.force[0], st.force[1], st.force[2]).norm();
            o.add_cylinder_between(
                &vmp.translation.vector,
                &tool.translation.vector,
                0.002,
                force_color(f, 30.0),
                8,
                false,
            );
            o.add_sphere(&vmp.translation.vector, 0.004, force_color(f, 30.0), 8, 12);
        }
        // The operator's hand and its spring.
        if let Some(h) = &st.operator.hand_pose {
            let hp = Vector3::from(h.position);
            o.add_sphere(&hp, 0.012, HAND_COLOR, 10, 16);
            o.add_cylinder_between(&hp, &tool.translation.vector, 0.0015, HAND_COLOR, 8, false);
        }
        // Recorded points of the recording in progress (continuous samples as a line).
        if let Some(r) = &st.recording {
            let n = r.points.len();
            let every = n.div_ceil(RECORDED_SPHERES_MAX).max(1);
            if every > 1 {
                let pts: Vec<_> = r.points.iter().map(|kp| kp.p()).collect();
                o.add_tube(&pts, &[RECORDED_COLOR], 0.0015, 6);
            }
            for kp in r.points.iter().step_by(every) {
                o.add_sphere(&kp.p(), 0.005, RECORDED_COLOR, 8, 12);
            }
        }
    }
    // Guide, preview, ghost.
    if model.set.is_active() {
        guide_set(&mut sc, model);
    }
    let o = &mut sc.opaque;
    match (&model.preview, &model.guide) {
        _ if model.set.is_active() => {}
        (Some(p), Some(g)) => {
            guide_tube(o, p, PREVIEW_COLOR, 0.003, true);
            guide_tube(
                &mut sc.transparent,
                g,
                [GUIDE_COLOR[0], GUIDE_COLOR[1], GUIDE_COLOR[2], 0.35],
                0.0025,
                false,
            );
        }
        (None, Some(g)) => guide_tube(o, g, GUIDE_COLOR, 0.003, true),
        _ => {}
    }
    let alpha = model.ghost_alpha(now_s);
    if alpha > 0.0
        && let Some((ghost, _)) = &model.ghost
    {
        guide_tube(
            &mut sc.transparent,
            ghost,
            [0.55, 0.55, 0.6, 0.6 * alpha],
            0.0028,
            false,
        );
    }
    let shown = model.preview.as_ref().or(model.guide.as_ref());
    if let Some(g) = shown {
        for (i, kp) in g.version.key_points.iter().enumerate() {
            let sel = model.selected == Some(i);
            let c = if sel { SELECTED_COLOR } else { KEY_COLOR };
            o.add_sphere(
                &kp.p(),
                if sel {
                    KEY_RADIUS_M * 1.3
                } else {
                    KEY_RADIUS_M
                },
                c,
                10,
                16,
            );
        }
    }
    sc
}

/// docs/blending.md "State": every guide of the set in its colour, the followed one solid
/// with its orientation markers and the others faint by weight (α = 0.2 + 0.6·w), and the
/// virtual mechanisms of the others at their s_i, joined to the tool while they pull.
/// The edited member is drawn as the viewer has it (its newest version; its preview while a
/// gizmo drags one of its key points).
fn guide_set(sc: &mut Scene, model: &Model) {
    let blend = model.state.as_ref().and_then(|s| s.blend.as_ref());
    let tool = model
        .state
        .as_ref()
        .map(|s| pose(&s.tool).translation.vector);
    let edited = model.guide.as_ref().map(|g| g.version.id);
    for (i, m) in model.set.members.iter().enumerate() {
        let id = m.view.version.id;
        let view = match &model.guide {
            Some(g) if Some(id) == edited => g,
            _ => &m.view,
        };
        let status = blend.and_then(|b| b.guides.iter().find(|g| g.id == id));
        let followed = blend.map_or(i == 0, |b| {
            b.guides.get(b.followed).is_some_and(|g| g.id == id)
        });
        let w = status.map_or(0.0, |g| g.weight) as f32;
        let c = MEMBER_COLORS[i % MEMBER_COLORS.len()];
        if Some(id) == edited
            && let Some(p) = &model.preview
        {
            guide_tube(&mut sc.opaque, p, PREVIEW_COLOR, 0.003, true);
            guide_tube(
                &mut sc.transparent,
                view,
                [c[0], c[1], c[2], 0.35],
                0.0025,
                false,
            );
        } else if followed {
            guide_tube(&mut sc.opaque, view, [c[0], c[1], c[2], 1.0], 0.003, true);
        } else {
            let alpha = 0.2 + 0.6 * w;
            guide_tube(
                &mut sc.transparent,
                view,
                [c[0], c[1], c[2], alpha],
                0.0025,
                false,
            );
        }
        // The followed guide's VM is the state's `vm`, drawn with the robot.
        if !followed
            && let Some(g) = status
            && let Some(p) = position_at(view, g.s)
        {
            let col = [c[0], c[1], c[2], 0.35 + 0.65 * w];
            sc.transparent.add_sphere(&p, 0.0035, col, 8, 12);
            if let Some(t) = tool
                && w > 0.05
            {
                sc.transparent
                    .add_cylinder_between(&p, &t, 0.0012, col, 6, false);
            }
        }
    }
}

/// The depth cue of the TCP: a vertical line down to the surface below it (the board in a
/// scenario, else the floor) and a shadow there.
fn drop_line(sc: &mut Scene, model: &Model, tcp: &Vector3<f64>) {
    let board = model.scenario.as_ref().map(|s| &s.board);
    let z = surface_below(board, tcp);
    if tcp.z <= z {
        return;
    }
    let foot = Vector3::new(tcp.x, tcp.y, z);
    sc.opaque
        .add_cylinder_between(tcp, &foot, 0.0008, DROP_LINE_COLOR, 6, false);
    // Just above the surface, so that it is not hidden in it.
    let lifted = foot + Vector3::new(0.0, 0.0, 0.0008);
    sc.transparent.add_disc(&lifted, 0.009, SHADOW_COLOR, 24);
    sc.opaque.add_disc(&lifted, 0.0015, DROP_LINE_COLOR, 8);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::fixtures;

    #[test]
    fn an_empty_model_draws_the_grid_only_and_forces_map_to_colours() {
        let sc = build(&Model::default(), 0.0);
        assert!(sc.opaque.triangles() > 0);
        assert_eq!(sc.transparent.triangles(), 0);
        assert_eq!(force_color(0.0, 30.0)[0], 0.0);
        assert_eq!(force_color(60.0, 30.0), [1.0, 0.0, 0.15, 1.0]);
    }

    /// Vertices of `mesh` with this colour.
    fn coloured(mesh: &Mesh, c: [f32; 4]) -> Vec<Vector3<f64>> {
        mesh.vertices
            .iter()
            .filter(|v| v.color == c)
            .map(|v| Vector3::new(v.position[0], v.position[1], v.position[2]).cast())
            .collect()
    }

    #[test]
    fn the_tool_has_a_drop_line_and_shadow_on_the_board_and_the_board_is_under_the_path() {
        let mut m = fixtures::operator();
        m.robot = Some(vguide_shared::protocol::RobotDescription {
            name: "r".into(),
            dof: 6,
            joint_names: Vec::new(),
            shapes: Vec::new(),
            tcp_in_last_link: KeyPoint {
                position: [0.0; 3],
                orientation: [1.0, 0.0, 0.0, 0.0],
            },
            meshes_url: None,
        });
        m.scenario = Some(fixtures::scenario());
        let sc = build(&m, 0.0);
        // The drop line runs from the TCP (0.45, 0.1, 0.3) down to the board's top (0.10 m).
        let line = coloured(&sc.opaque, DROP_LINE_COLOR);
        assert!(!line.is_empty());
        let zs = line.iter().map(|p| p.z);
        let (lo, hi) = zs.fold((f64::INFINITY, 0.0f64), |(a, b), z| (a.min(z), b.max(z)));
        assert!(
            (lo - 0.1).abs() < 1e-3 && (hi - 0.3).abs() < 1e-3,
            "{lo} {hi}"
        );
        assert!(
            line.iter()
                .all(|p| (p.x - 0.45).abs() < 0.003 && (p.y - 0.1).abs() < 0.003)
        );
        let shadow = coloured(&sc.transparent, SHADOW_COLOR);
        assert!(shadow.iter().all(|p| (p.z - 0.1008).abs() < 1e-6));
        // The part's side hangs from the path down to the board.
        let part = coloured(&sc.transparent, PART_COLOR);
        assert!(part.iter().all(|p| (0.0999..=0.1201).contains(&p.z)));
        // The board is drawn where the scenario puts it (centre 0.45, 0.1).
        let board = coloured(&sc.opaque, [0.76, 0.6, 0.42, 1.0]);
        let c = board.iter().sum::<Vector3<f64>>() / board.len() as f64;
        assert!((c - Vector3::new(0.45, 0.1, 0.09)).norm() < 1e-6, "{c}");
        // Off the board, the line goes to the floor.
        m.state.as_mut().unwrap().tool.position = [0.9, 0.5, 0.3];
        let sc = build(&m, 0.0);
        let lo = coloured(&sc.opaque, DROP_LINE_COLOR)
            .iter()
            .map(|p| p.z)
            .fold(f64::INFINITY, f64::min);
        assert!(lo.abs() < 1e-3);
    }

    #[test]
    fn fallback_shapes_are_hidden_once_the_meshes_are_loaded_and_primitives_stay() {
        use crate::model::RobotMeshSet;
        use std::sync::Arc;
        use vguide_shared::protocol::{RobotDescription, RobotShape};
        let at_origin = KeyPoint {
            position: [0.0; 3],
            orientation: [1.0, 0.0, 0.0, 0.0],
        };
        let shape = |fallback: bool, rgba: [f32; 4]| RobotShape {
            link: 1,
            origin: at_origin,
            shape: "sphere".into(),
            size_m: [0.05, 0.0, 0.0],
            rgba,
            fallback,
        };
        let (skeleton, primitive) = ([0.1, 0.2, 0.3, 1.0], [0.3, 0.2, 0.1, 1.0]);
        let mut m = fixtures::operator();
        m.robot = Some(RobotDescription {
            name: "r".into(),
            dof: 6,
            joint_names: Vec::new(),
            shapes: vec![shape(true, skeleton), shape(false, primitive)],
            tcp_in_last_link: at_origin,
            meshes_url: Some("/api/v1/robots/r/meshes".into()),
        });
        m.state.as_mut().unwrap().links = vec![at_origin; 6];
        let sc = build(&m, 0.0);
        assert!(!coloured(&sc.opaque, skeleton).is_empty());
        assert!(!coloured(&sc.opaque, primitive).is_empty());
        m.robot_meshes = Some(Arc::new(RobotMeshSet::new(
            "/api/v1/robots/r/meshes".into(),
            Default::default(),
        )));
        let sc = build(&m, 0.0);
        assert!(coloured(&sc.opaque, skeleton).is_empty());
        assert!(!coloured(&sc.opaque, primitive).is_empty());
    }
}
