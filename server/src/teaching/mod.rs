//! The teaching workflow (paper Sec. 7.4 and 8; docs/architecture.md, "Domain"), shared by
//! REST and WebSocket:
//!
//! - **phase 1 / One Shot** (`free`): each record adds the tool pose as a key point; finish
//!   builds a guide (a new guide, or a new version of the session's guide);
//! - **phase 2** (`guided_translation` on a guide): each record teaches the tool orientation
//!   at the current s_vm (Sec. 7.3); finish makes the 6D version;
//! - **refinement** (`soft`): records (on demand or sampled continuously) form a new portion;
//!   finish applies Sec. 7.2.
//!
//! Finish hot-swaps the new version into the session and stores the programming time (first
//! record → finish, session time) with it. Recordings are stored, finished or cancelled.

mod error;

pub use error::TeachError;

use crate::guides::{Edit, EditContext, Guides};
use crate::rt::Command;
use crate::session::{BuiltGuide, MIN_RECORD_SPACING_M, Recording, Session, Teach};
use crate::storage::{RecordingRow, Storage};
use std::sync::Arc;
use vguide_shared::GuideSpec;
use vguide_shared::guide::{DEFAULT_LEVER_ARM_M, coupled_distance};
use vguide_shared::protocol::{
    ClusterDecision, ClusterOutcome, FinishReply, FinishRequest, GuideDistance, GuideSource, Mode,
    RecordRequest, RecordingKind, RecordingState,
};

/// The teaching domain service.
pub struct Teaching {
    guides: Arc<Guides>,
    storage: Arc<dyn Storage>,
    libraries: Arc<crate::library::Libraries>,
}

/// What a record in `mode` records, when the request does not say.
fn kind_for(mode: Mode) -> Result<RecordingKind, TeachError> {
    match mode {
        Mode::Free => Ok(RecordingKind::KeyPoints),
        Mode::GuidedTranslation => Ok(RecordingKind::Orientation),
        Mode::Soft => Ok(RecordingKind::Portion),
        Mode::Guided => Err(TeachError::WrongMode),
    }
}

/// A continuous sampling period, validated.
fn sample_period(kind: RecordingKind, p: Option<f64>) -> Result<Option<f64>, TeachError> {
    match p {
        Some(_) if kind == RecordingKind::Orientation => Err(TeachError::InvalidInput {
            field: "sample_period_s",
            reason: "orientations are taught on demand, not sampled".into(),
        }),
        Some(p) if !(p.is_finite() && (0.001..=10.0).contains(&p)) => {
            Err(TeachError::InvalidInput {
                field: "sample_period_s",
                reason: format!("must be within 0.001 ‥ 10 s, got {p}"),
            })
        }
        other => Ok(other),
    }
}

impl Teaching {
    pub fn new(
        guides: Arc<Guides>,
        storage: Arc<dyn Storage>,
        libraries: Arc<crate::library::Libraries>,
    ) -> Self {
        Self {
            guides,
            storage,
            libraries,
        }
    }

    /// Attaches a guide version (`None` detaches; `follow`: follow its new versions);
    /// refused while a recording is in progress.
    pub async fn attach(
        &self,
        s: &Session,
        guide: Option<BuiltGuide>,
        follow: bool,
    ) -> Result<(), TeachError> {
        let mut teach = s.teach.lock().await;
        if teach.recording.is_some() {
            return Err(TeachError::GuideChangeDuringRecording);
        }
        s.attach(&mut teach, guide, follow)?;
        Ok(())
    }

    /// Attaches a guide set (docs/blending.md); refused while a recording is in progress.
    pub async fn attach_set(
        &self,
        s: &Session,
        set: crate::session::GuideSetState,
    ) -> Result<(), TeachError> {
        let mut teach = s.teach.lock().await;
        if teach.recording.is_some() {
            return Err(TeachError::GuideChangeDuringRecording);
        }
        s.attach_set(&mut teach, set)?;
        Ok(())
    }

