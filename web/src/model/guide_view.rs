//! A guide version evaluated for drawing with `vguide-shared` (the server's math).

use nalgebra::Vector3;
use vguide_shared::protocol::GuideVersion;
use vguide_shared::quat::Quat;
use vguide_shared::{GuideSpec, XSpline};

/// A guide evaluated for drawing.
#[derive(Clone, Debug)]
pub struct GuideView {
    pub version: GuideVersion,
    /// Dense samples of X(s): position and orientation.
    pub samples: Vec<(Vector3<f64>, Quat)>,
    /// Set when the spec is invalid (e.g. a preview dragged onto a neighbour).
    pub error: Option<String>,
}

impl GuideView {
    /// Evaluates a version (about one sample per 2 mm, 64 ‥ 2000 samples).
    pub fn new(version: GuideVersion) -> Self {
        let spec = version.spec();
        Self::from_spec(version, &spec)
    }

    /// A preview: `base` with another spec.
    pub fn preview(base: &GuideVersion, spec: &GuideSpec) -> Self {
        let mut v = base.clone();
        v.key_points = spec.key_points.clone();
        Self::from_spec(v, spec)
    }

    fn from_spec(version: GuideVersion, spec: &GuideSpec) -> Self {
        match XSpline::new(spec) {
            Ok(x) => {
                let n = ((x.s_max() / 0.002) as usize).clamp(64, 2000);
                let samples = (0..=n)
                    .map(|k| x.pose(x.s_max() * k as f64 / n as f64))
                    .collect();
                Self {
                    version,
                    samples,
                    error: None,
                }
            }
            Err(e) => Self {
                version,
                samples: Vec::new(),
                error: Some(e.to_string()),
            },
        }
    }
}
