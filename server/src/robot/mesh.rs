//! The robot's visual meshes for the viewer (docs/robots.md "Meshes"): every `<visual>` mesh
//! (STL, OBJ, COLLADA via `mesh-loader`) read once at startup, scaled and placed in its
//! moving link's frame, merged per (link, colour), reduced to [`TRIANGLE_BUDGET`] by vertex
//! clustering when larger, and encoded once ([`vguide_shared::robot_mesh`]) with an ETag.

use super::{RobotError, RobotModel, Shape};
use nalgebra::{Point3, Vector3};
use std::collections::HashMap;
use vguide_shared::robot_mesh::{MeshPart, RobotMeshes};

/// The most triangles a robot's meshes are sent with.
pub const TRIANGLE_BUDGET: usize = 300_000;

/// The encoded meshes of one robot and their ETag.
#[derive(Clone, Debug)]
pub struct MeshBlob {
    pub bytes: bytes::Bytes,
    /// Strong ETag (quoted), from the bytes' SHA-256.
    pub etag: String,
    /// Triangles sent, and before any reduction.
    pub triangles: usize,
    pub source_triangles: usize,
}

/// Reads every mesh visual of `model`; `None` if it has none.
pub fn load(model: &RobotModel) -> Result<Option<MeshBlob>, RobotError> {
    let loader = mesh_loader::Loader::default();
    let mut parts: HashMap<(usize, [u32; 4]), MeshPart> = HashMap::new();
    let mut order = Vec::new();
    for v in &model.visuals {
        let Shape::Mesh { path, scale } = &v.shape else {
            continue;
        };
        let scene = loader.load(path).map_err(|e| RobotError::Invalid {
            what: format!("link `{}` mesh {}", v.link, path.display()),
            reason: e.to_string(),
        })?;
        for (i, mesh) in scene.meshes.iter().enumerate() {
            // The mesh's own diffuse colour (a DAE material), else the URDF's.
            let rgba = scene
                .materials
                .get(i)
                .and_then(|m| m.color.diffuse)
                .unwrap_or(v.rgba);
            let key = (v.frame, rgba.map(f32::to_bits));
            let part = parts.entry(key).or_insert_with(|| {
                order.push(key);
                MeshPart {
                    link: v.frame as u32,
                    rgba,
                    ..MeshPart::default()
                }
            });
            let base = part.positions.len() as u32;
            part.positions.extend(mesh.vertices.iter().map(|p| {
                let local = Point3::new(
                    p[0] as f64 * scale[0],
                    p[1] as f64 * scale[1],
                    p[2] as f64 * scale[2],
                );
                let q = v.frame_from_shape * local;
                [q.x as f32, q.y as f32, q.z as f32]
            }));
            part.triangles.extend(
                mesh.faces
                    .iter()
                    .filter(|f| f.iter().all(|&k| (k as usize) < mesh.vertices.len()))
                    .map(|f| [base + f[0], base + f[1], base + f[2]]),
            );
        }
    }
    if order.is_empty() {
        return Ok(None);
    }
    let mut meshes = RobotMeshes {
        parts: order.iter().filter_map(|k| parts.remove(k)).collect(),
    };
    let source_triangles = meshes.triangle_count();
    reduce(&mut meshes, TRIANGLE_BUDGET);
    let bytes = meshes.encode();
    let etag = format!("\"{}\"", crate::storage::sha256_hex(&bytes));
    Ok(Some(MeshBlob {
        triangles: meshes.triangle_count(),
        source_triangles,
        bytes: bytes.into(),
        etag,
    }))
}

/// Vertex clustering: vertices in the same cube of side `cell_m` merge into their mean,
/// triangles that collapse are dropped.
fn cluster(part: &MeshPart, cell_m: f32) -> MeshPart {
    let mut cells: HashMap<[i32; 3], u32> = HashMap::new();
    let mut sums: Vec<(Vector3<f64>, f64)> = Vec::new();
    let remap: Vec<u32> = part
        .positions
        .iter()
        .map(|p| {
            let key = p.map(|c| (c / cell_m).floor() as i32);
            let id = *cells.entry(key).or_insert_with(|| {
                sums.push((Vector3::zeros(), 0.0));
                (sums.len() - 1) as u32
            });
            let s = &mut sums[id as usize];
            s.0 += Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64);
            s.1 += 1.0;
            id
        })
        .collect();
    let triangles = part
        .triangles
        .iter()
        .map(|t| t.map(|k| remap[k as usize]))
        .filter(|t| t[0] != t[1] && t[1] != t[2] && t[0] != t[2])
        .collect();
    MeshPart {
        link: part.link,
        rgba: part.rgba,
        positions: sums
            .iter()
            .map(|(s, n)| {
                let m = s / *n;
                [m.x as f32, m.y as f32, m.z as f32]
            })
            .collect(),
        triangles,
    }
}

/// Shrinks `meshes` to at most `budget` triangles with the finest clustering that fits
/// (cell sizes from 0.5 mm up, ×1.5 each try). Does nothing when they already fit.
pub fn reduce(meshes: &mut RobotMeshes, budget: usize) {
    if meshes.triangle_count() <= budget {
        return;
    }
    let mut cell = 0.0005f32;
    loop {
        let reduced: Vec<MeshPart> = meshes.parts.iter().map(|p| cluster(p, cell)).collect();
        let n: usize = reduced.iter().map(|p| p.triangles.len()).sum();
        if n <= budget || cell > 0.1 {
            meshes.parts = reduced;
            return;
        }
        cell *= 1.5;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A sphere-like blob of `n`² quads.
    fn grid(n: u32) -> MeshPart {
        let mut p = MeshPart::default();
        for i in 0..=n {
            for j in 0..=n {
                p.positions
                    .push([i as f32 / n as f32 * 0.1, j as f32 / n as f32 * 0.1, 0.0]);
            }
        }
        for i in 0..n {
            for j in 0..n {
                let a = i * (n + 1) + j;
                p.triangles.push([a, a + 1, a + n + 1]);
                p.triangles.push([a + 1, a + n + 2, a + n + 1]);
            }
        }
        p
    }

    #[test]
    fn reduction_meets_the_budget_and_keeps_the_extent() {
        let mut m = RobotMeshes {
            parts: vec![grid(300)],
        };
        assert_eq!(m.triangle_count(), 180_000);
        reduce(&mut m, 20_000);
        let n = m.triangle_count();
        assert!(n <= 20_000 && n > 2_000, "{n} triangles");
        let xs: Vec<f32> = m.parts[0].positions.iter().map(|p| p[0]).collect();
        let (lo, hi) = xs
            .iter()
            .fold((f32::MAX, f32::MIN), |(a, b), &x| (a.min(x), b.max(x)));
        assert!(lo < 0.002 && hi > 0.098, "extent {lo}..{hi}");
        // Indices stay valid.
        let bytes = m.encode();
        assert!(RobotMeshes::decode(&bytes).is_ok());
        // Already small: untouched.
        let mut small = RobotMeshes {
            parts: vec![grid(10)],
        };
        let before = small.clone();
        reduce(&mut small, 20_000);
        assert_eq!(small, before);
    }
}
