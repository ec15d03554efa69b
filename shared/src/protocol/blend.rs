//! Several guides in one session (`PUT /api/v1/sessions/{id}/guides`) and what state frames
//! show of them (docs/blending.md).

use serde::{Deserialize, Serialize};

/// At most this many guides run in one session, each with its own virtual mechanism.
pub const MAX_GUIDES: usize = 8;

/// How the guides' wrenches are weighted (docs/blending.md "Weights").
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum BlendMode {
    /// One guide, weight 1 (what `PUT …/guide` attaches).
    #[default]
    Single,
    /// w_i ∝ exp(−d_i²/2σ²), normalized (Raiola et al. 2017).
    Probabilistic,
    /// The nearest guide, switched with hysteresis and handed over smoothly.
    Nearest,
}

/// Default σ of the probabilistic weights, m (L-weighted pose distance).
pub const DEFAULT_SIGMA_M: f64 = 0.02;
/// Default hysteresis of the nearest guide, m.
pub const DEFAULT_HYSTERESIS_M: f64 = 0.005;
/// Default capacity of the energy tank, J.
pub const DEFAULT_TANK_MAX_J: f64 = 0.5;

fn default_sigma_m() -> f64 {
    DEFAULT_SIGMA_M
}
fn default_hysteresis_m() -> f64 {
    DEFAULT_HYSTERESIS_M
}
fn default_tank_max_j() -> f64 {
    DEFAULT_TANK_MAX_J
}
fn default_true() -> bool {
    true
}

/// One guide of a set: a guide id and optionally a version (default: its latest version at
/// the time of the request; a set does not follow later versions).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct GuideSelector {
    pub id: i64,
    #[serde(default)]
    pub version: Option<u32>,
}

/// `PUT /api/v1/sessions/{id}/guides`: the guides a session follows at once and how their
/// wrenches are blended (docs/blending.md).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct SetGuidesRequest {
    /// 1 to 8 distinct guides (`single`: exactly one); or none, with `library`.
    #[serde(default)]
    pub guides: Vec<GuideSelector>,
    /// Follow every guide of this library instead (1 to 8 guides, each following its new
    /// versions); a demonstration the viewer finishes is then clustered into the library,
    /// and a new guide it makes joins the set (docs/blending.md "Libraries").
    #[serde(default)]
    pub library: Option<i64>,
    #[serde(default)]
    pub blend: BlendMode,
    /// σ of `probabilistic`, m (> 0).
    #[serde(default = "default_sigma_m")]
    pub sigma_m: f64,
    /// How much nearer another guide must be before `nearest` switches to it, m (≥ 0).
    #[serde(default = "default_hysteresis_m")]
    pub hysteresis_m: f64,
    /// Keep the blend passive with an energy tank (docs/blending.md "Passivity"). Turning it
    /// off is for experiments: weight changes then inject energy.
    #[serde(default = "default_true")]
    pub energy_tank: bool,
    /// Capacity of the energy tank, J (> 0).
    #[serde(default = "default_tank_max_j")]
    pub tank_max_j: f64,
}

impl Default for SetGuidesRequest {
    /// No guides, `single`, and the documented defaults (what `{}` deserializes to).
    fn default() -> Self {
        Self {
            guides: Vec::new(),
            library: None,
            blend: BlendMode::Single,
            sigma_m: DEFAULT_SIGMA_M,
            hysteresis_m: DEFAULT_HYSTERESIS_M,
            energy_tank: true,
            tank_max_j: DEFAULT_TANK_MAX_J,
        }
    }
}

impl SetGuidesRequest {
    /// The blending parameters of the request.
    pub fn params(&self) -> BlendParams {
        BlendParams {
            blend: self.blend,
            sigma_m: self.sigma_m,
            hysteresis_m: self.hysteresis_m,
            energy_tank: self.energy_tank,
            tank_max_j: self.tank_max_j,
        }
    }
}

/// How a session blends its guides.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct BlendParams {
    pub blend: BlendMode,
    /// σ of `probabilistic`, m.
    pub sigma_m: f64,
    /// Hysteresis of `nearest`, m.
    pub hysteresis_m: f64,
    /// Whether the energy tank keeps the blend passive.
    pub energy_tank: bool,
    /// Capacity of the energy tank, J.
    pub tank_max_j: f64,
}

impl Default for BlendParams {
    fn default() -> Self {
        Self {
            blend: BlendMode::Single,
            sigma_m: DEFAULT_SIGMA_M,
            hysteresis_m: DEFAULT_HYSTERESIS_M,
            energy_tank: true,
            tank_max_j: DEFAULT_TANK_MAX_J,
        }
    }
}

impl BlendParams {
    /// Checks every value; returns the offending field and why.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        if !(self.sigma_m.is_finite() && self.sigma_m > 0.0) {
            return Err(("sigma_m", "must be a finite number > 0 (m)".into()));
        }
        if !(self.hysteresis_m.is_finite() && self.hysteresis_m >= 0.0) {
            return Err(("hysteresis_m", "must be a finite number ≥ 0 (m)".into()));
        }
        if !(self.tank_max_j.is_finite() && self.tank_max_j > 0.0) {
            return Err(("tank_max_j", "must be a finite number > 0 (J)".into()));
        }
        Ok(())
    }
}

/// One guide of the session's set as a state frame shows it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct GuideWeight {
    pub id: i64,
    pub version: u32,
    /// s_i of the guide's virtual mechanism, m.
    pub s: f64,
    /// w_i, in [0, 1]; the weights sum to at most 1.
    pub weight: f64,
    /// d_i = ‖X − X_vm,i‖_L, the L-weighted distance of the tool to the guide's VM, m.
    pub distance_m: f64,
}

/// The session's guide set in a state frame (present while at least one guide is attached).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct BlendState {
    pub params: BlendParams,
    /// Every guide of the set, in the order of the request.
    pub guides: Vec<GuideWeight>,
    /// Index in `guides` of the followed guide (the largest weight): its VM is the state's `vm`.
    pub followed: usize,
    /// Energy in the tank, J (docs/blending.md "Passivity").
    pub tank_j: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_request_is_what_an_empty_body_means() {
        let empty: SetGuidesRequest = serde_json::from_str("{}").unwrap();
        assert_eq!(empty, SetGuidesRequest::default());
        assert_eq!(empty.params(), BlendParams::default());
    }
}
