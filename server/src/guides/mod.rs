//! Guides and their immutable versions as a domain (docs/architecture.md, "Domain"): create,
//! edit (move / insert / delete a key point, Sec. 7.2 refinement, Sec. 7.3 orientations,
//! revert), commit a new version, hot-swap it into the sessions that follow the guide, and a
//! cache of built splines per `(guide, version)`. Knows nothing of HTTP; returns
//! [`GuidesError`].
//!
//! Edits with a `base_version` fail with [`GuidesError::Conflict`] unless it is the latest;
//! edits without one apply to the latest version at commit time: they are serialized per
//! guide on this instance and retried when another writer (another instance) got there first.

mod cache;
mod error;
pub mod export;

pub use cache::{CACHE_KEY_POINTS, SplineCache};
pub use error::GuidesError;

use crate::compute::Compute;
use crate::control::ActiveGuide;
use crate::scenario::ScenarioDef;
use crate::session::{BuiltGuide, SessionManager};
use crate::storage::{NewVersion, Storage};
use std::collections::HashMap;
use std::sync::{Arc, Mutex, Weak};
use vguide_shared::edit::{DEFAULT_ALPHA, DEFAULT_ORIENTATION_INSERT_THRESHOLD_M};
use vguide_shared::protocol::{
    Change, GuideMetrics, GuideSamplePoint, GuideSamples, GuideSource, GuideSummary, GuideVersion,
    VersionSummary,
};
use vguide_shared::{GuideError, GuideSpec, KeyPoint, OrientationEdit, XSpline, quat};

/// Longest guide name, characters.
pub const MAX_NAME_CHARS: usize = 200;
/// Attempts of an edit without `base_version` when other writers keep winning.
const EDIT_ATTEMPTS: usize = 16;

/// One edit of a guide's key points (each makes a new version).
#[derive(Clone, Debug)]
pub enum Edit {
    /// Replace key point `index`.
    MoveKeyPoint { index: usize, key_point: KeyPoint },
    /// Insert a key point so that it becomes `index`.
    InsertKeyPoint { index: usize, key_point: KeyPoint },
    /// Delete key point `index`.
    DeleteKeyPoint { index: usize },
    /// Sec. 7.2 local refinement with a new portion.
    Refine {
        portion: Vec<KeyPoint>,
        alpha_1: Option<f64>,
        alpha_2: Option<f64>,
    },
    /// Sec. 7.3: orientations `[w, x, y, z]` taught at guide parameters s.
    TeachOrientations {
        taught: Vec<(f64, [f64; 4])>,
        insert_threshold_m: Option<f64>,
    },
    /// Make an earlier version's key points the latest.
    Revert { to_version: u32 },
}

/// Where an edit comes from, besides its content.
#[derive(Clone, Copy, Debug, Default)]
pub struct EditContext<'a> {
    /// Programming time to store with the version (teaching), s.
    pub programming_time_s: Option<f64>,
    /// A session that swaps the new version in itself (its teaching lock is held by the
    /// caller), so follower notification skips it.
    pub skip_session: Option<&'a str>,
}

/// The guides domain service.
pub struct Guides {
    storage: Arc<dyn Storage>,
    sessions: Arc<SessionManager>,
    cache: SplineCache,
    compute: Compute,
    write_locks: Mutex<HashMap<i64, Weak<tokio::sync::Mutex<()>>>>,
}

impl Guides {
    pub fn new(storage: Arc<dyn Storage>, sessions: Arc<SessionManager>, compute: Compute) -> Self {
        Self {
            storage,
            sessions,
            cache: SplineCache::default(),
            compute,
            write_locks: Mutex::new(HashMap::new()),
        }
    }

    /// The built-spline cache (metrics, tests).
    pub fn cache(&self) -> &SplineCache {
        &self.cache
    }

    /// The bounded blocking pool guide math runs on.
    pub fn compute(&self) -> &Compute {
        &self.compute
    }

