//! The robot's visual meshes as the GPU draws them (docs/robots.md "Meshes"): the decoded
//! `vguide_shared::robot_mesh::RobotMeshes` expanded once, when uploaded, into unshared,
//! flat-shaded vertices that carry their link's index, and the world_from_link matrices
//! written every frame from the state's `links`. The vertex shader moves each vertex by its
//! link's matrix (`render/robot.rs`), so a frame costs the CPU 8 matrices, not 300k triangles.

use crate::model::{Model, RobotMeshSet};
use nalgebra::{Isometry3, Matrix4, Translation3, UnitQuaternion, Vector3};
use std::sync::Arc;
use vguide_shared::protocol::WirePose;
use vguide_shared::robot_mesh::RobotMeshes;

/// Link frames the robot pipeline knows: the fixed base (0) and up to 7 moving links.
pub const MAX_LINKS: usize = 8;

/// world_from_link of link 0 ‥ 7, column-major (the robot pipeline's uniform buffer).
pub type LinkMatrices = [[[f32; 4]; 4]; MAX_LINKS];

/// One vertex of a robot mesh: 24 bytes, so that 300k triangles (900k vertices) stay near
/// 22 MB.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C)]
#[cfg_attr(target_arch = "wasm32", derive(bytemuck::Pod, bytemuck::Zeroable))]
pub struct RobotVertex {
    /// In the link's frame, m.
    pub position: [f32; 3],
    /// The face's unit normal in the link's frame, as snorm8 (`Snorm8x4`, w = 0).
    pub normal: [i8; 4],
    /// Linear RGB as unorm8 (`Unorm8x4`), alpha 255: robot meshes are drawn opaque.
    pub color: [u8; 4],
    /// 0 = the fixed base, i = moving link i (`SessionState.links[i − 1]`).
    pub link: u32,
}

impl RobotVertex {
    /// The normal as floats (what the shader reads).
    pub fn normal_f32(&self) -> Vector3<f32> {
        let n = self.normal.map(|c| (f32::from(c) / 127.0).max(-1.0));
        Vector3::new(n[0], n[1], n[2])
    }
}

fn snorm8(x: f32) -> i8 {
    (x.clamp(-1.0, 1.0) * 127.0).round() as i8
}

fn unorm8(x: f32) -> u8 {
    (x.clamp(0.0, 1.0) * 255.0).round() as u8
}

/// Every triangle of `meshes` as three vertices of its own with the face's normal (flat
/// shading), its part's colour and its link. Degenerate triangles (no area: nothing to draw),
/// triangles with an index past their part's vertices and parts of a link past
/// [`MAX_LINKS`] are left out.
pub fn flat_vertices(meshes: &RobotMeshes) -> Vec<RobotVertex> {
    let mut out = Vec::with_capacity(3 * meshes.triangle_count());
    for part in &meshes.parts {
        if part.link as usize >= MAX_LINKS {
            continue;
        }
        let [r, g, b, _] = part.rgba.map(unorm8);
        let color = [r, g, b, 255];
        for t in &part.triangles {
            let Some(corners) = t
                .iter()
                .map(|&i| part.positions.get(i as usize).copied())
                .collect::<Option<Vec<_>>>()
            else {
                continue;
            };
            let [a, b, c] = [0, 1, 2].map(|k| Vector3::from(corners[k]));
            let n = (b - a).cross(&(c - a));
            let len = n.norm();
            if !(len.is_finite() && len > 0.0) {
                continue;
            }
            let n = n / len;
            let normal = [snorm8(n.x), snorm8(n.y), snorm8(n.z), 0];
            out.extend(corners.iter().map(|&position| RobotVertex {
                position,
                normal,
                color,
                link: part.link,
            }));
        }
    }
    out
}

/// world_from_link of the base (identity) and of each moving link of `links` (the state's);
/// a link the state does not have gets the zero matrix, which collapses its triangles to a
/// point (not drawn).
pub fn link_matrices(links: &[WirePose]) -> LinkMatrices {
    let mut m = [[[0.0; 4]; 4]; MAX_LINKS];
    m[0] = Matrix4::<f32>::identity().into();
    for (slot, pose) in m.iter_mut().skip(1).zip(links) {
        let iso = Isometry3::from_parts(
            Translation3::from(pose.p()),
            UnitQuaternion::from_quaternion(pose.q()),
        );
        *slot = iso.to_homogeneous().cast::<f32>().into();
    }
    m
}

/// What the renderer needs to draw the robot's meshes in one frame.
#[derive(Clone, Debug)]
pub struct RobotFrame {
    /// The mesh set (uploaded when its generation changes).
    pub meshes: Arc<RobotMeshSet>,
    pub links: LinkMatrices,
}

