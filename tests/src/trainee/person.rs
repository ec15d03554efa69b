//! The person model: bias, place-dependent wander and unsteadiness of position and
//! orientation, as sums of sinusoids (docs/trainee.md, "The model").

use super::*;

/// A sum of sinusoids with unit RMS: Σ a·sin(2π·f·x + φ), a = √(2/n).
#[derive(Clone, Debug)]
pub(super) struct Sines {
    pub(super) terms: Vec<(f64, f64)>,
    pub(super) amplitude: f64,
}

impl Sines {
    /// `n` terms, frequencies log-uniform in `band` (per unit of x).
    pub(super) fn new(rng: &mut Rng, n: usize, band: [f64; 2]) -> Self {
        let terms = (0..n)
            .map(|_| {
                let f = (band[0].ln() + (band[1].ln() - band[0].ln()) * rng.uniform()).exp();
                (f, TAU * rng.uniform())
            })
            .collect();
        Self {
            terms,
            amplitude: (2.0 / n as f64).sqrt(),
        }
    }

    pub(super) fn at(&self, x: f64) -> f64 {
        self.terms
            .iter()
            .map(|&(f, phase)| self.amplitude * (TAU * f * x + phase).sin())
            .sum()
    }
}

/// Three independent [`Sines`].
#[derive(Clone, Debug)]
pub(super) struct Sines3(pub(super) [Sines; 3]);

impl Sines3 {
    pub(super) fn new(rng: &mut Rng, n: usize, band: [f64; 2]) -> Self {
        Self(std::array::from_fn(|_| Sines::new(rng, n, band)))
    }

    pub(super) fn at(&self, x: f64) -> Vector3<f64> {
        Vector3::new(self.0[0].at(x), self.0[1].at(x), self.0[2].at(x))
    }
}

/// The person's error patterns at unit amplitude (scaled by [`Imperfections`] and the scale c).
#[derive(Clone, Debug)]
pub(super) struct Person {
    pub(super) position_bias: Vector3<f64>,
    pub(super) position_wander: Sines3,
    pub(super) position_tremor: Sines3,
    pub(super) orientation_bias: Vector3<f64>,
    pub(super) orientation_wander: Sines3,
    pub(super) orientation_tremor: Sines3,
    pub(super) imp: Imperfections,
}

/// Wavelengths of the place-dependent wander: 6–25 cm (as frequencies per metre).
pub(super) const WANDER_BAND_PER_M: [f64; 2] = [1.0 / 0.25, 1.0 / 0.06];
/// Band of the unsteadiness, Hz.
pub(super) const TREMOR_BAND_HZ: [f64; 2] = [0.2, 1.5];

impl Person {
    pub(super) fn new(seed: u64, imp: Imperfections) -> Self {
        let mut rng = Rng::stream(seed, STREAM_PERSON);
        Self {
            position_bias: rng.normal3(),
            position_wander: Sines3::new(&mut rng, 3, WANDER_BAND_PER_M),
            position_tremor: Sines3::new(&mut rng, 4, TREMOR_BAND_HZ),
            orientation_bias: rng.normal3(),
            orientation_wander: Sines3::new(&mut rng, 3, WANDER_BAND_PER_M),
            orientation_tremor: Sines3::new(&mut rng, 4, TREMOR_BAND_HZ),
            imp,
        }
    }

    /// Position error at arc length `u` and time `t`, world, m.
    pub(super) fn position_error(&self, scale: f64, u: f64, t: f64) -> Vector3<f64> {
        (self.position_bias * self.imp.position_bias_m
            + self.position_wander.at(u) * self.imp.position_wander_m
            + self.position_tremor.at(t) * self.imp.tremor_m)
            * scale
    }

    /// Unsteadiness only, world, m.
    pub(super) fn tremor(&self, scale: f64, t: f64) -> Vector3<f64> {
        self.position_tremor.at(t) * (self.imp.tremor_m * scale)
    }

    /// Orientation error at `u`, `t`: a rotation vector in the tool frame, rad.
    pub(super) fn orientation_error(&self, scale: f64, u: f64, t: f64) -> UnitQuaternion<f64> {
        UnitQuaternion::from_scaled_axis(
            (self.orientation_bias * self.imp.orientation_bias_rad
                + self.orientation_wander.at(u) * self.imp.orientation_wander_rad
                + self.orientation_tremor.at(t) * self.imp.orientation_tremor_rad)
                * scale,
        )
    }
}
