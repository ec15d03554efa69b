//! Prometheus text exposition (`/metrics`): sessions, ticks, missed deadlines, tick-duration
//! histogram (from the real-time cores' lock-free buckets), WS clients, HTTP requests and
//! latency.

use std::collections::BTreeMap;
use std::fmt::Write;
use std::sync::Mutex;
use std::sync::atomic::{AtomicI64, AtomicU64, Ordering};

/// Upper bounds of the HTTP latency histogram, s.
pub const HTTP_BUCKETS_S: [f64; 10] = [
    0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.5, 2.5,
];

#[derive(Default)]
struct RouteStats {
    /// (status) → count.
    by_status: BTreeMap<u16, u64>,
    buckets: [u64; HTTP_BUCKETS_S.len()],
    count: u64,
    sum_s: f64,
}

/// Counters kept by the server.
#[derive(Default)]
pub struct Metrics {
    http: Mutex<BTreeMap<(String, String), RouteStats>>,
    pub ws_clients: AtomicI64,
    pub ws_frames_sent: AtomicU64,
    pub ws_frames_skipped: AtomicU64,
    pub ws_messages_received: AtomicU64,
    /// Connections the listener closed at a cap ([`crate::net`]).
    pub refused: std::sync::Arc<crate::net::Refused>,
}

impl Metrics {
    /// Records one HTTP request (route is the matched path template).
    pub fn http(&self, method: &str, route: &str, status: u16, seconds: f64) {
        let mut map = self.http.lock().unwrap_or_else(|p| p.into_inner());
        let r = map
            .entry((method.to_string(), route.to_string()))
            .or_default();
        *r.by_status.entry(status).or_default() += 1;
        r.count += 1;
        r.sum_s += seconds;
        for (b, le) in r.buckets.iter_mut().zip(HTTP_BUCKETS_S) {
            if seconds <= le {
                *b += 1;
            }
        }
    }

    /// The exposition text; `sessions` gives (ticks, missed, tick buckets, tick sum ns) per
    /// session and the number of sessions.
    pub fn render(&self, sessions: &[crate::rt::TimingCounters]) -> String {
        let mut out = String::with_capacity(4096);
        let _ = writeln!(
            out,
            "# HELP vguide_sessions Sessions on the server.\n# TYPE vguide_sessions gauge"
        );
        let _ = writeln!(out, "vguide_sessions {}", sessions.len());
        let ticks: u64 = sessions.iter().map(|s| s.ticks).sum();
        let missed: u64 = sessions.iter().map(|s| s.missed).sum();
        let _ = writeln!(
            out,
            "# HELP vguide_ticks_total Control ticks run by live sessions.\n# TYPE vguide_ticks_total counter\nvguide_ticks_total {ticks}"
        );
        let _ = writeln!(
            out,
            "# HELP vguide_missed_deadlines_total Ticks started more than one period late.\n# TYPE vguide_missed_deadlines_total counter\nvguide_missed_deadlines_total {missed}"
        );
        let _ = writeln!(
            out,
            "# HELP vguide_tick_duration_seconds Duration of a control tick.\n# TYPE vguide_tick_duration_seconds histogram"
        );
        let mut cum = 0u64;
        for (i, le) in crate::rt::TICK_BUCKETS_US.iter().enumerate() {
            cum += sessions.iter().map(|s| s.buckets[i]).sum::<u64>();
            let _ = writeln!(
                out,
                "vguide_tick_duration_seconds_bucket{{le=\"{}\"}} {cum}",
                le / 1e6
            );
        }
        cum += sessions
            .iter()
            .map(|s| s.buckets[crate::rt::TICK_BUCKETS_US.len()])
            .sum::<u64>();
        let sum_s: f64 = sessions.iter().map(|s| s.sum_ns as f64 / 1e9).sum();
        let _ = writeln!(
            out,
            "vguide_tick_duration_seconds_bucket{{le=\"+Inf\"}} {cum}"
        );
        let _ = writeln!(out, "vguide_tick_duration_seconds_sum {sum_s}");
        let _ = writeln!(out, "vguide_tick_duration_seconds_count {cum}");
        let _ = writeln!(
            out,
            "# HELP vguide_connections_refused_total Connections closed at a cap, by cap.\n# TYPE vguide_connections_refused_total counter\nvguide_connections_refused_total{{cap=\"per_client\"}} {}\nvguide_connections_refused_total{{cap=\"total\"}} {}",
            self.refused.per_client.load(Ordering::Relaxed),
            self.refused.total.load(Ordering::Relaxed)
        );
        let _ = writeln!(
            out,
            "# HELP vguide_ws_clients Open WebSocket connections.\n# TYPE vguide_ws_clients gauge\nvguide_ws_clients {}",
            self.ws_clients.load(Ordering::Relaxed)
        );
        let _ = writeln!(
            out,
            "# HELP vguide_ws_frames_sent_total State frames sent.\n# TYPE vguide_ws_frames_sent_total counter\nvguide_ws_frames_sent_total {}",
            self.ws_frames_sent.load(Ordering::Relaxed)
        );
        let _ = writeln!(
            out,
            "# HELP vguide_ws_frames_skipped_total Frames not sent because a client was slow (latest-value semantics).\n# TYPE vguide_ws_frames_skipped_total counter\nvguide_ws_frames_skipped_total {}",
            self.ws_frames_skipped.load(Ordering::Relaxed)
        );
        let _ = writeln!(
            out,
            "# HELP vguide_ws_messages_received_total Client messages received.\n# TYPE vguide_ws_messages_received_total counter\nvguide_ws_messages_received_total {}",
            self.ws_messages_received.load(Ordering::Relaxed)
        );
        let map = self.http.lock().unwrap_or_else(|p| p.into_inner());
        let _ = writeln!(
            out,
            "# HELP vguide_http_requests_total HTTP requests.\n# TYPE vguide_http_requests_total counter"
        );
        for ((method, route), r) in map.iter() {
            for (status, n) in &r.by_status {
                let _ = writeln!(
                    out,
                    "vguide_http_requests_total{{method=\"{method}\",route=\"{route}\",status=\"{status}\"}} {n}"
                );
            }
        }
        let _ = writeln!(
            out,
            "# HELP vguide_http_request_duration_seconds HTTP request latency.\n# TYPE vguide_http_request_duration_seconds histogram"
        );
        for ((method, route), r) in map.iter() {
            let labels = format!("method=\"{method}\",route=\"{route}\"");
            for (b, le) in r.buckets.iter().zip(HTTP_BUCKETS_S) {
                let _ = writeln!(
                    out,
                    "vguide_http_request_duration_seconds_bucket{{{labels},le=\"{le}\"}} {b}"
                );
            }
            let _ = writeln!(
                out,
                "vguide_http_request_duration_seconds_bucket{{{labels},le=\"+Inf\"}} {}",
                r.count
            );
            let _ = writeln!(
                out,
                "vguide_http_request_duration_seconds_sum{{{labels}}} {}",
                r.sum_s
            );
            let _ = writeln!(
                out,
                "vguide_http_request_duration_seconds_count{{{labels}}} {}",
                r.count
            );
        }
        out
    }
}
