//! Three real `vguide-server` processes on one throwaway Postgres (docs/cluster.md): a session
//! placed on A through B, driven from B, watched over A's WebSocket; a guide edited on C
//! hot-swaps into A's session; A killed with SIGKILL and its session back on B or C with its
//! guide version, its token and every acknowledged version; the store going down and up under
//! a live session.

#[allow(dead_code)]
#[path = "../../tests/src/pg.rs"]
mod pg;
mod procs;

use futures_util::StreamExt;
use serde_json::{Value, json};
use std::time::{Duration, Instant};
use tokio_tungstenite::tungstenite::{self, Message};

/// One server of the cluster.
struct Node {
    id: &'static str,
    child: procs::Server,
    port: u16,
}

impl Node {
    fn start(url: &str, id: &'static str) -> Self {
        let (child, port) = procs::start(
            url,
            &[
                "--instance-id",
                id,
                "--max-sessions",
                "8",
                "--rt-workers",
                "1",
                "--log",
                "warn",
            ],
        );
        Self { id, child, port }
    }

    fn base(&self) -> String {
        format!("http://127.0.0.1:{}", self.port)
    }
}

struct Reply {
    status: u16,
    instance: Option<String>,
    body: Value,
}

async fn call(
    http: &reqwest::Client,
    method: reqwest::Method,
    url: String,
    token: Option<&str>,
    body: Option<Value>,
) -> Reply {
    let mut r = http.request(method, &url);
    if let Some(t) = token {
        r = r.bearer_auth(t);
    }
    if let Some(b) = body {
        r = r
            .header("content-type", "application/json")
            .body(b.to_string());
    }
    let resp = r.send().await.unwrap_or_else(|e| panic!("{url}: {e}"));
    let status = resp.status().as_u16();
    let instance = resp
        .headers()
        .get("x-vguide-instance")
        .and_then(|v| v.to_str().ok())
        .map(String::from);
    let text = resp.text().await.unwrap_or_default();
    Reply {
        status,
        instance,
        body: serde_json::from_str(&text).unwrap_or(Value::String(text)),
    }
}

fn kp(x: f64) -> Value {
    json!({ "position": [x, 0.1, 0.3], "orientation": [0.0, 1.0, 0.0, 0.0] })
}

