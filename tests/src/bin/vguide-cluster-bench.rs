//! Several servers on one store (docs/cluster.md): real `vguide-server` processes on a
//! throwaway Postgres (`initdb` + `pg_ctl`, loopback). Prints Markdown tables of
//! - edit on one instance → `guide_changed` on another instance's WebSocket (p50 / p99 / max);
//! - a session command answered locally vs forwarded by another instance (p50 / p99);
//! - missed 1 kHz deadlines with K realtime sessions per instance on 1 and 2 instances, beside
//!   the machine's floor measured in the same run (a thread that only sleeps to 1 ms deadlines).
//!
//! `cargo build --release -p vguide-server -p vguide-tests &&
//!  target/release/vguide-cluster-bench --edits 200 --commands 1000 --per-instance 4,8,16,32`

use anyhow::{Context, Result, bail};
use serde_json::{Value, json};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};
use vguide_tests::{Api, SessionHandle, pg};

struct Args {
    edits: usize,
    commands: usize,
    per_instance: Vec<usize>,
    seconds: f64,
    server: PathBuf,
}

fn parse() -> Result<Args> {
    let exe = std::env::current_exe()?;
    let mut a = Args {
        edits: 200,
        commands: 1000,
        per_instance: vec![4, 8, 16, 32],
        seconds: 8.0,
        server: exe.with_file_name("vguide-server"),
    };
    let mut it = std::env::args().skip(1);
    while let Some(f) = it.next() {
        let mut v = || it.next().with_context(|| format!("{f} needs a value"));
        match f.as_str() {
            "--edits" => a.edits = v()?.parse()?,
            "--commands" => a.commands = v()?.parse()?,
            "--per-instance" => {
                a.per_instance = v()?.split(',').map(str::parse).collect::<Result<_, _>>()?
            }
            "--seconds" => a.seconds = v()?.parse()?,
            "--server" => a.server = v()?.into(),
            other => bail!("unknown flag {other}"),
        }
    }
    Ok(a)
}

/// One server process.
struct Node {
    child: Child,
    api: Api,
    port: u16,
}

