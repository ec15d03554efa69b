//! # The virtual trainee
//!
//! A scripted person who programs the `contour` scenario through the public REST API, One
//! Shot or Iterative, with a person's imperfections, reproducibly from a seed. How it models
//! a person and what it measures: docs/trainee.md.
//!
//! - [`rng`]: SplitMix64 and its streams; `person.rs`: the person's error patterns;
//!   [`reference`](mod@reference): the reference path; `driver.rs`: the hands on a session and [`run`];
//!   `report.rs`: [`mean_sd`] and [`table`]; [`fork`]: the two-bin task learned into a library
//!   and followed under blending (docs/trainee.md "The fork").

mod driver;
pub mod fork;
mod person;
pub mod reference;
mod report;
pub mod rng;
#[cfg(test)]
mod tests;

use crate::{Api, SessionHandle};
use anyhow::{Context, Result, bail, ensure};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use reqwest::StatusCode;
use serde_json::Value;
use std::f64::consts::TAU;
use vguide_shared::protocol::{
    GuideMetrics, GuideSamples, GuideVersion, RecordingState, ReferenceSample, Scenario,
    SessionState,
};

pub use driver::run;
use person::*;
pub use reference::Reference;
use reference::*;
pub use report::{mean_sd, table};
pub use rng::Rng;
use rng::*;

/// The scenario the trainee programs.
pub const SCENARIO: &str = "contour";

/// The paper's figures (Sec. 8.3, 17 people on the real robot): programming time s,
/// δ_RMSE °, d_RMSE cm.
pub const PAPER_ONE_SHOT: (f64, f64, f64) = (248.0, 2.93, 0.70);
/// See [`PAPER_ONE_SHOT`].
pub const PAPER_ITERATIVE: (f64, f64, f64) = (211.0, 2.82, 0.64);

/// How the trainee programs the task.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Mode {
    /// One demonstration in gravity compensation.
    OneShot,
    /// Phase 1 (translation), phase 2 (orientation while guided), one local refinement.
    Iterative,
}

impl Mode {
    /// Both modes, One Shot first.
    pub const ALL: [Mode; 2] = [Mode::OneShot, Mode::Iterative];

    /// The command-line name (`one-shot`, `iterative`).
    pub fn as_str(self) -> &'static str {
        match self {
            Self::OneShot => "one-shot",
            Self::Iterative => "iterative",
        }
    }

    /// The paper's name.
    pub fn label(self) -> &'static str {
        match self {
            Self::OneShot => "One Shot",
            Self::Iterative => "Iterative",
        }
    }
}

impl std::str::FromStr for Mode {
    type Err = anyhow::Error;

    fn from_str(s: &str) -> Result<Self> {
        match s {
            "one-shot" | "one_shot" | "oneshot" => Ok(Self::OneShot),
            "iterative" => Ok(Self::Iterative),
            other => bail!("unknown mode `{other}` (one-shot, iterative)"),
        }
    }
}

/// Error amplitudes of a person doing position and orientation at once (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Imperfections {
    /// σ of the constant position bias, per world axis, m.
    pub position_bias_m: f64,
    /// RMS of the place-dependent position wander, per axis, m.
    pub position_wander_m: f64,
    /// RMS of the hand's unsteadiness (tremor, 0.2–1.5 Hz), per axis, m.
    pub tremor_m: f64,
    /// σ of the constant orientation bias, per tool axis, rad.
    pub orientation_bias_rad: f64,
    /// RMS of the place-dependent orientation wander, per tool axis, rad.
    pub orientation_wander_rad: f64,
    /// RMS of the orientation unsteadiness, per tool axis, rad.
    pub orientation_tremor_rad: f64,
}

impl Default for Imperfections {
    fn default() -> Self {
        Self {
            position_bias_m: 0.0035,
            position_wander_m: 0.0035,
            tremor_m: 0.0012,
            orientation_bias_rad: 2.3f64.to_radians(),
            orientation_wander_rad: 2.3f64.to_radians(),
            orientation_tremor_rad: 0.9f64.to_radians(),
        }
    }
}

/// A trainee: a seed (the person) and the parameters of the model, with documented defaults.
#[derive(Clone, Debug, PartialEq)]
pub struct TraineeConfig {
    /// The person: every random draw comes from streams of this seed.
    pub seed: u64,
    /// Error amplitudes when controlling position and orientation at once (One Shot).
    pub imperfections: Imperfections,
    /// Error scale of what the trainee attends to alone (Iterative phases 1 and 2): 0.8.
    pub focused_scale: f64,
    /// Error scale of the refinement pass (slow, short, third pass): 0.6.
    pub careful_scale: f64,
    /// Key point spacing along the contour, drawn uniformly in this range, m: 2–3 cm.
    pub key_spacing_m: [f64; 2],
    /// Hand speed between key points, m/s: 2 cm/s.
    pub hand_speed_m_per_s: f64,
    /// Hand rotation speed between key points, rad/s: 30°/s.
    pub hand_rotation_rad_per_s: f64,
    /// Think time before each record press, s: 1–3 s.
    pub think_s: [f64; 2],
    /// Alignment hold at a key point in One Shot (six degrees of freedom), s: 5–11 s.
    pub align_both_s: [f64; 2],
    /// Alignment hold in Iterative phase 1 (position only), s: 0.5–1.5 s.
    pub align_position_s: [f64; 2],
    /// Alignment hold in Iterative phase 2 (orientation only), s: 0.5–2 s.
    pub align_orientation_s: [f64; 2],
    /// Between phases (look at the guide, change the mode), s: 3–6 s.
    pub phase_change_s: [f64; 2],
    /// Length of the portion refined in Iterative mode, m: 8 cm.
    pub refine_window_m: f64,
    /// Tracing speed of the refinement, m/s: 1 cm/s.
    pub refine_speed_m_per_s: f64,
    /// Hand speed when sliding along the guide to the portion to refine, m/s: 5 cm/s.
    pub transit_speed_m_per_s: f64,
    /// Continuous sampling period of the refinement, s: 0.02 s.
    pub sample_period_s: f64,
    /// Period of the hand updates, s: 50 ms.
    pub hand_period_s: f64,
}