    pub async fn list(&self) -> Result<Vec<GuideSummary>, GuidesError> {
        Ok(self.storage.list_guides().await?)
    }

    pub async fn list_versions(&self, id: i64) -> Result<Vec<VersionSummary>, GuidesError> {
        self.storage
            .list_versions(id)
            .await?
            .ok_or(GuidesError::NotFound { id })
    }

    /// The latest version of a guide.
    pub async fn latest(&self, id: i64) -> Result<GuideVersion, GuidesError> {
        self.storage
            .latest(id)
            .await?
            .ok_or(GuidesError::NotFound { id })
    }

    /// One version of a guide.
    pub async fn version(&self, id: i64, version: u32) -> Result<GuideVersion, GuidesError> {
        self.storage
            .version(id, version)
            .await?
            .ok_or(GuidesError::VersionNotFound { id, version })
    }

    /// A version, or the latest one.
    pub async fn version_or_latest(
        &self,
        id: i64,
        version: Option<u32>,
    ) -> Result<GuideVersion, GuidesError> {
        match version {
            Some(v) => self.version(id, v).await,
            None => self.latest(id).await,
        }
    }

    /// A version (or the latest) with its built spline. The latest is looked up by number
    /// first, so a cached guide costs one integer query, not a parse of its key points on
    /// an async worker (issue 12, finding 9).
    pub async fn load(&self, id: i64, version: Option<u32>) -> Result<BuiltGuide, GuidesError> {
        let number = match version {
            Some(v) => Some(v),
            None => self.storage.latest_version_number(id).await?,
        };
        if let Some(v) = number
            && let Some(b) = self.cache.get((id, v))
        {
            return Ok(b);
        }
        let v = match (number, version) {
            (Some(n), Some(_)) => self.version(id, n).await?,
            // Deleted between the two queries: gone, like a guide that never was.
            (Some(n), None) => self.version(id, n).await.map_err(|e| match e {
                GuidesError::VersionNotFound { .. } => GuidesError::NotFound { id },
                other => other,
            })?,
            (None, _) => return Err(GuidesError::NotFound { id }),
        };
        self.built(v).await
    }

    /// [`load`](Self::load) for a guide named in a request body: a missing guide or version
    /// is an invalid `field`.
    pub async fn load_named(
        &self,
        field: &str,
        id: i64,
        version: Option<u32>,
    ) -> Result<BuiltGuide, GuidesError> {
        self.load(id, version).await.map_err(|e| match e {
            GuidesError::NotFound { .. } | GuidesError::VersionNotFound { .. } => {
                GuidesError::invalid(field, e.to_string())
            }
            other => other,
        })
    }

    /// The built spline of a stored version (from the cache, else built once).
    pub async fn built(&self, v: GuideVersion) -> Result<BuiltGuide, GuidesError> {
        if let Some(b) = self.cache.get((v.id, v.version)) {
            return Ok(b);
        }
        let spec = v.spec();
        let spline = self.build(spec).await?;
        Ok(self.remember(v, spline))
    }

    /// Validates and builds a spec on the blocking pool.
    pub async fn build(&self, spec: GuideSpec) -> Result<XSpline, GuidesError> {
        self.compute
            .run(move || XSpline::new(&spec))
            .await
            .map_err(|e| GuidesError::Compute(e.0))?
            .map_err(GuidesError::from)
    }

    fn remember(&self, v: GuideVersion, spline: XSpline) -> BuiltGuide {
        let b = BuiltGuide {
            active: Arc::new(ActiveGuide {
                guide: v.guide_ref(),
                spline,
            }),
            version: Arc::new(v),
        };
        self.cache.insert(b.clone());
        b
    }

