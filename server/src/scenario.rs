//! Built-in scenarios: the paper's contour task (Sec. 8) and its metrics (Sec. 8.3).
//!
//! **The contour task.** A 2 cm thick wooden part lies on a 37 × 37 cm board in front of the
//! default arm. The path is the top edge of the part: a three-lobed closed curve
//! r(θ) = R0·(1 + 0.15·cos 3θ), R0 = 0.10 m, about the board centre, followed
//! counter-clockwise (seen from above) over θ ∈ [0, 1.5π] (three quarters of the outline).
//!
//! **The 45° rule.** At each path point, with t the unit tangent (horizontal), z = world up and
//! n = t × z the outward horizontal normal, the ideal tool orientation has
//! - tool z axis (third rotation column, pointing from the flange to the tool tip)
//!   a = −cos 45°·z − sin 45°·n: in the plane perpendicular to the path (spanned by z and n),
//!   tilted 45° from the downward vertical, the tool body above and *outside* the contour;
//! - tool x axis = t (parallel to the path's tangent); y = a × x.
//!
//! The tool angle of a pose is δ = angle between its tool z axis and the downward vertical
//! −z (0 = pointing straight down, 90° = horizontal); the rule is δ = 45°, and δ_RMSE is the
//! RMS of δ − 45° over the guide sampled every 0.5 mm (Sec. 8.3).

use crate::robot::{JointArray, RobotModel, UR5E_HOME_Q};
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use vguide_shared::protocol::{Board, GuideMetrics, ReferenceSample, Scenario, ScenarioSummary};
use vguide_shared::{XSpline, quat};

/// Tool angle of the rule, rad.
pub const TOOL_ANGLE_RAD: f64 = std::f64::consts::FRAC_PI_4;
/// Reference sampling along the path, m.
pub const REFERENCE_SPACING_M: f64 = 0.0005;
/// Guide sampling for the metrics, m (Sec. 8.3: every 0.5 mm).
pub const METRIC_SPACING_M: f64 = 0.0005;

/// A scenario with its dense reference.
#[derive(Clone, Debug)]
pub struct ScenarioDef {
    pub name: String,
    pub description: String,
    /// Dense reference (every 0.5 mm).
    pub reference: Vec<ReferenceSample>,
    pub board: Board,
    pub start_q: JointArray,
    /// The robot whose workspace the board is placed in; sessions on another robot are
    /// refused (docs/robots.md "Scenarios").
    pub robot: String,
}

/// The ideal tool orientation for a unit tangent `t` (see the module docs).
pub fn rule_orientation(t: &Vector3<f64>) -> UnitQuaternion<f64> {
    let z = Vector3::z();
    let t = Vector3::new(t.x, t.y, 0.0).normalize();
    let n = t.cross(&z);
    let (s, c) = TOOL_ANGLE_RAD.sin_cos();
    let a = -z * c - n * s;
    let x = t;
    let y = a.cross(&x);
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(Matrix3::from_columns(
        &[x, y, a],
    )))
}

/// δ of an orientation: angle between its tool z axis and the downward vertical, rad.
pub fn tool_angle(q: &vguide_shared::quat::Quat) -> f64 {
    let a = quat::rotate(q, &Vector3::z());
    (-a.z).clamp(-1.0, 1.0).acos()
}

