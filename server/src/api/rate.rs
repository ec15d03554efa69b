//! Session creations per client address (docs/architecture.md §11 "Creating sessions"): a token
//! bucket per address, `--session-creates-per-min` tokens a minute, bursts of up to
//! [`BURST`]. An empty bucket is 429 `rate_limited` with `Retry-After`. Without it, one client
//! filled the session table with 64 anonymous creates (issue 12 finding 7).

use std::collections::HashMap;
use std::net::IpAddr;
use std::sync::Mutex;
use std::time::Instant;

/// Creations a client may make at once before the rate applies.
pub const BURST: f64 = 20.0;
/// Addresses remembered at most; past it, full buckets (idle clients) are forgotten.
const MAX_CLIENTS: usize = 10_000;

/// Token buckets per client address.
pub struct RateLimiter {
    per_s: f64,
    buckets: Mutex<HashMap<IpAddr, (f64, Instant)>>,
}

impl RateLimiter {
    /// `per_min` creations a minute per address (0: unlimited).
    pub fn new(per_min: u32) -> Self {
        Self {
            per_s: f64::from(per_min) / 60.0,
            buckets: Mutex::new(HashMap::new()),
        }
    }

    /// Takes one token for `ip`: `Err(seconds until one is available)` if the bucket is empty.
    pub fn take(&self, ip: IpAddr) -> Result<(), u64> {
        self.take_at(ip, Instant::now())
    }

    fn take_at(&self, ip: IpAddr, now: Instant) -> Result<(), u64> {
        if self.per_s <= 0.0 {
            return Ok(());
        }
        let mut b = self.buckets.lock().unwrap_or_else(|p| p.into_inner());
        if b.len() >= MAX_CLIENTS && !b.contains_key(&ip) {
            let per_s = self.per_s;
            b.retain(|_, (tokens, at)| {
                *tokens + now.saturating_duration_since(*at).as_secs_f64() * per_s < BURST
            });
        }
        let (tokens, at) = b.entry(ip).or_insert((BURST, now));
        *tokens =
            (*tokens + now.saturating_duration_since(*at).as_secs_f64() * self.per_s).min(BURST);
        *at = now;
        if *tokens >= 1.0 {
            *tokens -= 1.0;
            Ok(())
        } else {
            Err(((1.0 - *tokens) / self.per_s).ceil() as u64)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn a_burst_then_the_rate() {
        let r = RateLimiter::new(6); // one per 10 s
        let ip: IpAddr = "10.0.0.1".parse().unwrap();
        let other: IpAddr = "10.0.0.2".parse().unwrap();
        let t0 = Instant::now();
        for _ in 0..BURST as usize {
            assert_eq!(r.take_at(ip, t0), Ok(()));
        }
        assert_eq!(r.take_at(ip, t0), Err(10));
        assert_eq!(
            r.take_at(other, t0),
            Ok(()),
            "another address has its own bucket"
        );
        assert_eq!(r.take_at(ip, t0 + Duration::from_secs(4)), Err(6));
        assert_eq!(r.take_at(ip, t0 + Duration::from_secs(10)), Ok(()));
        assert!(RateLimiter::new(0).take_at(ip, t0).is_ok());
    }
}