    /// Creates a guide (version 1) from key points.
    pub async fn create(
        &self,
        name: &str,
        spec: GuideSpec,
        source: GuideSource,
        programming_time_s: Option<f64>,
    ) -> Result<BuiltGuide, GuidesError> {
        let name = validate_name(name)?;
        let spline = self.build(spec).await?;
        let v = self
            .storage
            .create_guide(
                &name,
                NewVersion {
                    spec: spline.spec().clone(),
                    s_max: spline.s_max(),
                    change: Change::Created { source },
                    programming_time_s,
                },
            )
            .await?;
        Ok(self.remember(v, spline))
    }

    /// Deletes a guide and its versions; sessions keep the version they hold.
    pub async fn delete(&self, id: i64) -> Result<(), GuidesError> {
        let mut users: Vec<String> = self
            .sessions
            .with_guide(id)
            .iter()
            .map(|s| s.id.clone())
            .collect();
        if !users.is_empty() {
            users.sort();
            return Err(GuidesError::InUse {
                id,
                sessions: users,
            });
        }
        if !self.storage.delete_guide(id).await? {
            return Err(GuidesError::NotFound { id });
        }
        self.cache.forget(id);
        Ok(())
    }

    /// Applies `edit` to the latest version (a new version). With `base_version`, only if
    /// that is the latest; without, serialized with other edits of the guide and retried if
    /// another instance committed first.
    pub async fn edit(
        &self,
        id: i64,
        base_version: Option<u32>,
        edit: Edit,
    ) -> Result<BuiltGuide, GuidesError> {
        let lock = self.write_lock(id);
        let _serialized = lock.lock().await;
        let mut attempt = 0;
        loop {
            let latest = self.latest(id).await?;
            if let Some(b) = base_version
                && b != latest.version
            {
                return Err(GuidesError::Conflict {
                    id,
                    expected: b,
                    latest: latest.version,
                });
            }
            let base = self.built(latest).await?;
            match self
                .edit_from(&base, edit.clone(), EditContext::default())
                .await
            {
                Err(GuidesError::Conflict { .. })
                    if base_version.is_none() && attempt + 1 < EDIT_ATTEMPTS =>
                {
                    attempt += 1;
                }
                other => return other,
            }
        }
    }

    /// Applies `edit` to `base` and commits the result as `base.version + 1`
    /// ([`GuidesError::Conflict`] if that is taken).
    pub async fn edit_from(
        &self,
        base: &BuiltGuide,
        edit: Edit,
        ctx: EditContext<'_>,
    ) -> Result<BuiltGuide, GuidesError> {
        let (spec, change, reverted_time) = self.apply(base, edit).await?;
        let spline = self.build(spec).await?;
        self.commit(
            &base.version,
            spline,
            change,
            ctx.programming_time_s.or(reverted_time),
            ctx.skip_session,
        )
        .await
    }

