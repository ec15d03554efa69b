//! REST write latency on each storage backend (docs/architecture.md §9): the real server (in
//! this process, HTTP on loopback) on a SQLite file, then on a throwaway Postgres cluster
//! (`initdb` + `pg_ctl`, durable settings: `fsync` and `synchronous_commit` on), both in the
//! system temp dir (same disk). Per backend: guide creates and key-point edits one at a time
//! (latency p50 / p99 / max), then `--writers` clients editing their own guides at once
//! (latency and throughput). Prints a Markdown table.
//!
//! `cargo run --release -p vguide-tests --bin vguide-store-bench -- --requests 500`

use anyhow::{Context, Result, bail};
use reqwest::StatusCode;
use serde_json::{Value, json};
use std::time::Instant;
use vguide_tests::{Api, Backend, TestServer, pg};

struct Args {
    requests: usize,
    key_points: usize,
    writers: usize,
}

fn parse() -> Result<Args> {
    let mut a = Args {
        requests: 500,
        key_points: 20,
        writers: 8,
    };
    let mut it = std::env::args().skip(1);
    while let Some(f) = it.next() {
        let mut v = || it.next().with_context(|| format!("{f} needs a value"));
        match f.as_str() {
            "--requests" => a.requests = v()?.parse()?,
            "--key-points" => a.key_points = v()?.parse()?,
            "--writers" => a.writers = v()?.parse()?,
            other => bail!("unknown flag {other}"),
        }
    }
    Ok(a)
}

fn key_points(n: usize, dz: f64) -> Value {
    Value::Array(
        (0..n)
            .map(|i| {
                let u = i as f64 / (n - 1).max(1) as f64;
                json!({
                    "position": [0.4 + 0.2 * u, 0.1 + 0.1 * (3.0 * u).sin(), 0.3 + dz],
                    "orientation": [0.0, 1.0, 0.0, 0.0],
                })
            })
            .collect(),
    )
}

/// The `q` quantile of `v`, ms.
fn pct(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() as f64 * q).ceil() as usize).clamp(1, v.len()) - 1]
}

/// p50 / p99 / max of latencies in ms.
fn summary(v: &mut [f64]) -> String {
    format!(
        "{:.2} / {:.2} / {:.1} ms",
        pct(v, 0.5),
        pct(v, 0.99),
        pct(v, 1.0)
    )
}

async fn create(api: &Api, name: &str, n: usize) -> Result<(i64, f64)> {
    let t0 = Instant::now();
    let r = api
        .post(
            "/api/v1/guides",
            None,
            &json!({ "name": name, "key_points": key_points(n, 0.0) }),
        )
        .await?;
    let ms = t0.elapsed().as_secs_f64() * 1e3;
    if r.status != StatusCode::CREATED {
        bail!("create: {} {}", r.status, r.json);
    }
    Ok((r.json["id"].as_i64().context("id")?, ms))
}

/// Moves key point `n / 2` of guide `id` to a slightly different place each time `k`.
async fn edit(api: &Api, id: i64, n: usize, k: usize) -> Result<f64> {
    let i = n / 2;
    let kp = &key_points(n, 0.001 * (k % 7 + 1) as f64)[i];
    let t0 = Instant::now();
    let r = api
        .put(&format!("/api/v1/guides/{id}/key_points/{i}"), None, kp)
        .await?;
    let ms = t0.elapsed().as_secs_f64() * 1e3;
    if r.status != StatusCode::CREATED {
        bail!("edit: {} {}", r.status, r.json);
    }
    Ok(ms)
}

struct Row {
    backend: Backend,
    create: String,
    edit: String,
    parallel: String,
    throughput: f64,
}

async fn measure(backend: Backend, url: String, a: &Args) -> Result<Row> {
    let dir = tempfile::tempdir()?;
    let mut cfg = vguide_server::config::Config::for_tests(dir.path().join("unused.db"));
    cfg.database_url = Some(url);
    let srv = TestServer::spawn_with(cfg).await?;
    let api = srv.api();
    let n = a.key_points;
    // Warm-up: connections, caches.
    let (id, _) = create(&api, "warm-up", n).await?;
    for k in 0..20 {
        edit(&api, id, n, k).await?;
    }
    let mut creates = Vec::with_capacity(a.requests);
    for k in 0..a.requests {
        creates.push(create(&api, &format!("g{k}"), n).await?.1);
    }
    let mut edits = Vec::with_capacity(a.requests);
    for k in 0..a.requests {
        edits.push(edit(&api, id, n, k).await?);
    }
    // `writers` clients at once, each on its own guide.
    let per_writer = (a.requests / a.writers).max(1);
    let mut ids = Vec::new();
    for w in 0..a.writers {
        ids.push(create(&api, &format!("w{w}"), n).await?.0);
    }
    let t0 = Instant::now();
    let tasks: Vec<_> = ids
        .into_iter()
        .map(|id| {
            let api = api.clone();
            tokio::spawn(async move {
                let mut v = Vec::with_capacity(per_writer);
                for k in 0..per_writer {
                    v.push(edit(&api, id, n, k).await?);
                }
                anyhow::Ok(v)
            })
        })
        .collect();
    let mut parallel = Vec::new();
    for t in tasks {
        parallel.extend(t.await??);
    }
    let throughput = parallel.len() as f64 / t0.elapsed().as_secs_f64();
    srv.stop().await?;
    Ok(Row {
        backend,
        create: summary(&mut creates),
        edit: summary(&mut edits),
        parallel: summary(&mut parallel),
        throughput,
    })
}

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() -> Result<()> {
    let a = parse()?;
    let sqlite_dir = tempfile::tempdir()?;
    let sqlite = format!("sqlite://{}", sqlite_dir.path().join("bench.db").display());
    eprintln!("starting Postgres…");
    let cluster = tokio::task::spawn_blocking(|| pg::PgCluster::start(pg::TEST_SETTINGS)).await??;
    let postgres = cluster.create_database()?;
    let mut rows = Vec::new();
    for (backend, url) in [(Backend::Sqlite, sqlite), (Backend::Postgres, postgres)] {
        eprintln!("{}…", backend.name());
        rows.push(measure(backend, url, &a).await?);
    }
    println!(
        "{} requests of each kind, {} key points, one client; then {} clients editing their own guides",
        a.requests, a.key_points, a.writers
    );
    println!();
    println!(
        "| backend | create p50 / p99 / max | edit p50 / p99 / max | edit, {} clients | edits/s, {} clients |",
        a.writers, a.writers
    );
    println!("|---|---|---|---|---|");
    for r in &rows {
        println!(
            "| {} | {} | {} | {} | {:.0} |",
            r.backend.name(),
            r.create,
            r.edit,
            r.parallel,
            r.throughput
        );
    }
    Ok(())
}