    /// The record button: validates everything first (a rejected record changes nothing),
    /// then records the tool pose or starts continuous sampling.
    pub async fn record(
        &self,
        s: &Session,
        req: RecordRequest,
    ) -> Result<RecordingState, TeachError> {
        s.absorb_samples().await;
        let mut teach = s.teach.lock().await;
        let snap = s.snapshot();
        let kind = match (req.kind, &teach.recording) {
            (Some(k), _) => k,
            (None, Some(r)) => r.kind,
            (None, None) => kind_for(snap.mode)?,
        };
        if let Some(r) = &teach.recording
            && r.kind != kind
        {
            return Err(TeachError::RecordingInProgress { kind: r.kind });
        }
        if teach.recording.is_none()
            && let Some(set) = &teach.set
            && let Some(m) = snap.guide.and_then(|g| set.member(g.id))
        {
            // docs/blending.md "Teaching": a recording refines the guide the operator follows
            // when it starts.
            let followed = m.guide.clone();
            s.refresh_metrics(Some(&followed));
            teach.guide = Some(followed);
        }
        if matches!(kind, RecordingKind::Orientation | RecordingKind::Portion)
            && teach.guide.is_none()
        {
            return Err(TeachError::NoGuide);
        }
        let period = sample_period(kind, req.sample_period_s)?;
        let tool = snap.tool_pose();
        let s_vm = match (period, kind) {
            (None, RecordingKind::Orientation) => {
                Some(snap.vm.ok_or(TeachError::NoVirtualMechanism)?.s)
            }
            _ => None,
        };
        if period.is_none()
            && kind != RecordingKind::Orientation
            && let Some(last) = teach.recording.as_ref().and_then(|r| r.points.last())
            && coupled_distance(last, &tool, teach.lever_arm_m()) < MIN_RECORD_SPACING_M
        {
            return Err(TeachError::TooClose {
                spacing_mm: MIN_RECORD_SPACING_M * 1e3,
            });
        }
        if let Some(p) = period {
            s.send(Command::StartSampling {
                period_ticks: (p * 1000.0).round() as u32,
            })?;
        }
        let rec = teach.recording.get_or_insert_with(|| Recording::new(kind));
        match period {
            Some(p) => {
                rec.sample_period_s = Some(p);
                rec.sampling = true;
            }
            None => {
                if let Some(sv) = s_vm {
                    rec.s.push(sv);
                }
                rec.points.push(tool);
            }
        }
        if rec.started_at_s.is_none() {
            rec.started_at_s = Some(snap.time_s);
        }
        let view = rec.view();
        s.publish_recording(&teach);
        Ok(view)
    }

    /// Stops continuous sampling and keeps the recording (finish it, or `record` with a
    /// period to sample again).
    pub async fn stop_sampling(&self, s: &Session) -> Result<RecordingState, TeachError> {
        s.absorb_samples().await;
        let mut teach = s.teach.lock().await;
        if !teach.recording.as_ref().is_some_and(|r| r.sampling) {
            return Err(TeachError::NotSampling);
        }
        halt_sampling(s, &mut teach)?;
        s.publish_recording(&teach);
        teach
            .recording
            .as_ref()
            .map(Recording::view)
            .ok_or(TeachError::NotSampling)
    }

    /// The operator let go of the tool: continuous sampling stops (so it does not record the
    /// arm settling); the recording stays.
    pub async fn released(&self, s: &Session) -> Result<(), TeachError> {
        let sampling = s
            .teach
            .lock()
            .await
            .recording
            .as_ref()
            .is_some_and(|r| r.sampling);
        if sampling {
            self.stop_sampling(s).await?;
        }
        Ok(())
    }

    /// Cancel: the recording is stored as cancelled and dropped.
    pub async fn cancel(&self, s: &Session) -> Result<(), TeachError> {
        s.absorb_samples().await;
        let mut teach = s.teach.lock().await;
        halt_sampling(s, &mut teach)?;
        let rec = teach.recording.take().ok_or(TeachError::NoRecording)?;
        let time_s = s.snapshot().time_s;
        s.publish_recording(&teach);
        drop(teach);
        self.store(s, rec, time_s, None).await
    }

