//! Libraries of guides (docs/blending.md "Libraries"): named sets of guides for one task, and
//! the distance that decides whether a new demonstration refines a library guide or becomes
//! a new one. Knows nothing of HTTP.

use crate::storage::{LibraryRow, NewLibrary, Storage, StorageError};
use std::sync::Arc;
use vguide_shared::protocol::{Library, LibraryRequest};
use vguide_shared::{KeyPoint, XSpline};

/// Most guides in one library.
pub const MAX_LIBRARY_GUIDES: usize = 64;
/// Longest library name, characters.
pub const MAX_LIBRARY_NAME: usize = 200;

/// A library call failed.
#[derive(Debug, thiserror::Error)]
pub enum LibraryError {
    #[error("library {id} not found")]
    NotFound { id: i64 },
    /// An input is out of range; `field` names it.
    #[error("{field}: {reason}")]
    InvalidInput { field: String, reason: String },
    #[error(transparent)]
    Storage(#[from] StorageError),
}

impl LibraryError {
    fn invalid(field: impl Into<String>, reason: impl Into<String>) -> Self {
        Self::InvalidInput {
            field: field.into(),
            reason: reason.into(),
        }
    }
}

/// The libraries of one store.
pub struct Libraries {
    storage: Arc<dyn Storage>,
}

impl Libraries {
    pub fn new(storage: Arc<dyn Storage>) -> Self {
        Self { storage }
    }

    /// Checks a request: name, threshold, distinct guides that exist.
    async fn validate(&self, req: &LibraryRequest) -> Result<String, LibraryError> {
        let name = req.name.trim();
        if name.is_empty() || name.chars().count() > MAX_LIBRARY_NAME {
            return Err(LibraryError::invalid(
                "name",
                format!("1 to {MAX_LIBRARY_NAME} characters"),
            ));
        }
        if !(req.merge_threshold_m.is_finite() && req.merge_threshold_m > 0.0) {
            return Err(LibraryError::invalid(
                "merge_threshold_m",
                "must be a finite number > 0 (m)",
            ));
        }
        if req.guides.len() > MAX_LIBRARY_GUIDES {
            return Err(LibraryError::invalid(
                "guides",
                format!("at most {MAX_LIBRARY_GUIDES} guides"),
            ));
        }
        for (i, &id) in req.guides.iter().enumerate() {
            if req.guides[..i].contains(&id) {
                return Err(LibraryError::invalid(
                    format!("guides[{i}]"),
                    format!("guide {id} is listed twice"),
                ));
            }
            if self.storage.latest_version_number(id).await?.is_none() {
                return Err(LibraryError::invalid(
                    format!("guides[{i}]"),
                    format!("guide {id} not found"),
                ));
            }
        }
        Ok(name.to_string())
    }

    /// A stored row as the API shows it: guides deleted since are left out.
    async fn shown(&self, row: LibraryRow) -> Result<Library, LibraryError> {
        let mut guides = Vec::with_capacity(row.guides.len());
        for id in row.guides {
            if self.storage.latest_version_number(id).await?.is_some() {
                guides.push(id);
            }
        }
        Ok(Library {
            id: row.id,
            name: row.name,
            guides,
            merge_threshold_m: row.merge_threshold_m,
            created_at: row.created_at,
            updated_at: row.updated_at,
        })
    }

    pub async fn create(&self, req: &LibraryRequest) -> Result<Library, LibraryError> {
        let name = self.validate(req).await?;
        let row = self
            .storage
            .create_library(NewLibrary {
                name: &name,
                guides: &req.guides,
                merge_threshold_m: req.merge_threshold_m,
            })
            .await?;
        self.shown(row).await
    }

    pub async fn get(&self, id: i64) -> Result<Library, LibraryError> {
        let row = self
            .storage
            .library(id)
            .await?
            .ok_or(LibraryError::NotFound { id })?;
        self.shown(row).await
    }

    /// [`Self::get`] for a library a request body names in `field`: one that does not exist
    /// is the body's fault (invalid input naming the field), not a missing resource.
    pub async fn get_named(&self, field: &str, id: i64) -> Result<Library, LibraryError> {
        self.get(id).await.map_err(|e| match e {
            LibraryError::NotFound { id } => LibraryError::InvalidInput {
                field: field.into(),
                reason: format!("library {id} not found"),
            },
            other => other,
        })
    }

    pub async fn list(&self) -> Result<Vec<Library>, LibraryError> {
        let mut out = Vec::new();
        for row in self.storage.list_libraries().await? {
            out.push(self.shown(row).await?);
        }
        Ok(out)
    }

    /// Replaces name, guides and threshold.
    pub async fn update(&self, id: i64, req: &LibraryRequest) -> Result<Library, LibraryError> {
        let name = self.validate(req).await?;
        let row = self
            .storage
            .update_library(
                id,
                NewLibrary {
                    name: &name,
                    guides: &req.guides,
                    merge_threshold_m: req.merge_threshold_m,
                },
            )
            .await?
            .ok_or(LibraryError::NotFound { id })?;
        self.shown(row).await
    }

    /// Deletes the library (its guides stay).
    pub async fn delete(&self, id: i64) -> Result<(), LibraryError> {
        if self.storage.delete_library(id).await? {
            Ok(())
        } else {
            Err(LibraryError::NotFound { id })
        }
    }

    /// Adds a guide to a library (a demonstration that became a new guide).
    pub async fn add_guide(&self, id: i64, guide: i64) -> Result<Library, LibraryError> {
        let lib = self.get(id).await?;
        let mut guides = lib.guides;
        if !guides.contains(&guide) {
            guides.push(guide);
        }
        let row = self
            .storage
            .update_library(
                id,
                NewLibrary {
                    name: &lib.name,
                    guides: &guides,
                    merge_threshold_m: lib.merge_threshold_m,
                },
            )
            .await?
            .ok_or(LibraryError::NotFound { id })?;
        self.shown(row).await
    }
}

/// docs/blending.md "Libraries": the distance of a demonstration to a guide, the mean over the
/// demonstration's points of the L-weighted distance to their (global) projection onto the
/// guide, √(|p − p_g(s*)|² + L²·θ²) with L the guide's lever arm. 0 for an empty
/// demonstration.
pub fn demonstration_distance_m(demo: &[KeyPoint], guide: &XSpline) -> f64 {
    if demo.is_empty() {
        return 0.0;
    }
    let sum: f64 = demo
        .iter()
        .map(|kp| guide.project_global(&kp.p(), &kp.q()).distance_m)
        .sum();
    sum / demo.len() as f64
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;
    use vguide_shared::GuideSpec;
    use vguide_shared::quat::Quat;

    fn line(y: f64) -> Vec<KeyPoint> {
        (0..5)
            .map(|i| {
                KeyPoint::new(
                    Vector3::new(0.4 + 0.05 * i as f64, y, 0.3),
                    Quat::identity(),
                )
            })
            .collect()
    }

    #[test]
    fn the_distance_is_the_mean_offset_of_the_demonstration() {
        let g = XSpline::new(&GuideSpec::new(line(0.0))).unwrap();
        assert!(demonstration_distance_m(&line(0.0), &g) < 1e-9);
        let d = demonstration_distance_m(&line(0.015), &g);
        assert!((d - 0.015).abs() < 1e-6, "{d}");
        assert_eq!(demonstration_distance_m(&[], &g), 0.0);
    }
}