impl Default for TraineeConfig {
    fn default() -> Self {
        Self {
            seed: 1,
            imperfections: Imperfections::default(),
            focused_scale: 0.8,
            careful_scale: 0.6,
            key_spacing_m: [0.02, 0.03],
            hand_speed_m_per_s: 0.02,
            hand_rotation_rad_per_s: 30f64.to_radians(),
            think_s: [1.0, 3.0],
            align_both_s: [5.0, 11.0],
            align_position_s: [0.5, 1.5],
            align_orientation_s: [0.5, 2.0],
            phase_change_s: [3.0, 6.0],
            refine_window_m: 0.08,
            refine_speed_m_per_s: 0.01,
            transit_speed_m_per_s: 0.05,
            sample_period_s: 0.02,
            hand_period_s: 0.05,
        }
    }
}

impl TraineeConfig {
    /// Checks that the parameters describe a trainee that finishes: positive spacings, speeds
    /// and periods, ordered ranges, scales ≥ 0.
    pub fn validate(&self) -> Result<()> {
        let positive = [
            ("key_spacing_m", self.key_spacing_m[0]),
            ("hand_speed_m_per_s", self.hand_speed_m_per_s),
            ("hand_rotation_rad_per_s", self.hand_rotation_rad_per_s),
            ("refine_window_m", self.refine_window_m),
            ("refine_speed_m_per_s", self.refine_speed_m_per_s),
            ("transit_speed_m_per_s", self.transit_speed_m_per_s),
            ("sample_period_s", self.sample_period_s),
        ];
        for (name, v) in positive {
            ensure!(v.is_finite() && v > 0.0, "{name} must be > 0, got {v}");
        }
        ensure!(
            self.hand_period_s.is_finite() && self.hand_period_s >= 0.002,
            "hand_period_s must be ≥ 2 ms, got {}",
            self.hand_period_s
        );
        let ranges = [
            ("key_spacing_m", self.key_spacing_m),
            ("think_s", self.think_s),
            ("align_both_s", self.align_both_s),
            ("align_position_s", self.align_position_s),
            ("align_orientation_s", self.align_orientation_s),
            ("phase_change_s", self.phase_change_s),
        ];
        for (name, [lo, hi]) in ranges {
            ensure!(
                lo.is_finite() && hi.is_finite() && 0.0 <= lo && lo <= hi,
                "{name} must be a range 0 ≤ lo ≤ hi, got [{lo}, {hi}]"
            );
        }
        for (name, v) in [
            ("focused_scale", self.focused_scale),
            ("careful_scale", self.careful_scale),
        ] {
            ensure!(v.is_finite() && v >= 0.0, "{name} must be ≥ 0, got {v}");
        }
        Ok(())
    }

    /// The default trainee with this seed.
    pub fn with_seed(seed: u64) -> Self {
        Self {
            seed,
            ..Self::default()
        }
    }
}

/// Sec. 8.3 metrics of a programmed guide.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Metrics {
    /// RMS distance of the guide (every 0.5 mm) to the reference path, m.
    pub d_rmse_m: f64,
    /// RMS error of the tool angle against 45°, rad.
    pub delta_rmse_rad: f64,
    /// Largest distance to the reference path, m.
    pub d_max_m: f64,
    /// Programming time, s (see the module docs for what it covers).
    pub programming_time_s: f64,
    /// Key points of the guide.
    pub key_points: usize,
}

impl Metrics {
    fn from_server(m: &GuideMetrics, programming_time_s: f64) -> Self {
        Self {
            d_rmse_m: m.d_rmse_m,
            delta_rmse_rad: m.delta_rmse_rad,
            d_max_m: m.d_max_m,
            programming_time_s,
            key_points: m.key_points,
        }
    }
}

/// One step of the programming (a guide version).
#[derive(Clone, Debug, PartialEq)]
pub struct Phase {
    /// `one shot`, `phase 1`, `phase 2` or `refinement`.
    pub name: &'static str,
    pub version: u32,
    /// The server's metrics of that version; `programming_time_s` is the version's own
    /// (first record → finish of that recording).
    pub metrics: Metrics,
}

/// What a trainee's run produced.
#[derive(Clone, Debug, PartialEq)]
pub struct Outcome {
    pub mode: Mode,
    pub seed: u64,
    pub guide_id: i64,
    /// The final version.
    pub version: u32,
    /// Metrics of the final version; `programming_time_s` covers the whole process.
    pub metrics: Metrics,
    /// Every version made on the way.
    pub phases: Vec<Phase>,
    /// The refined window along the reference (arc length from its start, m), Iterative only.
    pub refined_window_m: Option<[f64; 2]>,
}