/// Waits up to `limit` for `ok`, polling every 100 ms; how long it took.
async fn eventually<F, Fut>(limit: Duration, what: &str, mut ok: F) -> Duration
where
    F: FnMut() -> Fut,
    Fut: std::future::Future<Output = bool>,
{
    let t0 = Instant::now();
    while !ok().await {
        assert!(t0.elapsed() < limit, "{what}: not within {limit:?}");
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    t0.elapsed()
}

type Ws =
    tokio_tungstenite::WebSocketStream<tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>>;

/// The next message of `kind` on `ws`, within 10 s.
async fn next_of(ws: &mut Ws, kind: &str) -> Value {
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        let msg = tokio::time::timeout(left, ws.next())
            .await
            .unwrap_or_else(|_| panic!("no `{kind}` message within 10 s"))
            .expect("the WebSocket closed")
            .expect("a WebSocket error");
        if let Message::Text(t) = msg {
            let v: Value = serde_json::from_str(&t).expect("JSON frame");
            if v["type"] == kind {
                return v;
            }
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn three_instances_share_one_postgres() {
    let pg = tokio::task::spawn_blocking(|| pg::PgCluster::start(pg::TEST_SETTINGS))
        .await
        .unwrap()
        .expect("start the test Postgres");
    let url = pg.create_database().expect("create a database");
    let mut a = Node::start(&url, "a");
    let b = Node::start(&url, "b");
    let c = Node::start(&url, "c");
    let http = reqwest::Client::new();
    use reqwest::Method as M;

    // Every instance sees the three (heartbeats every second).
    for n in [&a, &b, &c] {
        let base = n.base();
        eventually(Duration::from_secs(10), "three live instances", || {
            let r = call(
                &http,
                M::GET,
                format!("{base}/api/v1/instances"),
                None,
                None,
            );
            async move { r.await.body.as_array().is_some_and(|l| l.len() == 3) }
        })
        .await;
    }

    // A guide made on C; a session on A, asked for through B.
    let g = call(
        &http,
        M::POST,
        format!("{}/api/v1/guides", c.base()),
        None,
        Some(json!({ "name": "shared", "key_points": [kp(0.35), kp(0.45), kp(0.55), kp(0.65)] })),
    )
    .await;
    assert_eq!(g.status, 201, "{}", g.body);
    let gid = g.body["id"].as_i64().unwrap();
    let created = call(
        &http,
        M::POST,
        format!("{}/api/v1/sessions", b.base()),
        None,
        Some(json!({ "instance": "a", "guide_id": gid, "clock": "realtime" })),
    )
    .await;
    assert_eq!(created.status, 201, "{}", created.body);
    assert_eq!(created.body["instance"], "a");
    assert_eq!(created.instance.as_deref(), Some("a"));
    let sid = created.body["id"].as_str().unwrap().to_string();
    let token = created.body["operator_token"].as_str().unwrap().to_string();
    let ws_a = created.body["ws_url"].as_str().unwrap().to_string();
    assert_eq!(
        ws_a,
        format!("ws://127.0.0.1:{}/api/v1/sessions/{sid}/ws", a.port)
    );
    // An unknown instance is refused naming the field.
    let bad = call(
        &http,
        M::POST,
        format!("{}/api/v1/sessions", b.base()),
        None,
        Some(json!({ "instance": "zz" })),
    )
    .await;
    assert_eq!(bad.status, 422, "{}", bad.body);
    assert_eq!(bad.body["error"]["details"]["field"], "instance");

    // Driven from B (forwarded to A, answered as if local); the token is checked by A.
    let path = |rest: &str| format!("/api/v1/sessions/{sid}{rest}");
    let mode = call(
        &http,
        M::PUT,
        format!("{}{}", b.base(), path("/mode")),
        Some(&token),
        Some(json!({ "mode": "guided" })),
    )
    .await;
    assert_eq!(mode.status, 200, "{}", mode.body);
    assert_eq!(mode.body["mode"], "guided");
    assert_eq!(mode.instance.as_deref(), Some("a"));
    let wrong = call(
        &http,
        M::PUT,
        format!("{}{}", b.base(), path("/mode")),
        Some("0000"),
        Some(json!({ "mode": "free" })),
    )
    .await;
    assert_eq!(wrong.status, 403, "{}", wrong.body);
    // Every instance lists it, with its owner and WebSocket.
    let info = call(
        &http,
        M::GET,
        format!("{}{}", c.base(), path("/info")),
        None,
        None,
    )
    .await;
    assert_eq!(info.status, 200, "{}", info.body);
    assert_eq!(info.body["instance"], "a");
    assert_eq!(info.body["ws_url"], ws_a.as_str());
    let listed = call(
        &http,
        M::GET,
        format!("{}/api/v1/sessions", c.base()),
        None,
        None,
    )
    .await;
    let row = listed
        .body
        .as_array()
        .and_then(|l| l.iter().find(|r| r["id"] == sid.as_str()).cloned())
        .expect("the session in C's list");
    assert_eq!(row["instance"], "a");
    assert_eq!(row["ws_url"], ws_a.as_str());
    // The WebSocket is not proxied: B says where it is.
    let ws_b = format!("ws://127.0.0.1:{}/api/v1/sessions/{sid}/ws", b.port);
    match tokio_tungstenite::connect_async(ws_b.as_str()).await {
        Err(tungstenite::Error::Http(resp)) => {
            assert_eq!(resp.status().as_u16(), 421);
            let body: Value = serde_json::from_slice(resp.body().as_deref().unwrap_or(&[]))
                .expect("a JSON error");
            assert_eq!(body["error"]["code"], "session_elsewhere");
            assert_eq!(body["error"]["details"]["ws_url"], ws_a.as_str());
        }
        other => panic!("WebSocket through B: {:?}", other.map(|_| ())),
    }

    // Watched over A's WebSocket; an edit on C reaches A's session (LISTEN/NOTIFY).
    let (mut ws, _) = tokio_tungstenite::connect_async(ws_a.as_str())
        .await
        .expect("A's WebSocket");
    let hello = next_of(&mut ws, "hello").await;
    assert_eq!(hello["guide"]["version"], 1);
    let t_edit = Instant::now();
    let edit = call(
        &http,
        M::PUT,
        format!(
            "{}/api/v1/guides/{gid}/key_points/1?base_version=1",
            c.base()
        ),
        None,
        Some(kp(0.46)),
    )
    .await;
    assert_eq!(edit.status, 201, "{}", edit.body);
    let swapped = next_of(&mut ws, "guide_changed").await;
    assert_eq!(swapped["guide"]["version"], 2, "{swapped}");
    eprintln!(
        "CLUSTER edit on C → swap on A's WebSocket: {:.1} ms",
        t_edit.elapsed().as_secs_f64() * 1e3
    );

    // Placement: A runs one session, B and C none, so a session asked of A goes elsewhere.
    let placed = call(
        &http,
        M::POST,
        format!("{}/api/v1/sessions", a.base()),
        None,
        Some(json!({})),
    )
    .await;
    assert_eq!(placed.status, 201, "{}", placed.body);
    assert_ne!(placed.body["instance"], "a", "{}", placed.body);

    // A dies. Its session comes back on B or C within a lease and a period.
    a.child.kill().expect("kill -9 A");
    a.child.wait().expect("reap A");
    let t_kill = Instant::now();
    let owner = loop {
        let r = call(
            &http,
            M::GET,
            format!("{}{}", c.base(), path("/info")),
            None,
            None,
        )
        .await;
        if r.status == 200 && r.body["instance"] != "a" {
            break r.body["instance"].as_str().unwrap_or_default().to_string();
        }
        assert!(
            t_kill.elapsed() < Duration::from_secs(12),
            "the session is not back on B or C: {} {}",
            r.status,
            r.body
        );
        tokio::time::sleep(Duration::from_millis(100)).await;
    };
    eprintln!(
        "CLUSTER session back on {owner} {:.1} s after kill -9 of A",
        t_kill.elapsed().as_secs_f64()
    );
    assert!(owner == "b" || owner == "c", "{owner}");
    let state = call(
        &http,
        M::GET,
        format!("{}{}", b.base(), path("")),
        None,
        None,
    )
    .await;
    assert_eq!(state.status, 200, "{}", state.body);
    assert_eq!(state.body["guide"]["version"], 2, "{}", state.body);
    assert_eq!(state.body["mode"], "guided");
    // The same token drives it, from either survivor.
    for n in [&b, &c] {
        let r = call(
            &http,
            M::PUT,
            format!("{}{}", n.base(), path("/mode")),
            Some(&token),
            Some(json!({ "mode": "soft" })),
        )
        .await;
        assert_eq!(r.status, 200, "{} via {}", r.body, n.id);
    }
    let info = call(
        &http,
        M::GET,
        format!("{}{}", b.base(), path("/info")),
        None,
        None,
    )
    .await;
    let ws_new = info.body["ws_url"].as_str().unwrap().to_string();
    let (mut ws, _) = tokio_tungstenite::connect_async(ws_new.as_str())
        .await
        .expect("the new owner's WebSocket");
    assert_eq!(next_of(&mut ws, "hello").await["guide"]["version"], 2);
    // Every acknowledged version is there; A is no longer live.
    let versions = call(
        &http,
        M::GET,
        format!("{}/api/v1/guides/{gid}/versions", b.base()),
        None,
        None,
    )
    .await;
    let numbers: Vec<i64> = versions
        .body
        .as_array()
        .map(|l| l.iter().filter_map(|v| v["version"].as_i64()).collect())
        .unwrap_or_default();
    assert_eq!(numbers, [1, 2]);
    let live = call(
        &http,
        M::GET,
        format!("{}/api/v1/instances", b.base()),
        None,
        None,
    )
    .await;
    let ids: Vec<&str> = live
        .body
        .as_array()
        .map(|l| l.iter().filter_map(|r| r["id"].as_str()).collect())
        .unwrap_or_default();
    assert!(!ids.contains(&"a"), "{ids:?}");

    // The store goes down under the live session: the loop runs on, mutations are 503, reads
    // of the live session still answer; back up, writes work again.
    let owner_node = if owner == "b" { &b } else { &c };
    let tick = |r: &Reply| r.body["tick"].as_u64().unwrap_or(0);
    pg.stop_server().expect("stop Postgres");
    let before = call(
        &http,
        M::GET,
        format!("{}{}", owner_node.base(), path("")),
        None,
        None,
    )
    .await;
    tokio::time::sleep(Duration::from_millis(300)).await;
    let after = call(
        &http,
        M::GET,
        format!("{}{}", owner_node.base(), path("")),
        None,
        None,
    )
    .await;
    assert_eq!(after.status, 200, "{}", after.body);
    assert!(
        tick(&after) > tick(&before) + 200,
        "{} → {}",
        tick(&before),
        tick(&after)
    );
    let refused = call(
        &http,
        M::POST,
        format!("{}/api/v1/guides", owner_node.base()),
        None,
        Some(json!({ "name": "while down", "key_points": [kp(0.4), kp(0.5), kp(0.6)] })),
    )
    .await;
    assert_eq!(refused.status, 503, "{}", refused.body);
    assert_eq!(refused.body["error"]["code"], "store_unavailable");
    pg.start_server().expect("start Postgres");
    let base = owner_node.base();
    eventually(
        Duration::from_secs(10),
        "writes after the store is back",
        || {
            let r = call(
                &http,
                M::POST,
                format!("{base}/api/v1/guides"),
                None,
                Some(json!({ "name": "after", "key_points": [kp(0.4), kp(0.5), kp(0.6)] })),
            );
            async move { r.await.status == 201 }
        },
    )
    .await;
    // And the session is still where it was, still one.
    let info = call(
        &http,
        M::GET,
        format!("{}{}", c.base(), path("/info")),
        None,
        None,
    )
    .await;
    assert_eq!(info.body["instance"], owner.as_str(), "{}", info.body);
}
