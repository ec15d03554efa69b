//! Findings and the finiteness checks the targets share.

use nalgebra::{Isometry3, Quaternion, Vector3};

/// An output that breaks what the code promises (e.g. a NaN from finite inputs).
#[derive(Debug, Clone, PartialEq)]
pub struct Finding(pub String);

impl std::fmt::Display for Finding {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

/// `Err` naming `what` unless every value is finite.
pub fn finite<'a>(what: &str, values: impl IntoIterator<Item = &'a f64>) -> Result<(), Finding> {
    let values: Vec<f64> = values.into_iter().copied().collect();
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(Finding(format!("{what} is not finite: {values:?}")))
    }
}

pub fn finite_v3(what: &str, v: &Vector3<f64>) -> Result<(), Finding> {
    finite(what, v.iter())
}

pub fn finite_q(what: &str, q: &Quaternion<f64>) -> Result<(), Finding> {
    finite(what, q.coords.iter())
}

pub fn finite_iso(what: &str, t: &Isometry3<f64>) -> Result<(), Finding> {
    finite(what, t.translation.vector.iter())?;
    finite(what, t.rotation.coords.iter())
}

/// Reads control values from the bytes after a target's main input; zeros once exhausted,
/// so a corpus file without control bytes is still a complete input.
pub struct Control<'a> {
    bytes: &'a [u8],
}

impl<'a> Control<'a> {
    pub fn new(bytes: &'a [u8]) -> Self {
        Self { bytes }
    }

    pub fn byte(&mut self) -> u8 {
        match self.bytes.split_first() {
            Some((b, rest)) => {
                self.bytes = rest;
                *b
            }
            None => 0,
        }
    }

    /// In [0, 1].
    pub fn unit(&mut self) -> f64 {
        f64::from(self.byte()) / 255.0
    }

    /// In [−1, 1].
    pub fn signed(&mut self) -> f64 {
        2.0 * self.unit() - 1.0
    }

    /// One of a few magnitudes from 1e-12 to 1e3 (scale of a perturbation).
    pub fn scale(&mut self) -> f64 {
        const SCALES: [f64; 8] = [0.0, 1e-12, 1e-9, 1e-6, 1e-3, 0.1, 1.0, 1e3];
        SCALES[usize::from(self.byte() % 8)]
    }

    /// Any finite f64 from 8 bytes (0 for NaN and infinities).
    pub fn raw(&mut self) -> f64 {
        let b: [u8; 8] = std::array::from_fn(|_| self.byte());
        let v = f64::from_le_bytes(b);
        if v.is_finite() { v } else { 0.0 }
    }
}
