//! A teaching recording in progress (paper Sec. 7.4): key points, orientations at s_vm, or a
//! new portion sampled on demand or continuously.

use super::MIN_RECORD_SPACING_M;
use vguide_shared::KeyPoint;
use vguide_shared::guide::coupled_distance;
use vguide_shared::protocol::{RecordingKind, RecordingState};

/// A recording in progress.
#[derive(Clone, Debug)]
pub struct Recording {
    pub kind: RecordingKind,
    pub points: Vec<KeyPoint>,
    /// s_vm at each taught orientation (orientation recordings only).
    pub s: Vec<f64>,
    /// Session time of the first record, s.
    pub started_at_s: Option<f64>,
    /// Continuous sampling period, s (None: on demand).
    pub sample_period_s: Option<f64>,
    /// Continuous samples are being taken now.
    pub sampling: bool,
}

impl Recording {
    /// An empty recording of this kind.
    pub fn new(kind: RecordingKind) -> Self {
        Self {
            kind,
            points: Vec::new(),
            s: Vec::new(),
            started_at_s: None,
            sample_period_s: None,
            sampling: false,
        }
    }

    /// What clients see of it.
    pub fn view(&self) -> RecordingState {
        RecordingState {
            kind: self.kind,
            points: self.points.clone(),
            s: self.s.clone(),
            started_at_s: self.started_at_s,
            sample_period_s: self.sample_period_s,
            sampling: self.sampling,
        }
    }

    /// The key points this recording makes: on-demand records as they are, continuous
    /// samples decimated (Ramer–Douglas–Peucker in the coupled metric, docs/guide-math.md).
    pub fn key_points(&self, lever_arm_m: f64) -> Vec<KeyPoint> {
        if self.sample_period_s.is_none() {
            return self.points.clone();
        }
        vguide_shared::decimate::decimate(
            &self.points,
            lever_arm_m,
            vguide_shared::decimate::DEFAULT_DECIMATION_TOLERANCE_M,
            vguide_shared::decimate::DEFAULT_MAX_KEY_SPACING_M,
        )
    }

    /// Appends continuous samples, skipping those within [`MIN_RECORD_SPACING_M`] of the last.
    pub fn extend_samples(&mut self, samples: &[KeyPoint], lever_arm_m: f64, time_s: f64) {
        for kp in samples {
            if self
                .points
                .last()
                .is_some_and(|last| coupled_distance(last, kp, lever_arm_m) < MIN_RECORD_SPACING_M)
            {
                continue;
            }
            if self.started_at_s.is_none() {
                self.started_at_s = Some(time_s);
            }
            self.points.push(*kp);
        }
    }
}