impl Drop for Node {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

async fn start(server: &PathBuf, url: &str, id: &str, max_sessions: usize) -> Result<Node> {
    let port = std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port();
    let child = Command::new(server)
        .args([
            "--bind",
            &format!("127.0.0.1:{port}"),
            "--database-url",
            url,
        ])
        .args(["--instance-id", id, "--log", "warn"])
        .args(["--max-sessions", &max_sessions.to_string()])
        // Its sessions are created back to back from one address.
        .args(["--session-creates-per-min", "0"])
        .stdout(Stdio::null())
        .spawn()
        .with_context(|| {
            format!(
                "starting {} (build it first: cargo build --release -p vguide-server)",
                server.display()
            )
        })?;
    let api = Api::new(&format!("http://127.0.0.1:{port}"));
    let t0 = Instant::now();
    while api.get("/healthz").await.is_err() {
        if t0.elapsed() > Duration::from_secs(20) {
            bail!("server {id} did not start");
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    Ok(Node { child, api, port })
}

/// Waits until `node` sees `n` live instances.
async fn wait_for_instances(node: &Node, n: usize) -> Result<()> {
    let t0 = Instant::now();
    loop {
        let r = node.api.get("/api/v1/instances").await?;
        if r.json.as_array().is_some_and(|l| l.len() == n) {
            return Ok(());
        }
        if t0.elapsed() > Duration::from_secs(10) {
            bail!("{n} instances not live after 10 s: {}", r.json);
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

fn pct(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() as f64 * q).ceil() as usize).clamp(1, v.len()) - 1]
}

fn kp(x: f64, y: f64) -> Value {
    json!({ "position": [x, y, 0.35], "orientation": [0.0, 1.0, 0.0, 0.0] })
}

/// The machine's floor: missed deadlines of a thread that only sleeps to 1 ms deadlines.
fn floor(seconds: f64) -> f64 {
    std::thread::spawn(move || {
        let n = (seconds * 1000.0) as u32;
        let t0 = Instant::now();
        let mut missed = 0;
        for k in 1..=n {
            let deadline = t0 + Duration::from_millis(u64::from(k));
            if let Some(d) = deadline.checked_duration_since(Instant::now()) {
                std::thread::sleep(d);
            }
            if Instant::now().duration_since(deadline) > Duration::from_millis(1) {
                missed += 1;
            }
        }
        100.0 * f64::from(missed) / f64::from(n)
    })
    .join()
    .unwrap_or(f64::NAN)
}

/// Edit on `c` → `guide_changed` on `a`'s WebSocket, `n` times.
async fn edit_to_swap(a: &Node, c: &Node, n: usize) -> Result<Vec<f64>> {
    let g = c
        .api
        .create_guide(
            "bench",
            &json!([kp(0.35, 0.1), kp(0.45, 0.1), kp(0.55, 0.1), kp(0.65, 0.1)]),
        )
        .await?;
    let gid = g["id"].as_i64().context("guide id")?;
    let s = a
        .api
        .create_session(&json!({ "clock": "realtime", "guide_id": gid, "instance": "a" }))
        .await?;
    let mut ws = s.ws(30.0, false).await?;
    ws.next_of("hello", Duration::from_secs(10)).await?;
    let mut lat = Vec::with_capacity(n);
    for i in 0..n {
        let base = i as u32 + 1;
        let t0 = Instant::now();
        let r = c
            .api
            .put(
                &format!("/api/v1/guides/{gid}/key_points/1?base_version={base}"),
                None,
                &kp(0.45, 0.1 + 0.001 * (i % 7) as f64),
            )
            .await?;
        if r.status.as_u16() != 201 {
            bail!("edit {i}: {} {}", r.status, r.json);
        }
        loop {
            let m = ws.next_of("guide_changed", Duration::from_secs(10)).await?;
            if m["guide"]["version"].as_u64() == Some(u64::from(base) + 1) {
                break;
            }
        }
        lat.push(t0.elapsed().as_secs_f64() * 1e3);
    }
    let _ = a.api.delete(&s.path(""), Some(&s.token)).await;
    Ok(lat)
}

/// `PUT …/operator` (a wrench) on a session of `a`, through `via`, `n` times.
async fn command_latency(s: &SessionHandle, via: &Node, n: usize) -> Result<Vec<f64>> {
    let through = SessionHandle {
        api: via.api.clone(),
        id: s.id.clone(),
        token: s.token.clone(),
    };
    let mut lat = Vec::with_capacity(n);
    for i in 0..n {
        let t0 = Instant::now();
        through
            .wrench([2.0 * ((i % 5) as f64), 0.0, 0.0, 0.0, 0.0, 0.0])
            .await?;
        lat.push(t0.elapsed().as_secs_f64() * 1e3);
    }
    through.release().await?;
    Ok(lat)
}

/// Missed deadlines (%) over `seconds` of `k` guided realtime sessions on each node.
async fn missed_with(nodes: &[&Node], ids: &[&str], k: usize, seconds: f64) -> Result<f64> {
    let g = nodes[0]
        .api
        .create_guide(
            "load",
            &json!([
                kp(0.40, 0.05),
                kp(0.45, 0.12),
                kp(0.52, 0.16),
                kp(0.60, 0.18)
            ]),
        )
        .await?;
    let gid = g["id"].as_i64().context("guide id")?;
    let mut sessions = Vec::new();
    for (node, id) in nodes.iter().zip(ids) {
        for _ in 0..k {
            sessions.push(
                node.api
                    .create_session(&json!({ "clock": "realtime", "guide_id": gid, "mode": "guided", "instance": id }))
                    .await?,
            );
        }
    }
    tokio::time::sleep(Duration::from_millis(500)).await;
    let stats = |v: &Value| {
        (
            v["stats"]["ticks"].as_u64().unwrap_or(0),
            v["stats"]["missed_deadlines"].as_u64().unwrap_or(0),
        )
    };
    let before: Vec<_> = futures_util::future::join_all(sessions.iter().map(|s| s.state())).await;
    tokio::time::sleep(Duration::from_secs_f64(seconds)).await;
    let after: Vec<_> = futures_util::future::join_all(sessions.iter().map(|s| s.state())).await;
    let (mut ticks, mut missed) = (0, 0);
    for (b, a) in before.iter().zip(&after) {
        let (b, a) = (
            stats(b.as_ref().map_err(|e| anyhow::anyhow!("{e}"))?),
            stats(a.as_ref().map_err(|e| anyhow::anyhow!("{e}"))?),
        );
        ticks += a.0 - b.0;
        missed += a.1 - b.1;
    }
    for s in &sessions {
        let _ = s.api.delete(&s.path(""), Some(&s.token)).await;
    }
    Ok(100.0 * missed as f64 / ticks.max(1) as f64)
}

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() -> Result<()> {
    let args = parse()?;
    let cluster = tokio::task::spawn_blocking(|| pg::PgCluster::start(pg::TEST_SETTINGS)).await??;
    let url = cluster.create_database()?;
    let max = args.per_instance.iter().copied().max().unwrap_or(8) + 4;
    let a = start(&args.server, &url, "a", max).await?;
    let b = start(&args.server, &url, "b", max).await?;
    let c = start(&args.server, &url, "c", max).await?;
    for n in [&a, &b, &c] {
        wait_for_instances(n, 3).await?;
    }
    println!(
        "instances a :{}, b :{}, c :{} on one Postgres (loopback)\n",
        a.port, b.port, c.port
    );

    let mut swap = edit_to_swap(&a, &c, args.edits).await?;
    println!(
        "| edit on C → guide_changed on A's WebSocket ({} edits) | p50 | p99 | max |",
        args.edits
    );
    println!("|---|---|---|---|");
    println!(
        "| REST edit answered + LISTEN/NOTIFY + load + hot swap + WS event | {:.1} ms | {:.1} ms | {:.1} ms |\n",
        pct(&mut swap, 0.5),
        pct(&mut swap, 0.99),
        pct(&mut swap, 1.0)
    );

    let s = a
        .api
        .create_session(&json!({ "clock": "realtime", "instance": "a" }))
        .await?;
    // Warm both paths (connections, the forwarder's pool).
    command_latency(&s, &a, 20).await?;
    command_latency(&s, &b, 20).await?;
    let mut local = command_latency(&s, &a, args.commands).await?;
    let mut forwarded = command_latency(&s, &b, args.commands).await?;
    println!(
        "| `PUT …/operator` on a session of A ({} each) | p50 | p99 |",
        args.commands
    );
    println!("|---|---|---|");
    println!(
        "| sent to A (local) | {:.2} ms | {:.2} ms |",
        pct(&mut local, 0.5),
        pct(&mut local, 0.99)
    );
    println!(
        "| sent to B (forwarded to A) | {:.2} ms | {:.2} ms |\n",
        pct(&mut forwarded, 0.5),
        pct(&mut forwarded, 0.99)
    );
    let _ = a.api.delete(&s.path(""), Some(&s.token)).await;
    drop(c);
    for n in [&a, &b] {
        wait_for_instances(n, 2).await?;
    }

    println!(
        "| realtime guided sessions per instance | floor (same run) | 1 instance | 2 instances |"
    );
    println!("|---|---|---|---|");
    for &k in &args.per_instance {
        let fl = tokio::task::spawn_blocking(|| floor(3.0)).await?;
        let one = missed_with(&[&a], &["a"], k, args.seconds).await?;
        let two = missed_with(&[&a, &b], &["a", "b"], k, args.seconds).await?;
        println!("| {k} | {fl:.3} % | {one:.3} % | {two:.3} % |");
    }
    Ok(())
}
