//! What the hostile client's heavy requests did (issue 12, findings 9 and 10), against the real
//! `vguide-server` binary: 200 × `GET …/samples?count=10000` on a 10 000-key guide, 40 at a
//! time, while `/healthz` is asked every 20 ms.
//!
//! - Finding 9: the heavy work runs on the bounded blocking pool (`compute.rs`), so `/healthz`
//!   keeps answering. Asserted: every probe answered 200 within 1 s (the latencies, printed,
//!   are a benchmark's figure; README "Performance").
//!   A viewer of a realtime session at 60 Hz keeps getting frames (at least half of them;
//!   their ages are printed).
//! - Finding 10: memory is given back. Asserted: the server's resident set is under 200 MB
//!   within 10 s of the load's end (it held ~1.7 GB before the fix).

mod procs;

use serde_json::{Value, json};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// `VmRSS` / `VmHWM` of a process, MB.
fn memory_mb(pid: u32, field: &str) -> f64 {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).expect("proc status");
    status
        .lines()
        .find_map(|l| l.strip_prefix(field))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<f64>().ok())
        .map(|kb| kb / 1024.0)
        .unwrap_or_else(|| panic!("no {field} in /proc/{pid}/status"))
}

fn pct(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() as f64 * q).ceil() as usize).clamp(1, v.len()) - 1]
}

/// 10 000 key points on a helix, 1 mm apart, the tool turning about its axis.
fn big_guide() -> Value {
    let key_points: Vec<Value> = (0..10_000)
        .map(|i| {
            let a = i as f64 * 0.01;
            let half = 0.5 * (a * 0.05);
            json!({
                "position": [0.4 + 0.05 * a.cos(), 0.05 * a.sin(), 0.3 + 1e-4 * i as f64],
                "orientation": [0.0, half.cos(), half.sin(), 0.0],
            })
        })
        .collect();
    json!({ "name": "helix", "key_points": key_points })
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn heavy_requests_leave_healthz_answering_and_memory_returned() {
    let dir = tempfile::tempdir().unwrap();
    let url = format!("sqlite://{}", dir.path().join("vguide.db").display());
    let (server, port) = procs::start(&url, &["--log", "warn"]);
    let pid = server.id();
    let base = format!("http://127.0.0.1:{port}");
    let http = reqwest::Client::new();
    let rss0 = memory_mb(pid, "VmRSS:");
    let r = http
        .post(format!("{base}/api/v1/guides"))
        .header("content-type", "application/json")
        .body(big_guide().to_string())
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 201, "{}", r.text().await.unwrap_or_default());
    let created: Value = serde_json::from_str(&r.text().await.unwrap()).unwrap();
    let id = created["id"].as_i64().unwrap();

    // /healthz every 20 ms on its own client, for as long as the load runs.
    let done = Arc::new(AtomicBool::new(false));
    let prober = {
        let (done, base) = (done.clone(), base.clone());
        tokio::spawn(async move {
            let http = reqwest::Client::new();
            let mut lat_ms = Vec::new();
            while !done.load(Ordering::Relaxed) {
                let t0 = Instant::now();
                let r = tokio::time::timeout(
                    Duration::from_secs(1),
                    http.get(format!("{base}/healthz")).send(),
                )
                .await;
                let ok = matches!(&r, Ok(Ok(resp)) if resp.status() == 200);
                assert!(ok, "/healthz did not answer 200 within 1 s: {r:?}");
                lat_ms.push(t0.elapsed().as_secs_f64() * 1e3);
                tokio::time::sleep(Duration::from_millis(20)).await;
            }
            lat_ms
        })
    };
    // A viewer of a realtime session, its frames' ages measured for as long as the load runs.
    let r = http
        .post(format!("{base}/api/v1/sessions"))
        .header("content-type", "application/json")
        .body(json!({ "clock": "realtime" }).to_string())
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 201);
    let session: Value = serde_json::from_str(&r.text().await.unwrap()).unwrap();
    let ws_url = format!("{}?rate_hz=60", session["ws_url"].as_str().unwrap());
    let viewer = {
        let done = done.clone();
        let (mut ws, _) = tokio_tungstenite::connect_async(ws_url.as_str())
            .await
            .expect("WebSocket");
        tokio::spawn(async move {
            use futures_util::StreamExt;
            let mut age_ms = Vec::new();
            while !done.load(Ordering::Relaxed) {
                let msg = tokio::time::timeout(Duration::from_secs(1), ws.next()).await;
                let Ok(Some(Ok(msg))) = msg else {
                    panic!("no WebSocket frame within 1 s: {msg:?}");
                };
                let Ok(text) = msg.into_text() else { continue };
                let v: Value = serde_json::from_str(&text).unwrap();
                if v["type"] == "state" {
                    let now_ms = std::time::SystemTime::now()
                        .duration_since(std::time::UNIX_EPOCH)
                        .unwrap()
                        .as_secs_f64()
                        * 1e3;
                    age_ms.push(now_ms - v["server_time_ms"].as_f64().unwrap());
                }
            }
            age_ms
        })
    };
    let t0 = Instant::now();
    let gate = Arc::new(tokio::sync::Semaphore::new(40));
    let mut tasks = Vec::new();
    for _ in 0..200 {
        let (gate, http) = (gate.clone(), http.clone());
        let url = format!("{base}/api/v1/guides/{id}/samples?count=10000");
        tasks.push(tokio::spawn(async move {
            let _permit = gate.acquire_owned().await.unwrap();
            let r = http.get(&url).send().await.unwrap();
            assert_eq!(r.status(), 200);
            r.bytes().await.unwrap().len()
        }));
    }
    let mut bytes = 0;
    for t in tasks {
        bytes += t.await.unwrap();
    }
    let load_s = t0.elapsed().as_secs_f64();
    let peak = memory_mb(pid, "VmHWM:");
    done.store(true, Ordering::Relaxed);
    let mut lat_ms = prober.await.unwrap();
    let mut age_ms = viewer.await.unwrap();
    eprintln!(
        "200 × 10 000 samples ({:.0} MB of JSON) in {load_s:.1} s; /healthz × {}: p50 {:.1} ms, \
         p99 {:.1} ms, max {:.1} ms; WS state frames × {}: age p50 {:.1} ms, p99 {:.1} ms, \
         max {:.1} ms",
        bytes as f64 / 1e6,
        lat_ms.len(),
        pct(&mut lat_ms, 0.5),
        pct(&mut lat_ms, 0.99),
        pct(&mut lat_ms, 1.0),
        age_ms.len(),
        pct(&mut age_ms, 0.5),
        pct(&mut age_ms, 0.99),
        pct(&mut age_ms, 1.0)
    );
    assert!(
        age_ms.len() as f64 >= 30.0 * load_s,
        "{} frames in {load_s:.1} s at 60 Hz",
        age_ms.len()
    );

    // Memory: back under 200 MB once the load is over.
    let t1 = Instant::now();
    let rss = loop {
        let rss = memory_mb(pid, "VmRSS:");
        if rss < 200.0 || t1.elapsed() > Duration::from_secs(10) {
            break rss;
        }
        tokio::time::sleep(Duration::from_millis(200)).await;
    };
    eprintln!(
        "resident memory: {rss0:.0} MB at start, peak {peak:.0} MB, {rss:.0} MB {:.1} s after",
        t1.elapsed().as_secs_f64()
    );
    assert!(rss < 200.0, "{rss:.0} MB resident after the load");
    // Still serving.
    let r = http.get(format!("{base}/healthz")).send().await.unwrap();
    assert_eq!(r.status(), 200);
}