impl ScenarioDef {
    /// The paper's contour task on the default arm.
    pub fn contour(model: &RobotModel) -> Self {
        let center = Vector3::new(0.50, 0.10, 0.0);
        let board_top = 0.10;
        let part_top = board_top + 0.02;
        let r = |th: f64| 0.10 * (1.0 + 0.15 * (3.0 * th).cos());
        let point = |th: f64| center + Vector3::new(r(th) * th.cos(), r(th) * th.sin(), part_top);
        // Dense polyline in θ, then resampled uniformly in length.
        let n = 20_000;
        let theta_end = 1.5 * std::f64::consts::PI;
        let dense: Vec<Vector3<f64>> = (0..=n)
            .map(|k| point(theta_end * k as f64 / n as f64))
            .collect();
        let mut cum = vec![0.0];
        for w in dense.windows(2) {
            cum.push(cum.last().copied().unwrap_or(0.0) + (w[1] - w[0]).norm());
        }
        let length = *cum.last().unwrap_or(&0.0);
        let count = (length / REFERENCE_SPACING_M).ceil() as usize;
        let mut reference = Vec::with_capacity(count + 1);
        let mut j = 0;
        for k in 0..=count {
            let target = length * k as f64 / count as f64;
            while j + 1 < cum.len() - 1 && cum[j + 1] < target {
                j += 1;
            }
            let u = ((target - cum[j]) / (cum[j + 1] - cum[j])).clamp(0.0, 1.0);
            let p = dense[j] + (dense[j + 1] - dense[j]) * u;
            let t = (dense[j + 1] - dense[j]).normalize();
            let q = rule_orientation(&t);
            reference.push(ReferenceSample {
                position: p.into(),
                tangent: t.into(),
                orientation: quat::to_wxyz(q.quaternion()),
            });
        }
        // Start 3 cm above the first reference point, oriented by the rule.
        let first = &reference[0];
        let start = Isometry3::from_parts(
            Translation3::from(Vector3::from(first.position) + Vector3::new(0.0, 0.0, 0.03)),
            UnitQuaternion::from_quaternion(quat::from_wxyz(first.orientation)),
        );
        let start_q = model
            .inverse_kinematics(&start, &UR5E_HOME_Q)
            .unwrap_or(UR5E_HOME_Q);
        Self {
            name: "contour".into(),
            description: format!(
                "Follow the top edge of a 2 cm thick wooden part ({:.0} mm path, three-lobed outline \
                 r = 0.10·(1 + 0.15·cos 3θ) m over 270°) on a 37 × 37 cm board centred at \
                 (0.50, 0.10) m, keeping the tool at 45° from the downward vertical in the plane \
                 perpendicular to the path, tilted outward, its x axis along the tangent (paper Sec. 8).",
                length * 1e3
            ),
            reference,
            board: Board {
                center: [center.x, center.y, board_top - 0.01],
                size_m: [0.37, 0.37, 0.02],
                orientation: [1.0, 0.0, 0.0, 0.0],
            },
            start_q,
            robot: crate::robot::catalogue::DEFAULT_ROBOT.into(),
        }
    }

    /// The public description with the reference sampled every ~5 mm.
    pub fn public(&self) -> Scenario {
        let stride = (0.005 / REFERENCE_SPACING_M).floor() as usize;
        let mut reference: Vec<_> = self
            .reference
            .iter()
            .step_by(stride.max(1))
            .copied()
            .collect();
        if let Some(last) = self.reference.last()
            && reference.last() != Some(last)
        {
            reference.push(*last);
        }
        Scenario {
            name: self.name.clone(),
            description: self.description.clone(),
            reference,
            board: self.board,
            start_q: self.start_q[..6].to_vec(),
            robots: vec![self.robot.clone()],
        }
    }

    pub fn summary(&self) -> ScenarioSummary {
        ScenarioSummary {
            name: self.name.clone(),
            description: self.description.clone(),
        }
    }

    /// Distance from `p` to the reference polyline, m.
    fn distance_to_reference(&self, p: &Vector3<f64>, hint: &mut usize) -> f64 {
        // Search around the previous closest index first, then globally if that is not close.
        let seg = |i: usize| -> f64 {
            let a = Vector3::from(self.reference[i].position);
            let b = Vector3::from(self.reference[i + 1].position);
            let ab = b - a;
            let u = ((p - a).dot(&ab) / ab.norm_squared().max(1e-18)).clamp(0.0, 1.0);
            (a + ab * u - p).norm()
        };
        let n = self.reference.len() - 1;
        let (lo, hi) = (hint.saturating_sub(200), (*hint + 200).min(n));
        let (mut best, mut best_i) = (f64::INFINITY, *hint);
        for i in lo..hi {
            let d = seg(i);
            if d < best {
                best = d;
                best_i = i;
            }
        }
        if best > 0.02 || best_i == lo || best_i + 1 == hi {
            for i in 0..n {
                let d = seg(i);
                if d < best {
                    best = d;
                    best_i = i;
                }
            }
        }
        *hint = best_i;
        best
    }

