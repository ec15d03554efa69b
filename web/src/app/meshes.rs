//! Fetching the robot's visual meshes (docs/robots.md "Meshes"): once per (session,
//! `RobotDescription.meshes_url`), after a `hello`; the answer, decoded, goes in
//! `model.robot_meshes`. A failure is an alert, and the robot stays drawn by its fallback
//! shapes (the skeleton); it is not retried for that session and URL.

use super::AppState;
use crate::api::Failure;
use crate::model::{AlertLevel, RobotMeshSet};
use std::sync::Arc;
use vguide_shared::robot_mesh::RobotMeshes;

/// The last mesh request: which one, and for what.
#[derive(Clone, Debug, PartialEq)]
pub struct MeshFetch {
    /// Its number (in `Call::RobotMeshes`).
    pub id: u32,
    pub session: String,
    pub url: String,
    /// It was answered with an error (not asked again for this session and URL).
    pub failed: bool,
}

impl AppState {
    /// The session and mesh URL of the model's robot.
    fn meshes_wanted(&self) -> Option<(String, String)> {
        if !self.meshes_enabled {
            return None;
        }
        let session = self.model.session_id.clone()?;
        let url = self.model.robot.as_ref()?.meshes_url.clone()?;
        Some((session, url))
    }

    /// Asks for the robot's meshes unless they are loaded, asked for, or refused.
    pub(super) fn fetch_meshes(&mut self) {
        let Some((session, url)) = self.meshes_wanted() else {
            return;
        };
        if self
            .model
            .robot_meshes
            .as_ref()
            .is_some_and(|m| m.url == url)
        {
            return;
        }
        if let Some(f) = &self.meshes_fetch
            && f.session == session
            && f.url == url
        {
            return;
        }
        self.meshes_fetches = self.meshes_fetches.wrapping_add(1);
        let id = self.meshes_fetches;
        self.api.robot_meshes(&url, id);
        self.meshes_fetch = Some(MeshFetch {
            id,
            session,
            url,
            failed: false,
        });
    }

    /// The fetch `id` answered: kept if it is the latest one and still the model's robot's.
    /// The request is forgotten then, so that the same session opened again later (its model
    /// starts empty) asks again (the server's ETag makes that cheap).
    pub(super) fn on_meshes(&mut self, id: u32, meshes: RobotMeshes) {
        let Some(f) = self.current_fetch(id) else {
            return;
        };
        let url = f.url.clone();
        self.meshes_fetch = None;
        let set = RobotMeshSet::new(url, meshes);
        self.model.note(format!(
            "robot meshes: {} triangles in {} parts",
            set.triangles(),
            set.meshes.parts.len()
        ));
        self.model.robot_meshes = Some(Arc::new(set));
    }

    pub(super) fn on_meshes_failed(&mut self, id: u32, f: &Failure, now_s: f64) {
        if self.current_fetch(id).is_none() {
            return;
        }
        if let Some(fetch) = &mut self.meshes_fetch {
            fetch.failed = true;
        }
        self.model.alert(
            AlertLevel::Error,
            format!(
                "the robot's meshes did not load ({}: {}); it is drawn as its skeleton",
                f.status, f.message
            ),
            now_s,
        );
    }

    /// The request `id` if it is the latest and the model still wants what it asked for.
    fn current_fetch(&self, id: u32) -> Option<&MeshFetch> {
        let f = self.meshes_fetch.as_ref().filter(|f| f.id == id)?;
        let wanted = self.meshes_wanted()?;
        (wanted.0 == f.session && wanted.1 == f.url).then_some(f)
    }
}
