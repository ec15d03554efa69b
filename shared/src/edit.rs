//! Guide editing (paper Sec. 7): every operation takes `&self` and returns a new spec, so the
//! old guide (an immutable version) is never touched.

use crate::guide::{GuideError, GuideSpec, KeyPoint, validate_key_point};
use crate::quat::{self, Quat};
use crate::xspline::XSpline;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Default α_1 = α_2 of the refinement radii r_k = α_k·|d_k| (Sec. 7.2). With α = 3 the base
/// guide is blended back over three times the size of the correction, which keeps the new
/// portion's ends tangent-continuous in practice; the paper leaves α to the user.
pub const DEFAULT_ALPHA: f64 = 3.0;
/// Default threshold (m, in s) of Sec. 7.3: a taught orientation replaces the closest key
/// point's orientation when that key point is within this distance in s, else it inserts one.
pub const DEFAULT_ORIENTATION_INSERT_THRESHOLD_M: f64 = 0.01;

/// Sec. 7.2 blending function: f(x) = x⁴ − 2x² + 1 for |x| ≤ 1, else 0.
#[inline]
pub fn blend(x: f64) -> f64 {
    if x.abs() <= 1.0 {
        let x2 = x * x;
        x2 * x2 - 2.0 * x2 + 1.0
    } else {
        0.0
    }
}

impl GuideSpec {
    fn with_key_points(&self, key_points: Vec<KeyPoint>) -> Result<GuideSpec, GuideError> {
        GuideSpec {
            key_points,
            lever_arm_m: self.lever_arm_m,
            parameterization: self.parameterization,
        }
        .validated()
    }

    fn check_index(&self, index: usize, len: usize) -> Result<(), GuideError> {
        if index >= len {
            Err(GuideError::IndexOutOfRange { index, len })
        } else {
            Ok(())
        }
    }

    /// Replaces key point `index`.
    pub fn with_key_point_moved(
        &self,
        index: usize,
        key_point: KeyPoint,
    ) -> Result<GuideSpec, GuideError> {
        self.check_index(index, self.key_points.len())?;
        let mut kps = self.key_points.clone();
        kps[index] = validate_key_point(index, &key_point)?;
        self.with_key_points(kps)
    }

    /// Inserts a key point so that it becomes key point `index` (0 ≤ index ≤ N).
    pub fn with_key_point_inserted(
        &self,
        index: usize,
        key_point: KeyPoint,
    ) -> Result<GuideSpec, GuideError> {
        self.check_index(index, self.key_points.len() + 1)?;
        let mut kps = self.key_points.clone();
        kps.insert(index, validate_key_point(index, &key_point)?);
        self.with_key_points(kps)
    }

    /// Deletes key point `index`.
    pub fn with_key_point_deleted(&self, index: usize) -> Result<GuideSpec, GuideError> {
        self.check_index(index, self.key_points.len())?;
        let mut kps = self.key_points.clone();
        kps.remove(index);
        self.with_key_points(kps)
    }
}

/// Largest radius factor α of a Sec. 7.2 refinement (the paper uses 3): r = α·|d| of a huge
/// but finite α overflowed to an infinite radius (found by fuzzing, docs/fuzzing.md).
pub const MAX_ALPHA: f64 = 1e6;

/// What a position refinement did.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RefineReport {
    /// Index of X_1, the base key point closest to the portion's first pose.
    pub first_replaced: usize,
    /// Index of X_2, the base key point closest to the portion's last pose.
    pub last_replaced: usize,
    /// r_1 and r_2, in s units (m).
    pub radii_m: [f64; 2],
    /// Base key points moved by the blend (f ≠ 0).
    pub deformed: Vec<usize>,
    /// True when the portion was recorded against the guide's direction and was reversed.
    pub reversed: bool,
}

/// L-weighted difference d = X' − X: (Δp, rotation vector of q'·q⁻¹ in the world frame).
fn pose_delta(from: &KeyPoint, to: &KeyPoint) -> (Vector3<f64>, Vector3<f64>) {
    let dp = to.p() - from.p();
    let dr = quat::rotation_vector(&(to.q() * quat::conj(&from.q())));
    (dp, dr)
}

/// Moves a key point by the fraction `f` of (Δp, Δr): p + f·Δp, Exp(f·Δr)·q.
fn displaced(kp: &KeyPoint, f: f64, dp: &Vector3<f64>, dr: &Vector3<f64>) -> KeyPoint {
    let q: Quat = quat::exp(&(dr * (0.5 * f))) * kp.q();
    KeyPoint::new(kp.p() + dp * f, q.normalize())
}