/// Opens a connection from `from` (a loopback address: each is another client to the server)
/// and sends half a request head. `Ok(None)` if the server closed it within `quick`
/// (refused at a cap), `Ok(Some(stream))` if it holds it open.
async fn half_open(
    from: std::net::IpAddr,
    port: u16,
    quick: Duration,
) -> std::io::Result<Option<tokio::net::TcpStream>> {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let socket = tokio::net::TcpSocket::new_v4()?;
    socket.bind((from, 0).into())?;
    let mut s = socket.connect(([127, 0, 0, 1], port).into()).await?;
    // A refused connection may be reset before the head is written.
    let _ = s
        .write_all(b"GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\n")
        .await;
    let mut buf = [0u8; 64];
    match tokio::time::timeout(quick, s.read(&mut buf)).await {
        Ok(_) => Ok(None), // EOF, reset or an answer: not held
        Err(_) => Ok(Some(s)),
    }
}

/// Issue 12 finding 6: ~20 000 half-open connections took the descriptors and `/healthz`
/// stopped answering. Now one address past `--max-connections-per-client` (256) is closed at
/// once, so 20 000 attempts from it leave 256 held, and `/healthz` from another address is
/// answered throughout. Asserted: 256 held, the rest closed within 1 s each, every probe
/// answered 200 within 1 s (latencies printed).
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn twenty_thousand_half_open_connections_leave_healthz_answering() {
    let dir = tempfile::tempdir().unwrap();
    let url = format!("sqlite://{}", dir.path().join("vguide.db").display());
    // Held connections stay held for the whole flood (not freed by the 10 s default).
    let (_server, port) = procs::start(&url, &["--log", "warn", "--header-timeout-s", "60"]);
    let base = format!("http://127.0.0.1:{port}");
    let done = Arc::new(AtomicBool::new(false));
    let prober = {
        let (done, base) = (done.clone(), base.clone());
        tokio::spawn(async move {
            let http = reqwest::Client::new();
            let mut lat_ms = Vec::new();
            while !done.load(Ordering::Relaxed) {
                let t0 = Instant::now();
                let r = tokio::time::timeout(
                    Duration::from_secs(1),
                    http.get(format!("{base}/healthz")).send(),
                )
                .await;
                let ok = matches!(&r, Ok(Ok(resp)) if resp.status() == 200);
                assert!(ok, "/healthz did not answer 200 within 1 s: {r:?}");
                lat_ms.push(t0.elapsed().as_secs_f64() * 1e3);
                tokio::time::sleep(Duration::from_millis(20)).await;
            }
            lat_ms
        })
    };
    let attacker: std::net::IpAddr = [127, 0, 0, 2].into();
    let t0 = Instant::now();
    let mut held = Vec::new();
    let mut refused = 0usize;
    for _batch in 0..40 {
        let attempts: Vec<_> = (0..500)
            .map(|_| tokio::spawn(half_open(attacker, port, Duration::from_secs(1))))
            .collect();
        for a in attempts {
            match a.await.unwrap() {
                Ok(Some(s)) => held.push(s),
                Ok(None) => refused += 1,
                Err(e) => panic!("connecting: {e}"),
            }
        }
    }
    let flood_s = t0.elapsed().as_secs_f64();
    done.store(true, Ordering::Relaxed);
    let mut lat_ms = prober.await.unwrap();
    eprintln!(
        "20 000 half-open connections in {flood_s:.1} s: {} held, {refused} refused; \
         /healthz × {}: p50 {:.1} ms, p99 {:.1} ms, max {:.1} ms",
        held.len(),
        lat_ms.len(),
        pct(&mut lat_ms, 0.5),
        pct(&mut lat_ms, 0.99),
        pct(&mut lat_ms, 1.0)
    );
    assert_eq!(held.len(), 256, "the per-client cap");
    assert_eq!(refused, 20_000 - 256);
}
