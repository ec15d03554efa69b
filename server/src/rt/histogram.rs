//! Fixed-size timing histograms of the real-time loop.

use vguide_shared::protocol::Percentiles;

/// Log-linear histogram of durations (16 buckets per octave, ~4 % resolution), fixed size.
#[derive(Clone, Debug)]
pub struct Histogram {
    counts: [u64; Self::BUCKETS],
    total: u64,
    max_ns: u64,
}

impl Default for Histogram {
    fn default() -> Self {
        Self {
            counts: [0; Self::BUCKETS],
            total: 0,
            max_ns: 0,
        }
    }
}

impl Histogram {
    const SUB_BITS: u32 = 4;
    const BUCKETS: usize = 32 + 36 * 16;

    #[inline]
    fn index(ns: u64) -> usize {
        if ns < 32 {
            return ns as usize;
        }
        let e = 63 - ns.leading_zeros(); // ≥ 5
        let sub = (ns >> (e - Self::SUB_BITS)) & 15;
        (32 + (e as usize - 5) * 16 + sub as usize).min(Self::BUCKETS - 1)
    }

    /// Midpoint of a bucket, ns.
    fn value(index: usize) -> f64 {
        if index < 32 {
            return index as f64;
        }
        let e = (index - 32) / 16 + 5;
        let sub = ((index - 32) % 16) as u64;
        let lo = (16 + sub) << (e as u32 - Self::SUB_BITS);
        let width = 1u64 << (e as u32 - Self::SUB_BITS);
        lo as f64 + width as f64 / 2.0
    }

    #[inline]
    pub fn record(&mut self, ns: u64) {
        self.counts[Self::index(ns)] += 1;
        self.total += 1;
        self.max_ns = self.max_ns.max(ns);
    }

    /// Quantile q ∈ [0, 1], ns (bucket midpoint; the max is exact).
    pub fn quantile_ns(&self, q: f64) -> f64 {
        if self.total == 0 {
            return 0.0;
        }
        let rank = ((q * self.total as f64).ceil() as u64).clamp(1, self.total);
        let mut seen = 0;
        for (i, &c) in self.counts.iter().enumerate() {
            seen += c;
            if seen >= rank {
                return Self::value(i).min(self.max_ns as f64);
            }
        }
        self.max_ns as f64
    }

    pub fn max_ns(&self) -> u64 {
        self.max_ns
    }

    pub fn count(&self) -> u64 {
        self.total
    }

    /// p50 / p99 / max in µs.
    pub fn percentiles_us(&self) -> Percentiles {
        Percentiles {
            p50: self.quantile_ns(0.5) / 1e3,
            p99: self.quantile_ns(0.99) / 1e3,
            max: self.max_ns as f64 / 1e3,
        }
    }

    /// Adds another histogram (for aggregate reports).
    pub fn merge(&mut self, other: &Histogram) {
        for (a, b) in self.counts.iter_mut().zip(other.counts.iter()) {
            *a += b;
        }
        self.total += other.total;
        self.max_ns = self.max_ns.max(other.max_ns);
    }
}

/// Timing statistics of one session.
#[derive(Clone, Debug, Default)]
pub struct SessionTiming {
    pub tick: Histogram,
    pub lateness: Histogram,
    pub missed_deadlines: u64,
}