/// Sec. 7.2 local refinement of positions with a new portion X'_1 … X'_2.
///
/// X_k is the base key point closest (L-weighted metric) to X'_k; d_k = X'_k − X_k;
/// r_k = α_k·|d_k|; key points before X_1 move by f((s_i − s_{X1})/r_1)·d_1, those after X_2
/// by f((s_i − s_{X2})/r_2)·d_2, orientations by the same fraction of the rotation X_k → X'_k;
/// the new key set is the deformed keys before X_1, the portion, the deformed keys after X_2.
/// A portion recorded against the guide's direction (projection of X'_1 after that of X'_2) is
/// reversed first.
pub fn refine_positions(
    base: &XSpline,
    portion: &[KeyPoint],
    alpha_1: f64,
    alpha_2: f64,
) -> Result<(GuideSpec, RefineReport), GuideError> {
    for (field, value) in [("alpha_1", alpha_1), ("alpha_2", alpha_2)] {
        if !(value.is_finite() && value > 0.0 && value <= MAX_ALPHA) {
            return Err(GuideError::InvalidAlpha { field, value });
        }
    }
    if portion.is_empty() {
        return Err(GuideError::InvalidParameter {
            field: "portion",
            reason: "the new portion needs at least one pose".into(),
        });
    }
    let mut portion: Vec<KeyPoint> = portion
        .iter()
        .enumerate()
        .map(|(i, kp)| {
            validate_key_point(i, kp).map_err(|e| GuideError::InvalidParameter {
                field: "portion",
                reason: e.to_string(),
            })
        })
        .collect::<Result<_, _>>()?;
    let spec = base.spec();
    let keys = &spec.key_points;
    let s = base.knot_s();
    let last = portion.len() - 1;
    let s_first = base.project_global(&portion[0].p(), &portion[0].q()).s;
    let s_last = base
        .project_global(&portion[last].p(), &portion[last].q())
        .s;
    let reversed = s_first > s_last;
    if reversed {
        portion.reverse();
    }
    let closest = |x: &KeyPoint| -> usize {
        let (px, qx) = (x.p(), x.q());
        (0..keys.len())
            .min_by(|&a, &b| {
                let da = base.pose_distance(&keys[a].p(), &keys[a].q(), &px, &qx);
                let db = base.pose_distance(&keys[b].p(), &keys[b].q(), &px, &qx);
                da.total_cmp(&db)
            })
            .unwrap_or(0)
    };
    let i1 = closest(&portion[0]);
    let i2 = closest(&portion[last]).max(i1);
    let l2 = spec.lever_arm_m.powi(2);
    let (dp1, dr1) = pose_delta(&keys[i1], &portion[0]);
    let (dp2, dr2) = pose_delta(&keys[i2], &portion[last]);
    let r1 = alpha_1 * (dp1.norm_squared() + l2 * dr1.norm_squared()).sqrt();
    let r2 = alpha_2 * (dp2.norm_squared() + l2 * dr2.norm_squared()).sqrt();
    let mut out = Vec::with_capacity(keys.len() + portion.len());
    let mut deformed = Vec::new();
    for i in 0..i1 {
        let f = if r1 > 0.0 {
            blend((s[i] - s[i1]) / r1)
        } else {
            0.0
        };
        if f != 0.0 {
            deformed.push(i);
            out.push(displaced(&keys[i], f, &dp1, &dr1));
        } else {
            out.push(keys[i]);
        }
    }
    out.extend_from_slice(&portion);
    for i in i2 + 1..keys.len() {
        let f = if r2 > 0.0 {
            blend((s[i] - s[i2]) / r2)
        } else {
            0.0
        };
        if f != 0.0 {
            deformed.push(i);
            out.push(displaced(&keys[i], f, &dp2, &dr2));
        } else {
            out.push(keys[i]);
        }
    }
    let spec = spec.with_key_points(out)?;
    Ok((
        spec,
        RefineReport {
            first_replaced: i1,
            last_replaced: i2,
            radii_m: [r1, r2],
            deformed,
            reversed,
        },
    ))
}

/// What an orientation refinement did.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "action", rename_all = "snake_case")]
pub enum OrientationEdit {
    /// The orientation of key point `index` was replaced.
    Replaced { index: usize },
    /// A key point was inserted at `index` (position on the guide at s).
    Inserted { index: usize },
}

/// Sec. 7.3 refinement of orientations: a taught orientation at guide parameter `s` replaces
/// the orientation of the closest key point (in s) when it is within `insert_threshold_m`,
/// else a key point is inserted with position p(s) and the taught orientation.
pub fn refine_orientation(
    base: &XSpline,
    s: f64,
    orientation: [f64; 4],
    insert_threshold_m: f64,
) -> Result<(GuideSpec, OrientationEdit), GuideError> {
    let (spec, edits) = teach_orientations(base, &[(s, orientation)], insert_threshold_m)?;
    Ok((spec, edits[0]))
}

