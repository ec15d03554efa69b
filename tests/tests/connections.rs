//! The listener's limits (docs/architecture.md §13, issue 12 finding 6), over raw TCP against a
//! real server: a half-open request head and an idle keep-alive connection are closed after
//! `--header-timeout-s`; a body trickled in ends with a 4xx JSON error after
//! `--body-timeout-s`; one connection past `--max-connections-per-client` is closed at once
//! and counted, while other clients — and `/healthz` — are still answered.

use serde_json::Value;
use std::net::SocketAddr;
use std::time::{Duration, Instant};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpSocket, TcpStream};
use vguide_tests::TestServer;

const PER_CLIENT: usize = 16;

async fn server() -> anyhow::Result<(TestServer, tempfile::TempDir)> {
    let dir = tempfile::tempdir()?;
    let mut cfg = vguide_server::config::Config::for_tests(dir.path().join("c.db"));
    cfg.header_timeout_s = 1;
    cfg.body_timeout_s = 1;
    cfg.max_connections_per_client = PER_CLIENT;
    Ok((TestServer::spawn_with(cfg).await?, dir))
}

/// A connection from `from` (a loopback address: each is another client to the server).
async fn connect_from(from: &str, to: SocketAddr) -> anyhow::Result<TcpStream> {
    let s = TcpSocket::new_v4()?;
    s.bind(format!("{from}:0").parse()?)?;
    Ok(s.connect(to).await?)
}

/// Reads until the server closes (or `limit` passes): what it sent and when it closed.
async fn read_until_closed(s: &mut TcpStream, limit: Duration) -> (Vec<u8>, Option<Duration>) {
    let t0 = Instant::now();
    let mut out = Vec::new();
    let mut buf = [0u8; 4096];
    loop {
        let left = limit.saturating_sub(t0.elapsed());
        match tokio::time::timeout(left, s.read(&mut buf)).await {
            Ok(Ok(0)) | Ok(Err(_)) => return (out, Some(t0.elapsed())),
            Ok(Ok(n)) => out.extend_from_slice(&buf[..n]),
            Err(_) => return (out, None),
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn half_open_and_idle_connections_are_closed_after_the_header_timeout() -> anyhow::Result<()>
{
    let (srv, _dir) = server().await?;
    // A request head that never ends.
    let mut half = TcpStream::connect(srv.addr).await?;
    half.write_all(b"GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\n")
        .await?;
    let (_, closed) = read_until_closed(&mut half, Duration::from_secs(10)).await;
    let closed = closed.expect("a half-open request head was not closed within 10 s");
    assert!(
        closed >= Duration::from_millis(800),
        "closed after {closed:?}"
    );
    // A keep-alive connection that answered one request, then says nothing.
    let mut idle = TcpStream::connect(srv.addr).await?;
    idle.write_all(b"GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n")
        .await?;
    let (answer, closed) = read_until_closed(&mut idle, Duration::from_secs(10)).await;
    assert!(
        String::from_utf8_lossy(&answer).starts_with("HTTP/1.1 200"),
        "{}",
        String::from_utf8_lossy(&answer)
    );
    assert!(
        closed.is_some(),
        "an idle keep-alive connection stayed open 10 s"
    );
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_trickled_body_ends_with_a_json_error() -> anyhow::Result<()> {
    let (srv, _dir) = server().await?;
    let mut s = TcpStream::connect(srv.addr).await?;
    s.write_all(
        b"POST /api/v1/guides HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\nContent-Length: 100\r\n\r\n{",
    )
    .await?;
    // One byte every 400 ms: never the whole body within the 1 s body timeout.
    let writer = tokio::spawn(async move {
        for _ in 0..20 {
            tokio::time::sleep(Duration::from_millis(400)).await;
            if s.write_all(b" ").await.is_err() {
                break;
            }
        }
        s
    });
    let mut s = writer.await?;
    let (answer, _) = read_until_closed(&mut s, Duration::from_secs(5)).await;
    let text = String::from_utf8_lossy(&answer).to_string();
    let status: u16 = text
        .split_whitespace()
        .nth(1)
        .and_then(|c| c.parse().ok())
        .unwrap_or(0);
    eprintln!("a trickled body: {status}");
    assert_eq!(status, 408, "{text}");
    let body = text.split_once("\r\n\r\n").map_or("", |x| x.1);
    let json: Value = serde_json::from_str(body.trim()).unwrap_or(Value::Null);
    assert!(
        json["error"]["code"].is_string(),
        "not a JSON error: {text}"
    );
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn one_client_past_its_cap_is_refused_and_others_are_answered() -> anyhow::Result<()> {
    let (srv, _dir) = server().await?;
    // The greedy client: PER_CLIENT half-open heads from 127.0.0.2 …
    let mut held = Vec::new();
    for _ in 0..PER_CLIENT {
        let mut s = connect_from("127.0.0.2", srv.addr).await?;
        s.write_all(b"GET /healthz HTTP/1.1\r\n").await?;
        held.push(s);
    }
    // … and one more, closed at once, before it sends anything.
    let mut extra = connect_from("127.0.0.2", srv.addr).await?;
    let (_, closed) = read_until_closed(&mut extra, Duration::from_secs(5)).await;
    assert!(
        closed.is_some_and(|t| t < Duration::from_millis(800)),
        "the connection past the cap was not closed at once: {closed:?}"
    );
    // Other clients are served meanwhile, many of them at once (8 addresses × 8).
    let mut others = Vec::new();
    for a in 3..11 {
        for _ in 0..8 {
            others.push(connect_from(&format!("127.0.0.{a}"), srv.addr).await?);
        }
    }
    let api = srv.api();
    let r = api.get("/healthz").await?;
    assert_eq!(r.status.as_u16(), 200);
    for s in &mut others {
        s.write_all(b"GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n")
            .await?;
    }
    for s in &mut others {
        let (answer, _) = read_until_closed(s, Duration::from_secs(10)).await;
        assert!(
            String::from_utf8_lossy(&answer).starts_with("HTTP/1.1 200"),
            "{}",
            String::from_utf8_lossy(&answer)
        );
    }
    let metrics = api.get("/metrics").await?;
    let text = metrics.json.as_str().unwrap_or_default();
    assert!(
        text.contains("vguide_connections_refused_total{cap=\"per_client\"} 1"),
        "{text}"
    );
    // Once the greedy client's heads time out, it may connect again.
    drop(held);
    tokio::time::sleep(Duration::from_millis(300)).await;
    let mut again = connect_from("127.0.0.2", srv.addr).await?;
    again
        .write_all(b"GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n")
        .await?;
    let (answer, _) = read_until_closed(&mut again, Duration::from_secs(5)).await;
    assert!(String::from_utf8_lossy(&answer).starts_with("HTTP/1.1 200"));
    Ok(())
}