    /// Sec. 8.3 metrics of a guide: d_RMSE and d_max from guide points every 0.5 mm (of
    /// position path length) to the reference path, δ_RMSE of the tool angle against 45°.
    pub fn metrics(&self, guide: &XSpline, programming_time_s: Option<f64>) -> GuideMetrics {
        // Dense samples in s, then resampled every 0.5 mm of position length.
        let dense_n = ((guide.s_max() / 0.0001).ceil() as usize).clamp(100, 200_000);
        let mut last = guide.pose(0.0);
        let mut acc = 0.0;
        let mut next = 0.0;
        let (mut sum_d2, mut sum_a2, mut d_max, mut count) = (0.0, 0.0, 0.0f64, 0usize);
        let mut hint = 0;
        let mut take = |p: &Vector3<f64>, q: &vguide_shared::quat::Quat, hint: &mut usize| {
            let d = self.distance_to_reference(p, hint);
            let da = tool_angle(q) - TOOL_ANGLE_RAD;
            sum_d2 += d * d;
            sum_a2 += da * da;
            d_max = d_max.max(d);
            count += 1;
        };
        take(&last.0, &last.1, &mut hint);
        next += METRIC_SPACING_M;
        for k in 1..=dense_n {
            let s = guide.s_max() * k as f64 / dense_n as f64;
            let cur = guide.pose(s);
            acc += (cur.0 - last.0).norm();
            if acc >= next {
                take(&cur.0, &cur.1, &mut hint);
                next += METRIC_SPACING_M;
            }
            last = cur;
        }
        GuideMetrics {
            d_rmse_m: (sum_d2 / count as f64).sqrt(),
            delta_rmse_rad: (sum_a2 / count as f64).sqrt(),
            d_max_m: d_max,
            programming_time_s,
            key_points: guide.spec().key_points.len(),
        }
    }
}

/// A 20-key arc (about 30 cm) starting at the TCP of configuration `q`, its orientation: the
/// guide of the tick benchmark and the real-time soak.
pub fn home_arc_guide(model: &RobotModel, q: &JointArray) -> vguide_shared::GuideSpec {
    let mut kin = crate::robot::Kinematics::default();
    model.forward(q, &crate::robot::GRAVITY_M_PER_S2, &mut kin);
    let t = kin.world_from_tcp;
    let kps = (0..20)
        .map(|i| {
            let a = i as f64 * 0.1;
            let p = t.translation.vector + Vector3::new(0.1 * (1.0 - a.cos()), 0.15 * a.sin(), 0.0);
            vguide_shared::KeyPoint::new(p, *t.rotation.quaternion())
        })
        .collect();
    vguide_shared::GuideSpec::new(kps)
}

/// The built-in scenarios.
#[derive(Clone)]
pub struct Scenarios {
    all: Vec<std::sync::Arc<ScenarioDef>>,
}

impl Scenarios {
    pub fn builtin(model: &RobotModel) -> Self {
        Self {
            all: vec![std::sync::Arc::new(ScenarioDef::contour(model))],
        }
    }

    pub fn get(&self, name: &str) -> Option<std::sync::Arc<ScenarioDef>> {
        self.all.iter().find(|s| s.name == name).cloned()
    }

    pub fn list(&self) -> Vec<ScenarioSummary> {
        self.all.iter().map(|s| s.summary()).collect()
    }
}