impl RobotFrame {
    /// The robot of `model`, when its meshes are loaded and a state frame says where its
    /// links are.
    pub fn of(model: &Model) -> Option<Self> {
        let meshes = model.robot_meshes.clone()?;
        let st = model.state.as_ref()?;
        Some(Self {
            meshes,
            links: link_matrices(&st.links),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::fixtures;
    use vguide_shared::KeyPoint;
    use vguide_shared::robot_mesh::MeshPart;

    /// A unit tetrahedron on link 2 plus a degenerate triangle, and a triangle on the base.
    fn sample() -> RobotMeshes {
        RobotMeshes {
            parts: vec![
                MeshPart {
                    link: 2,
                    rgba: [1.0, 0.5, 0.0, 0.3],
                    positions: vec![
                        [0.0, 0.0, 0.0],
                        [1.0, 0.0, 0.0],
                        [0.0, 1.0, 0.0],
                        [0.0, 0.0, 1.0],
                        [2.0, 0.0, 0.0],
                    ],
                    triangles: vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3], [0, 1, 4]],
                },
                MeshPart {
                    link: 0,
                    rgba: [0.2, 0.2, 0.2, 1.0],
                    positions: vec![[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.0, 0.1, 0.0]],
                    triangles: vec![[0, 1, 2]],
                },
                // A link the pipeline has no matrix for.
                MeshPart {
                    link: 9,
                    rgba: [1.0; 4],
                    positions: vec![[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.0, 0.1, 0.0]],
                    triangles: vec![[0, 1, 2]],
                },
            ],
        }
    }

    #[test]
    fn flat_vertices_are_three_per_triangle_with_unit_face_normals_and_their_link() {
        let m = sample();
        let v = flat_vertices(&m);
        // 4 faces of the tetrahedron and the base's triangle; the degenerate one (0, 1, 4 on
        // a line) and link 9 are left out.
        assert_eq!(v.len(), 3 * 5);
        assert_eq!(std::mem::size_of::<RobotVertex>(), 24);
        for tri in v.chunks(3) {
            let p = tri
                .iter()
                .map(|x| Vector3::from(x.position))
                .collect::<Vec<_>>();
            let n = tri[0].normal_f32();
            assert!((n.norm() - 1.0).abs() < 0.01, "{n}");
            assert!(
                tri.iter()
                    .all(|x| x.normal == tri[0].normal && x.link == tri[0].link)
            );
            for e in [p[1] - p[0], p[2] - p[0]] {
                assert!(n.dot(&e.normalize()).abs() < 0.01, "{n} · {e}");
            }
            // Counter-clockwise seen from outside: the normal points away from the
            // tetrahedron's centre (for the base's triangle, +z).
            let centre = if tri[0].link == 2 {
                Vector3::repeat(0.25)
            } else {
                Vector3::new(0.03, 0.03, -1.0)
            };
            assert!(n.dot(&(p[0] - centre)) > 0.0);
        }
        assert!(
            v[..12]
                .iter()
                .all(|x| x.link == 2 && x.color == [255, 128, 0, 255])
        );
        assert!(
            v[12..]
                .iter()
                .all(|x| x.link == 0 && x.color == [51, 51, 51, 255])
        );
        // The slanted face (1, 2, 3) has the normal (1, 1, 1)/√3.
        let slanted = v[9].normal_f32();
        assert!((slanted - Vector3::repeat(1.0 / 3f32.sqrt())).norm() < 0.01);
        // Positions stay in the link's frame.
        assert_eq!(v[0].position, [0.0, 0.0, 0.0]);
        assert_eq!(v[1].position, [0.0, 1.0, 0.0]);
    }

    #[test]
    fn link_matrices_are_the_states_links_after_the_identity_of_the_base() {
        let mut st = fixtures::state([0.4, 0.0, 0.3]);
        // Link 1 turned 90° about z and lifted; link 2 shifted along x.
        let h = std::f64::consts::FRAC_1_SQRT_2;
        st.links = vec![
            KeyPoint {
                position: [0.0, 0.0, 0.1],
                orientation: [h, 0.0, 0.0, h],
            },
            KeyPoint {
                position: [0.5, 0.0, 0.0],
                orientation: [1.0, 0.0, 0.0, 0.0],
            },
        ];
        let m = link_matrices(&st.links);
        let mat = |i: usize| Matrix4::from(m[i]);
        assert_eq!(mat(0), Matrix4::identity());
        // Link 1 maps its x axis to world y, its origin to (0, 0, 0.1).
        let x = mat(1) * nalgebra::Vector4::new(1.0, 0.0, 0.0, 1.0);
        assert!(
            (x - nalgebra::Vector4::new(0.0, 1.0, 0.1, 1.0)).norm() < 1e-6,
            "{x}"
        );
        assert_eq!(mat(2).column(3), nalgebra::Vector4::new(0.5, 0.0, 0.0, 1.0));
        // Links the state does not have: zero (not drawn).
        assert!((3..MAX_LINKS).all(|i| mat(i) == Matrix4::zeros()));
        // A frame needs both the meshes and a state.
        let mut model = fixtures::operator();
        assert!(RobotFrame::of(&model).is_none());
        model.robot_meshes = Some(Arc::new(RobotMeshSet::new("/m".into(), sample())));
        model.state = Some(st);
        let f = RobotFrame::of(&model).unwrap();
        assert_eq!(f.links, m);
        model.state = None;
        assert!(RobotFrame::of(&model).is_none());
    }
}