/// The s-distance within which a taught orientation goes to base key point `i`:
/// max(threshold, ¼ · the gap to its nearer neighbour).
fn capture_radius(knots: &[f64], i: usize, threshold_m: f64) -> f64 {
    let left = if i > 0 {
        knots[i] - knots[i - 1]
    } else {
        f64::INFINITY
    };
    let right = knots.get(i + 1).map_or(f64::INFINITY, |k| k - knots[i]);
    let gap = left.min(right);
    if gap.is_finite() {
        threshold_m.max(0.25 * gap)
    } else {
        threshold_m
    }
}

/// Sec. 7.3 for a whole phase-2 recording: every taught (s, orientation) is resolved against
/// the *base* guide (so edits do not compound through re-parameterization): it replaces the
/// orientation of the closest key point in s — a base key point within its capture radius
/// max(`insert_threshold_m`, ¼ of the gap to its nearer neighbour), or a key point this
/// recording inserted within `insert_threshold_m` — (a later sample wins over an earlier one
/// for the same key point), else inserts a key point at p(s). A person teaching "at" a key
/// point by eye is centimetres off; the relative radius gives the orientation to that key
/// point instead of inserting a near-duplicate. Returns the new spec and, per sample, what it
/// did (indices in the new key set).
pub fn teach_orientations(
    base: &XSpline,
    taught: &[(f64, [f64; 4])],
    insert_threshold_m: f64,
) -> Result<(GuideSpec, Vec<OrientationEdit>), GuideError> {
    if taught.is_empty() {
        return Err(GuideError::InvalidParameter {
            field: "orientations",
            reason: "no orientation was taught".into(),
        });
    }
    if !(insert_threshold_m.is_finite() && insert_threshold_m >= 0.0) {
        return Err(GuideError::InvalidParameter {
            field: "insert_threshold_m",
            reason: format!("must be a finite number ≥ 0, got {insert_threshold_m}"),
        });
    }
    let knots = base.knot_s();
    let spec = base.spec();
    // (s, key point, Some(base index) when replacing) in s order.
    let mut items: Vec<(f64, KeyPoint, Option<usize>)> = spec
        .key_points
        .iter()
        .zip(knots)
        .enumerate()
        .map(|(i, (kp, &s))| (s, *kp, Some(i)))
        .collect();
    let mut actions: Vec<(usize, bool)> = Vec::with_capacity(taught.len());
    let mut resolved_s: Vec<f64> = Vec::with_capacity(taught.len());
    for (k, &(s, orientation)) in taught.iter().enumerate() {
        if !s.is_finite() || s < 0.0 || s > base.s_max() {
            return Err(GuideError::InvalidParameter {
                field: "s",
                reason: format!("sample {k}: must be within [0, {}], got {s}", base.s_max()),
            });
        }
        let (p, _) = base.pose(s);
        let probe = KeyPoint {
            position: [p.x, p.y, p.z],
            orientation,
        };
        let probe = validate_key_point(k, &probe).map_err(|e| GuideError::InvalidParameter {
            field: "orientation",
            reason: e.to_string(),
        })?;
        // The closest key point in s, base or already inserted by this recording.
        let (slot, gap) = items
            .iter()
            .enumerate()
            .map(|(j, it)| (j, (it.0 - s).abs()))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap_or((0, f64::INFINITY));
        let capture = match items[slot].2 {
            Some(i) => capture_radius(knots, i, insert_threshold_m),
            None => insert_threshold_m,
        };
        if gap <= capture {
            items[slot].1.orientation = probe.orientation;
            resolved_s.push(items[slot].0);
            actions.push((slot, false));
        } else {
            let at = items.partition_point(|it| it.0 <= s);
            items.insert(at, (s, probe, None));
            resolved_s.push(s);
            actions.push((at, true));
        }
    }
    // Each action's index in the final list: find its item by its s (unique: items are
    // distinct in s, and a replaced item keeps its s).
    let edits = actions
        .iter()
        .enumerate()
        .map(|(k, &(_, inserted))| {
            let target = if inserted { taught[k].0 } else { resolved_s[k] };
            let idx = items.iter().position(|it| it.0 == target).unwrap_or(0);
            if inserted {
                OrientationEdit::Inserted { index: idx }
            } else {
                OrientationEdit::Replaced { index: idx }
            }
        })
        .collect();
    let spec = spec.with_key_points(items.into_iter().map(|it| it.1).collect())?;
    Ok((spec, edits))
}
