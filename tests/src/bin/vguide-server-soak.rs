//! Server soak: M realtime sessions (guided, an operator pushing over REST) and N WebSocket
//! viewers at 60 Hz (frames in `--encoding json|binary`) against the real `vguide-server`
//! binary for T seconds → the machine's floor (a thread of this process that only sleeps to
//! 1 ms absolute deadlines, in the same run), missed deadlines, lateness and tick time, frame
//! latency, frames per viewer, server CPU and CPU per core; then REST latency of guide create,
//! sample and edit while the sessions run.
//!
//! `cargo build --release -p vguide-server -p vguide-tests && target/release/vguide-server-soak
//!  --sessions 32 --viewers 200 --seconds 20 --encoding binary [--guides 8]`

use anyhow::{Context, Result, bail};
use futures_util::StreamExt;
use serde_json::{Value, json};
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};
use tokio::sync::Mutex;
use vguide_tests::Api;

struct Args {
    sessions: usize,
    viewers: usize,
    seconds: f64,
    server: PathBuf,
    /// `json` or `binary` (`?encoding=`).
    encoding: String,
    /// Extra arguments for the server (`--server-arg --rt-cpus=1`, repeatable).
    server_args: Vec<String>,
    /// `SCHED_FIFO` priority of the floor thread (0: the normal scheduler), to compare with
    /// workers at that priority.
    floor_fifo: i32,
    /// Guides per session (1: `guide_id` at creation; more: a `probabilistic` set of copies
    /// of the guide 1 cm apart, docs/blending.md).
    guides: usize,
}

fn parse() -> Result<Args> {
    let exe = std::env::current_exe()?;
    let mut a = Args {
        sessions: 32,
        viewers: 200,
        seconds: 20.0,
        server: exe.with_file_name("vguide-server"),
        encoding: "json".into(),
        server_args: Vec::new(),
        floor_fifo: 0,
        guides: 1,
    };
    let mut it = std::env::args().skip(1);
    while let Some(f) = it.next() {
        let mut v = || it.next().with_context(|| format!("{f} needs a value"));
        match f.as_str() {
            "--sessions" => a.sessions = v()?.parse()?,
            "--viewers" => a.viewers = v()?.parse()?,
            "--seconds" => a.seconds = v()?.parse()?,
            "--server" => a.server = v()?.into(),
            "--server-arg" => a.server_args.push(v()?),
            "--floor-fifo" => a.floor_fifo = v()?.parse()?,
            "--guides" => {
                a.guides = v()?.parse()?;
                if !(1..=8).contains(&a.guides) {
                    bail!("--guides is 1 to 8");
                }
            }
            "--encoding" => {
                a.encoding = v()?;
                if !["json", "binary"].contains(&a.encoding.as_str()) {
                    bail!("--encoding is json or binary");
                }
            }
            other => bail!("unknown flag {other}"),
        }
    }
    Ok(a)
}

fn cpu_ticks(pid: u32) -> Result<u64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat"))?;
    let f: Vec<&str> = stat
        .rsplit_once(')')
        .context("stat")?
        .1
        .split_whitespace()
        .collect();
    Ok(f[11].parse::<u64>()? + f[12].parse::<u64>()?)
}

/// Busy and total jiffies of each CPU (`/proc/stat`).
fn cpu_cores() -> Result<Vec<(u64, u64)>> {
    let stat = std::fs::read_to_string("/proc/stat")?;
    Ok(stat
        .lines()
        .filter(|l| l.starts_with("cpu") && l.as_bytes().get(3).is_some_and(u8::is_ascii_digit))
        .map(|l| {
            let f: Vec<u64> = l
                .split_whitespace()
                .skip(1)
                .filter_map(|x| x.parse().ok())
                .collect();
            let total: u64 = f.iter().sum();
            // idle + iowait are not busy.
            let idle = f.get(3).copied().unwrap_or(0) + f.get(4).copied().unwrap_or(0);
            (total - idle, total)
        })
        .collect())
}