    /// The new key points of an edit and what changed (and, for a revert, the target's
    /// programming time).
    async fn apply(
        &self,
        base: &BuiltGuide,
        edit: Edit,
    ) -> Result<(GuideSpec, Change, Option<f64>), GuidesError> {
        let spec = base.version.spec();
        Ok(match edit {
            Edit::MoveKeyPoint { index, key_point } => (
                spec.with_key_point_moved(index, key_point)
                    .map_err(body_field)?,
                Change::KeyPointMoved { index },
                None,
            ),
            Edit::InsertKeyPoint { index, key_point } => (
                spec.with_key_point_inserted(index, key_point)
                    .map_err(|e| match e {
                        GuideError::IndexOutOfRange { index, len } => GuidesError::invalid(
                            "index",
                            format!("must be within 0 ‥ {}, got {index}", len - 1),
                        ),
                        other => body_field(other),
                    })?,
                Change::KeyPointInserted { index },
                None,
            ),
            Edit::DeleteKeyPoint { index } => (
                spec.with_key_point_deleted(index)?,
                Change::KeyPointDeleted { index },
                None,
            ),
            Edit::Refine {
                portion,
                alpha_1,
                alpha_2,
            } => {
                let (a1, a2) = (
                    alpha_1.unwrap_or(DEFAULT_ALPHA),
                    alpha_2.unwrap_or(DEFAULT_ALPHA),
                );
                let active = base.active.clone();
                let n = portion.len();
                let (spec, report) = self
                    .compute
                    .run(move || vguide_shared::refine_positions(&active.spline, &portion, a1, a2))
                    .await
                    .map_err(|e| GuidesError::Compute(e.0))?
                    .map_err(|e| match e {
                        GuideError::InvalidParameter {
                            field: "portion",
                            reason,
                        } => GuidesError::invalid("portion", reason),
                        other => other.into(),
                    })?;
                let change = Change::Refined {
                    first_replaced: report.first_replaced,
                    last_replaced: report.last_replaced,
                    portion_points: n,
                    alpha_1: a1,
                    alpha_2: a2,
                };
                (spec, change, None)
            }
            Edit::TeachOrientations {
                taught,
                insert_threshold_m,
            } => {
                let threshold =
                    insert_threshold_m.unwrap_or(DEFAULT_ORIENTATION_INSERT_THRESHOLD_M);
                let (spec, edits) =
                    vguide_shared::teach_orientations(&base.active.spline, &taught, threshold)?;
                let inserted = edits
                    .iter()
                    .filter(|e| matches!(e, OrientationEdit::Inserted { .. }))
                    .count();
                let change = Change::OrientationTaught {
                    replaced: edits.len() - inserted,
                    inserted,
                };
                (spec, change, None)
            }
            Edit::Revert { to_version } => {
                let id = base.version.id;
                let target = self.storage.version(id, to_version).await?.ok_or_else(|| {
                    GuidesError::invalid(
                        "version",
                        format!("guide {id} has no version {to_version}"),
                    )
                })?;
                (
                    target.spec(),
                    Change::Reverted { to_version },
                    target.programming_time_s,
                )
            }
        })
    }

    /// Stores `spline` as version `base.version + 1` and hot-swaps it into the followers.
    pub async fn commit(
        &self,
        base: &GuideVersion,
        spline: XSpline,
        change: Change,
        programming_time_s: Option<f64>,
        skip_session: Option<&str>,
    ) -> Result<BuiltGuide, GuidesError> {
        let v = self
            .storage
            .append_version(
                base.id,
                base.version,
                NewVersion {
                    spec: spline.spec().clone(),
                    s_max: spline.s_max(),
                    change,
                    programming_time_s,
                },
            )
            .await?;
        let built = self.remember(v, spline);
        self.notify_followers(&built, skip_session).await;
        Ok(built)
    }

    /// Sessions attached to this guide and following its latest version get the new version
    /// (except `skip`, which swaps itself).
    pub async fn notify_followers(&self, v: &BuiltGuide, skip: Option<&str>) {
        for s in self.sessions.with_guide(v.version.id) {
            if Some(s.id.as_str()) == skip {
                continue;
            }
            let mut teach = s.teach.lock().await;
            if teach.set.is_some() {
                if let Err(e) = s.swap_into_set(&mut teach, v.clone(), true) {
                    tracing::warn!(session = %s.id, error = %e, "could not hot-swap a new guide version");
                }
                continue;
            }
            let newer = teach
                .guide
                .as_ref()
                .is_some_and(|g| g.version.version < v.version.version);
            if teach.follow_latest
                && newer
                && let Err(e) = s.attach(&mut teach, Some(v.clone()), true)
            {
                tracing::warn!(session = %s.id, error = %e, "could not hot-swap a new guide version");
            }
        }
    }

    /// X_vm(s) and J_s(s) at each s (validated by the caller to lie in [0, s_max]).
    pub async fn sample(
        &self,
        g: &BuiltGuide,
        s_values: Vec<f64>,
    ) -> Result<GuideSamples, GuidesError> {
        let active = g.active.clone();
        let samples = self
            .compute
            .run(move || {
                s_values
                    .iter()
                    .map(|&s| sample_point(&active.spline, s))
                    .collect()
            })
            .await
            .map_err(|e| GuidesError::Compute(e.0))?;
        Ok(GuideSamples {
            id: g.version.id,
            version: g.version.version,
            s_max: g.active.spline.s_max(),
            samples,
        })
    }

