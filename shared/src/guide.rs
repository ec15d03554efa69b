//! The guide model shared by server and viewer (serde), and its validation.

use crate::quat::{self, Quat};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Default lever arm L (m) of the coupled parameter, Sec. 6.1 ("a lever arm of 10 cm").
pub const DEFAULT_LEVER_ARM_M: f64 = 0.1;
/// Most key points a guide may have. 10 000 key points at 1 cm spacing is a 100 m path, far
/// beyond any arm's workspace; the limit bounds memory and build time (~20 ms in `arc_length`).
pub const MAX_KEY_POINTS: usize = 10_000;
/// Quaternions whose norm is within this of 1 are renormalized (rounding in JSON or in a client);
/// others are rejected.
pub const QUATERNION_NORM_TOLERANCE: f64 = 1e-3;
/// Smallest coupled distance d_x (m) between consecutive key points.
pub const MIN_COUPLED_DISTANCE_M: f64 = 1e-9;
/// Largest |coordinate| of a key point, m (1000 km). Beyond it, squared distances of finite
/// positions overflowed to infinity and the guide had no length (found by fuzzing,
/// docs/fuzzing.md).
pub const MAX_COORDINATE_M: f64 = 1e6;
/// Largest lever arm L, m (the default is 0.1): L² and L·Δθ stay far from overflow.
pub const MAX_LEVER_ARM_M: f64 = 1e3;

/// A key point: a pose. Quaternion order is `[w, x, y, z]`, unit norm.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct KeyPoint {
    /// Position in the world (robot base) frame, m.
    #[cfg_attr(feature = "openapi", schema(min_items = 3, max_items = 3))]
    pub position: [f64; 3],
    /// Orientation, world_from_tool, quaternion `[w, x, y, z]`, unit norm.
    #[cfg_attr(feature = "openapi", schema(min_items = 4, max_items = 4))]
    pub orientation: [f64; 4],
}

/// A pose; same shape as [`KeyPoint`].
pub type Pose = KeyPoint;

impl KeyPoint {
    /// A key point from a position and a quaternion.
    pub fn new(position: Vector3<f64>, orientation: Quat) -> Self {
        Self {
            position: [position.x, position.y, position.z],
            orientation: quat::to_wxyz(&orientation),
        }
    }

    /// Position as a vector.
    pub fn p(&self) -> Vector3<f64> {
        Vector3::from(self.position)
    }

    /// Orientation as a quaternion.
    pub fn q(&self) -> Quat {
        quat::from_wxyz(self.orientation)
    }
}

/// How the guide parameter s is defined (docs/architecture.md §3).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum Parameterization {
    /// The paper's: PCHIP through the chord (coupled-distance) abscissae, Eq. (30).
    Chord,
    /// True length in the metric √(|dp|² + L²|dθ|²): unit-norm guide Jacobian. The default.
    #[default]
    ArcLength,
}

impl Parameterization {
    /// The wire name.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Chord => "chord",
            Self::ArcLength => "arc_length",
        }
    }
}

/// What a guide is made of: key points, lever arm and parameterization.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct GuideSpec {
    /// At least 2, at most [`MAX_KEY_POINTS`].
    #[cfg_attr(feature = "openapi", schema(min_items = 2, max_items = 10_000))]
    pub key_points: Vec<KeyPoint>,
    /// L in the coupled metric, m (> 0; default 0.1).
    #[serde(default = "default_lever_arm")]
    pub lever_arm_m: f64,
    /// `arc_length` (default) or `chord`.
    #[serde(default)]
    pub parameterization: Parameterization,
}

fn default_lever_arm() -> f64 {
    DEFAULT_LEVER_ARM_M
}

/// Which part of a key point is wrong.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum KeyPointField {
    /// `position`.
    Position,
    /// `orientation`.
    Orientation,
}

impl std::fmt::Display for KeyPointField {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::Position => "position",
            Self::Orientation => "orientation",
        })
    }
}

