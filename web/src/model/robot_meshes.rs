//! The robot's visual meshes as the model keeps them (docs/robots.md "Meshes"): decoded once
//! per (session, `RobotDescription.meshes_url`), shared with the renderer through an `Arc`,
//! and told apart by a generation number so that the GPU uploads a set once.

use std::fmt;
use std::sync::atomic::{AtomicU64, Ordering};
use vguide_shared::robot_mesh::RobotMeshes;

/// Generations handed out so far (unique in the page, never reused).
static GENERATIONS: AtomicU64 = AtomicU64::new(0);

/// A decoded mesh set and where it came from.
pub struct RobotMeshSet {
    /// Unique per loaded set: the renderer uploads when it changes.
    pub generation: u64,
    /// The `meshes_url` it was fetched from.
    pub url: String,
    pub meshes: RobotMeshes,
}

impl RobotMeshSet {
    pub fn new(url: String, meshes: RobotMeshes) -> Self {
        Self {
            generation: GENERATIONS.fetch_add(1, Ordering::Relaxed) + 1,
            url,
            meshes,
        }
    }

    pub fn triangles(&self) -> usize {
        self.meshes.triangle_count()
    }
}

/// Short: the model's `Debug` must not print 300k triangles.
impl fmt::Debug for RobotMeshSet {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("RobotMeshSet")
            .field("generation", &self.generation)
            .field("url", &self.url)
            .field("parts", &self.meshes.parts.len())
            .field("triangles", &self.triangles())
            .finish()
    }
}