    /// Sec. 8.3 metrics of a guide version against a scenario's reference.
    pub async fn metrics(
        &self,
        g: &BuiltGuide,
        scenario: Arc<ScenarioDef>,
    ) -> Result<GuideMetrics, GuidesError> {
        let active = g.active.clone();
        let pt = g.version.programming_time_s;
        self.compute
            .run(move || scenario.metrics(&active.spline, pt))
            .await
            .map_err(|e| GuidesError::Compute(e.0))
    }

    fn write_lock(&self, id: i64) -> Arc<tokio::sync::Mutex<()>> {
        let mut locks = self.write_locks.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(l) = locks.get(&id).and_then(Weak::upgrade) {
            return l;
        }
        locks.retain(|_, w| w.strong_count() > 0);
        let l = Arc::new(tokio::sync::Mutex::new(()));
        locks.insert(id, Arc::downgrade(&l));
        l
    }
}

/// A guide name: trimmed, 1 ‥ [`MAX_NAME_CHARS`] characters, no control or bidirectional
/// formatting characters (they make names lie about themselves in lists).
pub fn validate_name(name: &str) -> Result<String, GuidesError> {
    let name = name.trim();
    let n = name.chars().count();
    if n == 0 || n > MAX_NAME_CHARS {
        return Err(GuidesError::invalid(
            "name",
            format!("must be 1 ‥ {MAX_NAME_CHARS} characters, got {n}"),
        ));
    }
    if let Some(c) = name.chars().find(|c| c.is_control() || is_bidi_control(*c)) {
        return Err(GuidesError::invalid(
            "name",
            format!(
                "must not contain control characters (found U+{:04X})",
                c as u32
            ),
        ));
    }
    Ok(name.to_string())
}

/// Unicode bidirectional formatting characters (Trojan Source, CVE-2021-42574).
fn is_bidi_control(c: char) -> bool {
    matches!(c, '\u{061C}' | '\u{200E}' | '\u{200F}' | '\u{202A}'..='\u{202E}' | '\u{2066}'..='\u{2069}')
}

/// Field paths of an edited key point refer to the request body (the key point itself).
fn body_field(e: GuideError) -> GuidesError {
    match e {
        GuideError::NonFinite { field, .. } => {
            GuidesError::invalid(field.to_string(), e.to_string())
        }
        GuideError::PositionOutOfRange { .. } => GuidesError::invalid("position", e.to_string()),
        GuideError::ZeroQuaternion { .. } | GuideError::NotUnitQuaternion { .. } => {
            GuidesError::invalid("orientation", e.to_string())
        }
        other => other.into(),
    }
}

/// X_vm(s) and J_s(s) as the wire has them (quaternion `[w, x, y, z]`).
pub(crate) fn sample_point(spline: &vguide_shared::XSpline, s: f64) -> GuideSamplePoint {
    let smp = spline.sample(s);
    GuideSamplePoint {
        s: smp.s,
        t: smp.t,
        position: smp.position.into(),
        orientation: quat::to_wxyz(&smp.orientation),
        jacobian: smp.jacobian.into(),
    }
}

#[cfg(test)]
mod tests {
    use super::validate_name;

    #[test]
    fn names() {
        assert_eq!(validate_name("  contour ").unwrap(), "contour");
        assert!(validate_name("").is_err());
        assert!(validate_name(&"€".repeat(200)).is_ok());
        assert!(validate_name(&"€".repeat(201)).is_err());
        assert!(validate_name("a\u{0}b").is_err());
        assert!(validate_name("a\u{202E}b").is_err());
    }
}