    /// Finish: build or refine the guide, store the version with its programming time,
    /// hot-swap it into this session, store the recording.
    pub async fn finish(&self, s: &Session, req: FinishRequest) -> Result<FinishReply, TeachError> {
        // Over REST and WebSocket alike: a session created without the API token may not
        // write guides (issue 12 finding 3).
        if !s.guide_writer {
            return Err(crate::auth::AuthError::SessionNotGuideWriter.into());
        }
        s.absorb_samples().await;
        let mut teach = s.teach.lock().await;
        halt_sampling(s, &mut teach)?;
        let time_s = s.snapshot().time_s;
        let lever = teach.lever_arm_m();
        let rec = teach.recording.clone().ok_or(TeachError::NoRecording)?;
        if rec.points.is_empty() {
            return Err(TeachError::EmptyRecording);
        }
        let ctx = EditContext {
            programming_time_s: rec.started_at_s.map(|t0| time_s - t0),
            skip_session: Some(&s.id),
        };
        let mut cluster = None;
        let made = match (req.library, rec.kind) {
            (Some(library), _) => {
                let (made, outcome) = self.cluster(library, &rec, lever, &req, ctx).await?;
                cluster = Some(outcome);
                made
            }
            (None, RecordingKind::KeyPoints) => {
                self.finish_key_points(&teach, &rec, &req, ctx).await?
            }
            (None, RecordingKind::Orientation) => {
                let base = teach.guide.clone().ok_or(TeachError::NoGuide)?;
                let taught = rec
                    .s
                    .iter()
                    .zip(&rec.points)
                    .map(|(&sv, kp)| (sv.clamp(0.0, base.version.s_max), kp.orientation))
                    .collect();
                let edit = Edit::TeachOrientations {
                    taught,
                    insert_threshold_m: req.insert_threshold_m,
                };
                self.guides.edit_from(&base, edit, ctx).await?
            }
            (None, RecordingKind::Portion) => {
                let base = teach.guide.clone().ok_or(TeachError::NoGuide)?;
                let edit = Edit::Refine {
                    portion: rec.key_points(lever),
                    alpha_1: req.alpha,
                    alpha_2: req.alpha,
                };
                self.guides.edit_from(&base, edit, ctx).await?
            }
        };
        // Hot-swap the new version into this session (followers got it already; this also
        // covers a new guide and a session pinned to a version).
        if teach.set.is_some() && s.swap_into_set(&mut teach, made.clone(), false)? {
            // A member's new version, or a new guide that joined the set.
        } else if teach.guide.as_ref().map(BuiltGuide::key) != Some(made.key()) {
            let follow = teach.follow_latest
                || teach
                    .guide
                    .as_ref()
                    .is_none_or(|g| g.version.id != made.version.id);
            s.attach(&mut teach, Some(made.clone()), follow)?;
        }
        teach.recording = None;
        s.publish_recording(&teach);
        drop(teach);
        self.store(s, rec, time_s, Some(made.key())).await?;
        if let Some(c) = &cluster {
            s.publish_clustered(made.version.guide_ref(), c.clone());
        }
        Ok(FinishReply {
            version: (*made.version).clone(),
            cluster,
        })
    }

    /// docs/blending.md "Libraries": the demonstration against every guide of the library
    /// (mean L-weighted distance after projection). Under the library's threshold the nearest
    /// guide gets a version refined by the demonstration (Sec. 7.2); over it (or in an empty
    /// library) the demonstration becomes a new guide of the library.
    async fn cluster(
        &self,
        library: i64,
        rec: &Recording,
        lever: f64,
        req: &FinishRequest,
        ctx: EditContext<'_>,
    ) -> Result<(BuiltGuide, ClusterOutcome), TeachError> {
        // A library the body names that does not exist is the body's fault: 422 `library`.
        let lib = self.libraries.get_named("library", library).await?;
        let key_points = rec.key_points(lever);
        if key_points.len() < 2 {
            return Err(TeachError::TooFewKeyPoints {
                got: key_points.len(),
                need: 2,
            });
        }
        let mut scored = Vec::with_capacity(lib.guides.len());
        for &id in &lib.guides {
            let g = self.guides.load(id, None).await?;
            let (demo, active) = (rec.points.clone(), g.active.clone());
            let d = self
                .guides
                .compute()
                .run(move || crate::library::demonstration_distance_m(&demo, &active.spline))
                .await
                .map_err(|e| crate::guides::GuidesError::Compute(e.0))?;
            scored.push((d, g));
        }
        scored.sort_by(|a, b| a.0.total_cmp(&b.0));
        let distances = scored
            .iter()
            .map(|(d, g)| GuideDistance {
                id: g.version.id,
                version: g.version.version,
                distance_m: *d,
            })
            .collect();
        let t = lib.merge_threshold_m;
        let mm = |m: f64| m * 1e3;
        let (made, decision, reason) = match scored.first() {
            Some((d, nearest)) if *d <= t => {
                let edit = Edit::Refine {
                    portion: key_points,
                    alpha_1: req.alpha,
                    alpha_2: req.alpha,
                };
                let made = self.guides.edit_from(nearest, edit, ctx).await?;
                let why = format!(
                    "guide {} is {:.1} mm from the demonstration, within the {:.1} mm threshold: refined",
                    nearest.version.id,
                    mm(*d),
                    mm(t)
                );
                (made, ClusterDecision::Merged, why)
            }
            nearest => {
                let why = match nearest {
                    Some((d, g)) => format!(
                        "the nearest guide, {}, is {:.1} mm from the demonstration, over the {:.1} mm threshold: a new guide",
                        g.version.id,
                        mm(*d),
                        mm(t)
                    ),
                    None => "the library has no guides: a new guide".to_string(),
                };
                let name = req
                    .name
                    .as_deref()
                    .map(str::trim)
                    .filter(|n| !n.is_empty())
                    .map(str::to_string)
                    .unwrap_or_else(|| format!("{} {}", lib.name, lib.guides.len() + 1));
                let spec = GuideSpec {
                    key_points,
                    lever_arm_m: req.lever_arm_m.unwrap_or(DEFAULT_LEVER_ARM_M),
                    parameterization: req.parameterization.unwrap_or_default(),
                };
                let made = self
                    .guides
                    .create(&name, spec, GuideSource::Recording, ctx.programming_time_s)
                    .await?;
                self.libraries.add_guide(library, made.version.id).await?;
                (made, ClusterDecision::NewGuide, why)
            }
        };
        Ok((
            made,
            ClusterOutcome {
                library,
                decision,
                merge_threshold_m: t,
                distances,
                reason,
            },
        ))
    }