/// The floor: a thread that sleeps to 1 ms absolute deadlines until `stop`; returns
/// (deadlines, missed: woke more than one period late).
fn floor_thread(stop: Arc<AtomicBool>, fifo: i32) -> std::thread::JoinHandle<(u64, u64)> {
    std::thread::spawn(move || {
        if fifo > 0
            && let Err(e) = vguide_server::rtprio::set_current_thread_fifo(fifo)
        {
            eprintln!("floor thread: no SCHED_FIFO {fifo}: {e}");
        }
        let period = Duration::from_millis(1);
        let mut next = Instant::now() + period;
        let (mut n, mut missed) = (0u64, 0u64);
        while !stop.load(Ordering::Relaxed) {
            if let Some(d) = next.checked_duration_since(Instant::now()) {
                std::thread::sleep(d);
            }
            let now = Instant::now();
            n += 1;
            if now > next + period {
                missed += 1;
                // Start over from now, as the server's loop does.
                next = now;
            }
            next += period;
        }
        (n, missed)
    })
}

fn now_ms() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64() * 1e3)
}

fn pct(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() as f64 * q).ceil() as usize).clamp(1, v.len()) - 1]
}

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() -> Result<()> {
    let a = parse()?;
    let dir = tempfile::tempdir()?;
    let port = std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port();
    let mut child = Command::new(&a.server)
        .args(["--bind", &format!("127.0.0.1:{port}"), "--db"])
        .arg(dir.path().join("soak.db"))
        .args([
            "--max-sessions",
            &a.sessions.max(1).to_string(),
            "--log",
            "warn",
            // Its sessions are created back to back from one address.
            "--session-creates-per-min",
            "0",
        ])
        .args(&a.server_args)
        .stdout(Stdio::null())
        .spawn()
        .with_context(|| {
            format!(
                "starting {} (build it first: cargo build --release -p vguide-server)",
                a.server.display()
            )
        })?;
    let base = format!("http://127.0.0.1:{port}");
    let api = Api::new(&base);
    let t0 = Instant::now();
    while api.get("/healthz").await.is_err() {
        if t0.elapsed() > Duration::from_secs(20) {
            bail!("server did not start");
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let kps: Vec<_> = (0..20)
        .map(|i| {
            let t = i as f64 * 0.1;
            json!({ "position": [0.45 + 0.1 * (1.0 - t.cos()), 0.05 + 0.15 * t.sin(), 0.35], "orientation": [0, 1, 0, 0] })
        })
        .collect();
    let g = api.create_guide("soak", &json!(kps)).await?;
    let gid = g["id"].as_i64().unwrap_or(1);
    let mut set = vec![json!({ "id": gid })];
    for k in 1..a.guides {
        let shifted: Vec<Value> = kps
            .iter()
            .map(|kp| {
                let mut kp = kp.clone();
                kp["position"][1] =
                    json!(kp["position"][1].as_f64().unwrap_or(0.0) + 0.01 * k as f64);
                kp
            })
            .collect();
        let v = api
            .create_guide(&format!("soak {k}"), &json!(shifted))
            .await?;
        set.push(json!({ "id": v["id"] }));
    }
    let mut sessions = Vec::new();
    for _ in 0..a.sessions {
        let s = api
            .create_session(&json!({ "clock": "realtime", "guide_id": gid, "mode": "guided" }))
            .await?;
        if a.guides > 1 {
            let body = json!({ "guides": set, "blend": "probabilistic" });
            let r = api.put(&s.path("/guides"), Some(&s.token), &body).await?;
            if !r.status.is_success() {
                bail!("attach the set: {} {}", r.status, r.json);
            }
        }
        sessions.push(s);
    }
    // Viewers, spread over the sessions.
    let stop = Arc::new(AtomicBool::new(false));
    let frames = Arc::new(AtomicU64::new(0));
    let latencies = Arc::new(Mutex::new(Vec::<f64>::new()));
    let mut tasks = Vec::new();
    for i in 0..a.viewers {
        let s = sessions[i % sessions.len()].clone();
        let (stop, frames, latencies) = (stop.clone(), frames.clone(), latencies.clone());
        let encoding = a.encoding.clone();
        tasks.push(tokio::spawn(async move {
            let Ok(mut ws) = s.ws_encoded(60.0, false, &encoding).await else {
                return;
            };
            let mut local = Vec::new();
            while !stop.load(Ordering::Relaxed) {
                match tokio::time::timeout(Duration::from_secs(1), ws.ws.next()).await {
                    Ok(Some(Ok(tokio_tungstenite::tungstenite::Message::Text(t)))) => {
                        if let Ok(v) = serde_json::from_str::<serde_json::Value>(&t)
                            && v["type"] == "state"
                        {
                            frames.fetch_add(1, Ordering::Relaxed);
                            if let Some(sent) = v["server_time_ms"].as_f64() {
                                local.push(now_ms() - sent);
                            }
                        }
                    }
                    Ok(Some(Ok(tokio_tungstenite::tungstenite::Message::Binary(b)))) => {
                        if let Ok(v) = rmp_serde::from_slice::<serde_json::Value>(&b)
                            && v["type"] == "state"
                        {
                            frames.fetch_add(1, Ordering::Relaxed);
                            if let Some(sent) = v["server_time_ms"].as_f64() {
                                local.push(now_ms() - sent);
                            }
                        }
                    }
                    Ok(Some(Ok(_))) | Err(_) => {}
                    _ => break,
                }
            }
            latencies.lock().await.extend(local);
        }));
    }
    tokio::time::sleep(Duration::from_secs(1)).await;
    let before: Vec<_> = futures_util::future::join_all(sessions.iter().map(|s| s.state())).await;
    let frames0 = frames.load(Ordering::Relaxed);
    let cpu0 = cpu_ticks(child.id())?;
    let cores0 = cpu_cores()?;
    let floor_stop = Arc::new(AtomicBool::new(false));
    let floor = floor_thread(floor_stop.clone(), a.floor_fifo);
    let t0 = Instant::now();
    let mut k = 0u64;
    while t0.elapsed().as_secs_f64() < a.seconds {
        // Every 200 ms each operator changes its push.
        for (i, s) in sessions.iter().enumerate() {
            let phase = (k as f64 * 0.2 + i as f64).sin();
            let _ = s
                .wrench([8.0 * phase, 4.0 * (1.0 - phase), 0.0, 0.0, 0.0, 0.0])
                .await;
        }
        k += 1;
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
    let wall = t0.elapsed().as_secs_f64();
    floor_stop.store(true, Ordering::Relaxed);
    let (floor_n, floor_missed) = floor.join().unwrap_or((0, 0));
    let cpu = (cpu_ticks(child.id())? - cpu0) as f64 / 100.0;
    let per_core: Vec<String> = cpu_cores()?
        .iter()
        .zip(&cores0)
        .map(|((b1, t1), (b0, t0))| {
            format!(
                "{:.0} %",
                100.0 * (b1 - b0) as f64 / (t1 - t0).max(1) as f64
            )
        })
        .collect();
    let frames_n = frames.load(Ordering::Relaxed) - frames0;
    let after: Vec<_> = futures_util::future::join_all(sessions.iter().map(|s| s.state())).await;
    let (mut ticks, mut missed) = (0u64, 0u64);
    // Each session's histograms (since it started): the median session's, and the worst max.
    let (mut tick_p50, mut tick_p99, mut late_p50, mut late_p99, mut late_max) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), 0.0f64);
    for (b, a) in before.iter().zip(&after) {
        let (b, a) = (b.as_ref().ok(), a.as_ref().ok());
        if let (Some(b), Some(a)) = (b, a) {
            let st = &a["stats"];
            let f = |v: &serde_json::Value| v.as_f64().unwrap_or(f64::NAN);
            tick_p50.push(f(&st["tick_us"]["p50"]));
            tick_p99.push(f(&st["tick_us"]["p99"]));
            late_p50.push(f(&st["lateness_us"]["p50"]));
            late_p99.push(f(&st["lateness_us"]["p99"]));
            late_max = late_max.max(f(&st["lateness_us"]["max"]));
            ticks += a["stats"]["ticks"].as_u64().unwrap_or(0)
                - b["stats"]["ticks"].as_u64().unwrap_or(0);
            missed += a["stats"]["missed_deadlines"].as_u64().unwrap_or(0)
                - b["stats"]["missed_deadlines"].as_u64().unwrap_or(0);
        }
    }
    // REST latency while everything runs.
    let mut create = Vec::new();
    let mut sample = Vec::new();
    let mut edit = Vec::new();
    for i in 0..100 {
        let t = Instant::now();
        let v = api.create_guide(&format!("g{i}"), &json!(kps)).await?;
        create.push(t.elapsed().as_secs_f64() * 1e3);
        let id = v["id"].as_i64().unwrap_or(1);
        let t = Instant::now();
        api.get(&format!("/api/v1/guides/{id}/samples?count=200"))
            .await?;
        sample.push(t.elapsed().as_secs_f64() * 1e3);
        let t = Instant::now();
        api.put(
            &format!("/api/v1/guides/{id}/key_points/3"),
            None,
            &json!({ "position": [0.47, 0.1, 0.36], "orientation": [0, 1, 0, 0] }),
        )
        .await?;
        edit.push(t.elapsed().as_secs_f64() * 1e3);
    }
    stop.store(true, Ordering::Relaxed);
    for t in tasks {
        let _ = t.await;
    }
    let mut lat = latencies.lock().await.clone();
    println!(
        "server soak: {} realtime sessions ({} guide(s) each), {} WS viewers at 60 Hz ({} frames), {:.1} s; server args {:?}",
        a.sessions, a.guides, a.viewers, a.encoding, wall, a.server_args
    );
    println!(
        "  floor (a thread sleeping to 1 ms deadlines in this run, SCHED_FIFO {}): {floor_missed} of {floor_n} missed ({:.3} %)",
        a.floor_fifo,
        100.0 * floor_missed as f64 / floor_n.max(1) as f64
    );
    println!(
        "  ticks {ticks} ({:.1} % of real time), missed deadlines {missed} ({:.3} %)",
        100.0 * ticks as f64 / (a.sessions as f64 * wall * 1000.0),
        100.0 * missed as f64 / ticks.max(1) as f64
    );
    println!(
        "  median session: tick µs p50 {:.1} p99 {:.1}; lateness µs p50 {:.1} p99 {:.1}; worst lateness {:.0} µs",
        pct(&mut tick_p50, 0.5),
        pct(&mut tick_p99, 0.5),
        pct(&mut late_p50, 0.5),
        pct(&mut late_p99, 0.5),
        late_max
    );
    println!(
        "  frames {frames_n} ({:.1} per viewer per s of 60), latency ms p50 {:.2} p99 {:.2} max {:.2}",
        frames_n as f64 / a.viewers.max(1) as f64 / wall,
        pct(&mut lat.clone(), 0.5),
        pct(&mut lat.clone(), 0.99),
        pct(&mut lat, 1.0)
    );
    println!(
        "  server CPU {:.1} s over {:.1} s = {:.0} % of one core; machine per core: {}",
        cpu,
        wall,
        100.0 * cpu / wall,
        per_core.join(", ")
    );
    println!(
        "  REST ms (p50 / p99): create guide {:.2} / {:.2}, samples(200) {:.2} / {:.2}, edit {:.2} / {:.2}",
        pct(&mut create.clone(), 0.5),
        pct(&mut create, 0.99),
        pct(&mut sample.clone(), 0.5),
        pct(&mut sample, 0.99),
        pct(&mut edit.clone(), 0.5),
        pct(&mut edit, 0.99)
    );
    let _ = child.kill();
    let _ = child.wait();
    Ok(())
}