/// Everything that can be wrong with a guide or an edit. Each variant names what is wrong.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum GuideError {
    /// Fewer than two key points.
    #[error("a guide needs at least {need} key points, got {got}")]
    TooFewKeyPoints { got: usize, need: usize },
    /// More than [`MAX_KEY_POINTS`].
    #[error("a guide may have at most {max} key points, got {got}")]
    TooManyKeyPoints { got: usize, max: usize },
    /// NaN or infinity in a key point.
    #[error("key_points[{index}].{field} is not finite")]
    NonFinite { index: usize, field: KeyPointField },
    /// A coordinate beyond ±[`MAX_COORDINATE_M`].
    #[error("key_points[{index}].position is out of range (|coordinate| ≤ {max_m} m)")]
    PositionOutOfRange { index: usize, max_m: f64 },
    /// A zero (or near-zero) quaternion.
    #[error("key_points[{index}].orientation is a zero quaternion")]
    ZeroQuaternion { index: usize },
    /// A quaternion too far from unit norm to be a rounding error.
    #[error(
        "key_points[{index}].orientation has norm {norm}, not 1 (tolerance {QUATERNION_NORM_TOLERANCE})"
    )]
    NotUnitQuaternion { index: usize, norm: f64 },
    /// Consecutive key points at zero coupled distance d_x.
    #[error("key_points[{index}] and key_points[{}] coincide (coupled distance {distance_m} m)", index + 1)]
    CoincidentKeyPoints { index: usize, distance_m: f64 },
    /// L ≤ 0, over [`MAX_LEVER_ARM_M`] or non-finite.
    #[error("lever_arm_m must be a finite number > 0 and ≤ {MAX_LEVER_ARM_M}, got {value}")]
    InvalidLeverArm { value: f64 },
    /// A refinement radius factor α ≤ 0, over [`crate::edit::MAX_ALPHA`] or non-finite.
    #[error(
        "{field} must be a finite number > 0 and ≤ {}, got {value}",
        crate::edit::MAX_ALPHA
    )]
    InvalidAlpha { field: &'static str, value: f64 },
    /// A key point index out of range.
    #[error("key point index {index} is out of range (the guide has {len} key points)")]
    IndexOutOfRange { index: usize, len: usize },
    /// A parameter that must be finite (and in range) is not.
    #[error("{field} is invalid: {reason}")]
    InvalidParameter { field: &'static str, reason: String },
}

impl GuideError {
    /// The JSON-pointer-like path of the offending field, e.g. `key_points[3].orientation`.
    pub fn field(&self) -> String {
        match self {
            Self::TooFewKeyPoints { .. } | Self::TooManyKeyPoints { .. } => "key_points".into(),
            Self::NonFinite { index, field } => format!("key_points[{index}].{field}"),
            Self::PositionOutOfRange { index, .. } => format!("key_points[{index}].position"),
            Self::ZeroQuaternion { index } | Self::NotUnitQuaternion { index, .. } => {
                format!("key_points[{index}].orientation")
            }
            Self::CoincidentKeyPoints { index, .. } => format!("key_points[{}]", index + 1),
            Self::InvalidLeverArm { .. } => "lever_arm_m".into(),
            Self::InvalidAlpha { field, .. } | Self::InvalidParameter { field, .. } => {
                (*field).into()
            }
            Self::IndexOutOfRange { .. } => "index".into(),
        }
    }
}

/// Validates one key point and returns it with its quaternion renormalized.
pub fn validate_key_point(index: usize, kp: &KeyPoint) -> Result<KeyPoint, GuideError> {
    if kp.position.iter().any(|v| !v.is_finite()) {
        return Err(GuideError::NonFinite {
            index,
            field: KeyPointField::Position,
        });
    }
    if kp.orientation.iter().any(|v| !v.is_finite()) {
        return Err(GuideError::NonFinite {
            index,
            field: KeyPointField::Orientation,
        });
    }
    if kp.position.iter().any(|v| v.abs() > MAX_COORDINATE_M) {
        return Err(GuideError::PositionOutOfRange {
            index,
            max_m: MAX_COORDINATE_M,
        });
    }
    let norm = kp.orientation.iter().map(|v| v * v).sum::<f64>().sqrt();
    if norm < 1e-6 {
        return Err(GuideError::ZeroQuaternion { index });
    }
    if (norm - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
        return Err(GuideError::NotUnitQuaternion { index, norm });
    }
    let mut out = *kp;
    // Leave already-unit quaternions bit for bit, so validation is idempotent and edits keep
    // untouched key points identical.
    if (norm - 1.0).abs() > 4.0 * f64::EPSILON {
        for v in &mut out.orientation {
            *v /= norm;
        }
    }
    Ok(out)
}

/// Coupled distance d_x = √(|Δp|² + (L·Δθ)²), Sec. 6.1 (Eq. 39 in its dimensionally
/// consistent lever-arm form, docs/architecture.md §3), with Δθ = 2·atan2(|vec(q_a⁻¹q_b)|, |w|).
pub fn coupled_distance(a: &KeyPoint, b: &KeyPoint, lever_arm_m: f64) -> f64 {
    let dp = (b.p() - a.p()).norm();
    let dth = quat::angle_between(&a.q(), &b.q());
    (dp * dp + (lever_arm_m * dth).powi(2)).sqrt()
}

impl GuideSpec {
    /// A spec with the default lever arm and parameterization.
    pub fn new(key_points: Vec<KeyPoint>) -> Self {
        Self {
            key_points,
            lever_arm_m: DEFAULT_LEVER_ARM_M,
            parameterization: Parameterization::default(),
        }
    }

    /// Checks everything and returns the spec with renormalized quaternions.
    pub fn validated(&self) -> Result<GuideSpec, GuideError> {
        self.validated_with_distances().map(|(spec, _)| spec)
    }

    /// [`Self::validated`], with the coupled distances d_x(i) between consecutive key points.
    pub(crate) fn validated_with_distances(&self) -> Result<(GuideSpec, Vec<f64>), GuideError> {
        let n = self.key_points.len();
        if n < 2 {
            return Err(GuideError::TooFewKeyPoints { got: n, need: 2 });
        }
        if n > MAX_KEY_POINTS {
            return Err(GuideError::TooManyKeyPoints {
                got: n,
                max: MAX_KEY_POINTS,
            });
        }
        if !(self.lever_arm_m.is_finite()
            && self.lever_arm_m > 0.0
            && self.lever_arm_m <= MAX_LEVER_ARM_M)
        {
            return Err(GuideError::InvalidLeverArm {
                value: self.lever_arm_m,
            });
        }
        let key_points = self
            .key_points
            .iter()
            .enumerate()
            .map(|(i, kp)| validate_key_point(i, kp))
            .collect::<Result<Vec<_>, _>>()?;
        let mut distances = Vec::with_capacity(n - 1);
        for (i, w) in key_points.windows(2).enumerate() {
            let d = coupled_distance(&w[0], &w[1], self.lever_arm_m);
            if d < MIN_COUPLED_DISTANCE_M {
                return Err(GuideError::CoincidentKeyPoints {
                    index: i,
                    distance_m: d,
                });
            }
            distances.push(d);
        }
        let spec = GuideSpec {
            key_points,
            lever_arm_m: self.lever_arm_m,
            parameterization: self.parameterization,
        };
        Ok((spec, distances))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn kp(x: f64) -> KeyPoint {
        KeyPoint {
            position: [x, 0.0, 0.0],
            orientation: [1.0, 0.0, 0.0, 0.0],
        }
    }

    #[test]
    fn typed_errors_name_the_field() {
        let g = GuideSpec::new(vec![kp(0.0)]);
        assert_eq!(
            g.validated(),
            Err(GuideError::TooFewKeyPoints { got: 1, need: 2 })
        );
        let mut g = GuideSpec::new(vec![kp(0.0), kp(1.0), kp(1.0)]);
        let e = g.validated().unwrap_err();
        assert_eq!(e.field(), "key_points[2]");
        assert!(matches!(
            e,
            GuideError::CoincidentKeyPoints { index: 1, .. }
        ));
        g.key_points[2].position[1] = f64::NAN;
        assert_eq!(g.validated().unwrap_err().field(), "key_points[2].position");
        g.key_points[2] = kp(2.0);
        g.key_points[1].orientation = [0.0; 4];
        assert_eq!(g.validated(), Err(GuideError::ZeroQuaternion { index: 1 }));
        g.key_points[1].orientation = [1.5, 0.0, 0.0, 0.0];
        assert!(matches!(
            g.validated(),
            Err(GuideError::NotUnitQuaternion { index: 1, .. })
        ));
        g.key_points[1].orientation = [1.0 + 1e-5, 0.0, 0.0, 0.0];
        let ok = g.validated().unwrap();
        assert_eq!(ok.key_points[1].orientation[0], 1.0);
        g.lever_arm_m = 0.0;
        assert_eq!(g.validated().unwrap_err().field(), "lever_arm_m");
        let many = GuideSpec::new((0..MAX_KEY_POINTS + 1).map(|i| kp(i as f64)).collect());
        assert!(matches!(
            many.validated(),
            Err(GuideError::TooManyKeyPoints { .. })
        ));
    }

    #[test]
    fn huge_coordinates_and_lever_arms_are_rejected() {
        let mut g = GuideSpec::new(vec![kp(0.0), kp(MAX_COORDINATE_M)]);
        assert!(g.validated().is_ok());
        g.key_points[1].position[0] = 0.51e308;
        assert_eq!(
            g.validated(),
            Err(GuideError::PositionOutOfRange {
                index: 1,
                max_m: MAX_COORDINATE_M
            })
        );
        assert_eq!(g.validated().unwrap_err().field(), "key_points[1].position");
        let mut g = GuideSpec::new(vec![kp(0.0), kp(1.0)]);
        g.lever_arm_m = MAX_LEVER_ARM_M * 2.0;
        assert_eq!(g.validated().unwrap_err().field(), "lever_arm_m");
    }

    #[test]
    fn serde_shape() {
        let g: GuideSpec = serde_json::from_str(
            r#"{"key_points":[{"position":[0,0,0],"orientation":[1,0,0,0]},
                {"position":[1,0,0],"orientation":[1,0,0,0]}]}"#,
        )
        .unwrap();
        assert_eq!(g.lever_arm_m, 0.1);
        assert_eq!(g.parameterization, Parameterization::ArcLength);
        let s = serde_json::to_string(&Parameterization::Chord).unwrap();
        assert_eq!(s, "\"chord\"");
    }
}