    /// Phase 1: a new guide, or a new version of the session's guide.
    async fn finish_key_points(
        &self,
        teach: &Teach,
        rec: &Recording,
        req: &FinishRequest,
        ctx: EditContext<'_>,
    ) -> Result<BuiltGuide, TeachError> {
        let key_points = rec.key_points(teach.lever_arm_m());
        if key_points.len() < 2 {
            return Err(TeachError::TooFewKeyPoints {
                got: key_points.len(),
                need: 2,
            });
        }
        let base = teach.guide.as_ref().filter(|_| !req.new_guide);
        let n = key_points.len();
        let spec = GuideSpec {
            key_points,
            lever_arm_m: req
                .lever_arm_m
                .or(base.map(|b| b.version.lever_arm_m))
                .unwrap_or(DEFAULT_LEVER_ARM_M),
            parameterization: req
                .parameterization
                .or(base.map(|b| b.version.parameterization))
                .unwrap_or_default(),
        };
        match base {
            Some(b) => {
                let spline = self.guides.build(spec).await?;
                let change = vguide_shared::protocol::Change::Recorded { key_points: n };
                Ok(self
                    .guides
                    .commit(
                        &b.version,
                        spline,
                        change,
                        ctx.programming_time_s,
                        ctx.skip_session,
                    )
                    .await?)
            }
            None => {
                let name = req
                    .name
                    .as_deref()
                    .map(str::trim)
                    .filter(|n| !n.is_empty())
                    .map(str::to_string)
                    .unwrap_or_else(|| format!("recording {}", crate::storage::now_rfc3339()));
                Ok(self
                    .guides
                    .create(&name, spec, GuideSource::Recording, ctx.programming_time_s)
                    .await?)
            }
        }
    }

    /// Stores a finished (with the version it made) or cancelled recording.
    async fn store(
        &self,
        s: &Session,
        rec: Recording,
        finished_at_s: f64,
        made: Option<(i64, u32)>,
    ) -> Result<(), TeachError> {
        self.storage
            .save_recording(RecordingRow {
                session_id: s.id.clone(),
                kind: rec.kind,
                points: rec.points,
                s: rec.s,
                started_at_s: rec.started_at_s,
                finished_at_s: Some(finished_at_s),
                finished: made.is_some(),
                guide: made,
            })
            .await?;
        Ok(())
    }
}

/// Stops continuous sampling if it runs and moves the samples taken since the last absorb
/// into the recording.
fn halt_sampling(s: &Session, teach: &mut Teach) -> Result<(), TeachError> {
    let lever = teach.lever_arm_m();
    let Some(rec) = teach.recording.as_mut() else {
        return Ok(());
    };
    if rec.sampling {
        s.send(Command::StopSampling)?;
        rec.sampling = false;
    }
    let mut late = Vec::new();
    s.shared.drain_samples(&mut late);
    rec.extend_samples(&late, lever, s.snapshot().time_s);
    Ok(())
}
