//! Constant-time interval lookup over sorted breakpoints (replaces a binary search on the
//! evaluation hot path).

/// For breakpoints b_0 ≤ b_1 ≤ … ≤ b_m (b_0 < b_m), finds the interval of a query x (the last
/// i with b_i ≤ x, clamped to 0 … m−1) through a uniform bucket grid: the range [b_0, b_m] is
/// cut into M buckets of width w, and bucket k stores the interval holding its left edge
/// b_0 + k·w. A query starts there and steps forward over the (on average fewer than one)
/// breakpoints inside its bucket, so it costs O(1) whatever the number of intervals.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Lookup {
    origin: f64,
    /// 1/w.
    inv_width: f64,
    first: Vec<u32>,
}

/// Buckets per interval.
const BUCKETS_PER_INTERVAL: usize = 4;

impl Lookup {
    /// Builds the grid for non-decreasing finite `breaks` (at least two, not all equal).
    pub fn new(breaks: &[f64]) -> Self {
        let m = breaks.len() - 1;
        let origin = breaks[0];
        let span = breaks[m] - origin;
        let buckets = (BUCKETS_PER_INTERVAL * m).max(1);
        let width = span / buckets as f64;
        let inv_width = if width > 0.0 { 1.0 / width } else { 0.0 };
        let mut first = Vec::with_capacity(buckets);
        let mut i = 0usize;
        for k in 0..buckets {
            let edge = origin + k as f64 * width;
            while i + 1 < m && breaks[i + 1] <= edge {
                i += 1;
            }
            first.push(i as u32);
        }
        Self {
            origin,
            inv_width,
            first,
        }
    }

    /// The interval of x in `breaks` (the same slice the lookup was built from).
    #[inline(always)]
    pub fn find(&self, breaks: &[f64], x: f64) -> usize {
        let m = breaks.len() - 1;
        let k = ((x - self.origin) * self.inv_width).max(0.0) as usize;
        let mut i = self.first[k.min(self.first.len() - 1)] as usize;
        // Rounding in k can start one bucket late; step back if so.
        while i > 0 && breaks[i] > x {
            i -= 1;
        }
        // The usual single step over a breakpoint inside the bucket, without a branch (a query
        // is as likely to fall before as after it, so a branch would be mispredicted often).
        if i + 1 < m {
            i += usize::from(breaks[i + 1] <= x);
        }
        while i + 1 < m && breaks[i + 1] <= x {
            i += 1;
        }
        i
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn agrees_with_binary_search() {
        let breaks: Vec<f64> = (0..50)
            .map(|i| (i as f64).powi(3) * 1e-3 + i as f64 * 1e-6)
            .collect();
        let l = Lookup::new(&breaks);
        let m = breaks.len() - 1;
        let last = breaks[m];
        let mut xs: Vec<f64> = (0..=100_000).map(|k| last * k as f64 / 100_000.0).collect();
        xs.extend(breaks.iter().copied());
        xs.extend(breaks.iter().map(|b| b * (1.0 - 1e-16)));
        for x in xs {
            let x = x.clamp(breaks[0], last);
            let want = breaks
                .partition_point(|&b| b <= x)
                .saturating_sub(1)
                .min(m - 1);
            assert_eq!(l.find(&breaks, x), want, "x = {x}");
        }
    }
}
