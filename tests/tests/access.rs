//! Who may write guides (issue 12, item 4 and finding 3; docs/architecture.md §11): with
//! `--api-token`, teaching cannot be used to go around it, and a guide a live session holds
//! cannot be deleted from under it.

use reqwest::StatusCode;
use serde_json::{Value, json};
use vguide_tests::{Backend, SessionHandle, TestServer, test_config};

fn kp(x: f64, y: f64, z: f64) -> Value {
    json!({ "position": [x, y, z], "orientation": [0.0, 1.0, 0.0, 0.0] })
}

fn line(n: usize) -> Value {
    Value::Array(
        (0..n)
            .map(|i| kp(0.4 + 0.05 * i as f64, 0.1, 0.3))
            .collect(),
    )
}

/// Records three key points by pushing the tool around in `free`.
async fn record_three(s: &SessionHandle) -> anyhow::Result<()> {
    for k in 0..3 {
        s.wrench([
            0.0,
            if k % 2 == 0 { 15.0 } else { -15.0 },
            5.0,
            0.0,
            0.0,
            0.0,
        ])
        .await?;
        s.step(300).await?;
        s.release().await?;
        s.step(200).await?;
        s.record(None).await?;
    }
    Ok(())
}

async fn create_session_as(
    api: &vguide_tests::Api,
    token: Option<&str>,
    body: &Value,
) -> anyhow::Result<(StatusCode, Value)> {
    let r = api.post("/api/v1/sessions", token, body).await?;
    Ok((r.status, r.json))
}

fn handle(api: &vguide_tests::Api, created: &Value) -> SessionHandle {
    SessionHandle {
        api: api.clone(),
        id: created["id"].as_str().unwrap().to_string(),
        token: created["operator_token"].as_str().unwrap().to_string(),
    }
}

#[tokio::test]
async fn with_an_api_token_only_sessions_created_with_it_write_guides() -> anyhow::Result<()> {
    let (mut cfg, _dir) = test_config(Backend::Sqlite).await?;
    cfg.api_token = Some("secret".into());
    let srv = TestServer::spawn_with(cfg).await?;
    let api = srv.api();
    let manual = json!({ "clock": "manual" });

    // The finding: a session created without the token recorded and finished a new guide.
    let (status, created) = create_session_as(&api, None, &manual).await?;
    assert_eq!(status, StatusCode::CREATED, "{created}");
    let anon = handle(&api, &created);
    record_three(&anon).await?;
    let r = api
        .post(
            &anon.path("/record/finish"),
            Some(&anon.token),
            &json!({ "name": "sneaky" }),
        )
        .await?;
    assert_eq!(r.status, StatusCode::FORBIDDEN, "{}", r.json);
    assert!(
        r.json["error"]["message"]
            .as_str()
            .unwrap()
            .contains("API token"),
        "{}",
        r.json
    );
    let guides = api.get("/api/v1/guides").await?;
    assert_eq!(
        guides.json.as_array().unwrap().len(),
        0,
        "a guide was written: {}",
        guides.json
    );
    // The recording is not lost: it can still be cancelled (or finished by a writer session).
    assert_eq!(
        anon.state().await?["recording"]["points"]
            .as_array()
            .unwrap()
            .len(),
        3
    );

    // …and through a refinement of a protected guide: attach, record, finish.
    let r = api
        .post(
            "/api/v1/guides",
            Some("secret"),
            &json!({ "name": "g", "key_points": line(4) }),
        )
        .await?;
    assert_eq!(r.status, StatusCode::CREATED);
    let gid = r.json["id"].as_i64().unwrap();
    anon.cancel().await?;
    anon.attach(gid, None).await?;
    record_three(&anon).await?;
    let r = api
        .post(&anon.path("/record/finish"), Some(&anon.token), &json!({}))
        .await?;
    assert_eq!(r.status, StatusCode::FORBIDDEN, "{}", r.json);
    let versions = api.get(&format!("/api/v1/guides/{gid}/versions")).await?;
    assert_eq!(
        versions.json.as_array().unwrap().len(),
        1,
        "{}",
        versions.json
    );

    // A wrong token is refused at creation; the right one makes a writer.
    let (status, body) = create_session_as(&api, Some("nope"), &manual).await?;
    assert_eq!(status, StatusCode::FORBIDDEN, "{body}");
    let (status, created) = create_session_as(&api, Some("secret"), &manual).await?;
    assert_eq!(status, StatusCode::CREATED, "{created}");
    let writer = handle(&api, &created);
    record_three(&writer).await?;
    let v = writer.finish(Some(&json!({ "name": "taught" }))).await?;
    assert_eq!(v["version"], 1, "{v}");
    srv.stop().await?;
    Ok(())
}

#[tokio::test]
async fn a_guide_attached_to_a_live_session_is_not_deleted() -> anyhow::Result<()> {
    let srv = TestServer::spawn().await?;
    let api = srv.api();
    let g = api.create_guide("held", &line(4)).await?;
    let gid = g["id"].as_i64().unwrap();
    let s = api
        .create_session(&json!({ "clock": "manual", "guide_id": gid, "mode": "guided" }))
        .await?;
    let r = api.delete(&format!("/api/v1/guides/{gid}"), None).await?;
    assert_eq!(r.status, StatusCode::CONFLICT, "{}", r.json);
    assert_eq!(r.code(), "guide_in_use");
    assert_eq!(
        r.json["error"]["details"]["sessions"],
        json!([s.id]),
        "{}",
        r.json
    );
    assert_eq!(
        api.get(&format!("/api/v1/guides/{gid}")).await?.status,
        StatusCode::OK
    );
    // Detached, it can go.
    let r = api
        .put(
            &s.path("/guide"),
            Some(&s.token),
            &json!({ "guide_id": null }),
        )
        .await?;
    assert!(r.status.is_success(), "{}", r.json);
    let r = api.delete(&format!("/api/v1/guides/{gid}"), None).await?;
    assert_eq!(r.status, StatusCode::NO_CONTENT, "{}", r.json);
    srv.stop().await?;
    Ok(())
}

/// Sends one raw HTTP/1.1 request to `addr`; returns the status line and the body.
async fn raw_request(addr: std::net::SocketAddr, head: &str) -> anyhow::Result<(String, String)> {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let mut s = tokio::net::TcpStream::connect(addr).await?;
    s.write_all(head.as_bytes()).await?;
    let mut buf = Vec::new();
    // A 101 keeps the connection open: read what arrives within a moment.
    let _ = tokio::time::timeout(
        std::time::Duration::from_millis(500),
        s.read_to_end(&mut buf),
    )
    .await;
    let text = String::from_utf8_lossy(&buf).into_owned();
    let status = text.lines().next().unwrap_or("").to_string();
    let body = text
        .split_once("\r\n\r\n")
        .map_or(String::new(), |x| x.1.to_string());
    Ok((status, body))
}

/// Issue 12 finding 11: `Host: rebind.evil.example:PORT` + the same `Origin` + a valid token
/// gave a controlling WebSocket. The `Host` must name this server.
#[tokio::test]
async fn a_rebound_dns_name_is_refused() -> anyhow::Result<()> {
    let srv = TestServer::spawn().await?;
    let api = srv.api();
    let s = api.create_session(&json!({ "clock": "manual" })).await?;
    let port = srv.addr.port();
    let ws = |host: &str| {
        format!(
            "GET /api/v1/sessions/{}/ws?token={} HTTP/1.1\r\nHost: {host}\r\nOrigin: http://{host}\r\n\
             Connection: Upgrade\r\nUpgrade: websocket\r\nSec-WebSocket-Version: 13\r\n\
             Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n\r\n",
            s.id, s.token
        )
    };
    let evil = format!("rebind.evil.example:{port}");
    let (status, body) = raw_request(srv.addr, &ws(&evil)).await?;
    assert!(status.contains(" 421 "), "{status}: {body}");
    assert!(body.contains("host_not_allowed"), "{body}");
    let (status, body) = raw_request(
        srv.addr,
        &format!("GET /api/v1/guides HTTP/1.1\r\nHost: {evil}\r\nConnection: close\r\n\r\n"),
    )
    .await?;
    assert!(status.contains(" 421 "), "{status}: {body}");
    // The server's own names still work.
    for host in [format!("127.0.0.1:{port}"), format!("localhost:{port}")] {
        let (status, _) = raw_request(srv.addr, &ws(&host)).await?;
        assert!(status.contains(" 101 "), "{host}: {status}");
    }
    srv.stop().await?;
    Ok(())
}

/// Issue 12 finding 7 / item 3: sessions nobody uses end (`--session-idle-s`), and a full
/// server says when one will free up. Real time: the expiry pass runs once a second.
#[tokio::test]
async fn idle_sessions_end_and_a_full_server_says_when_one_frees_up() -> anyhow::Result<()> {
    let (mut cfg, _dir) = test_config(Backend::Sqlite).await?;
    cfg.session_idle_s = 2;
    cfg.max_sessions = 3;
    let srv = TestServer::spawn_with(cfg).await?;
    let api = srv.api();
    let manual = json!({ "clock": "manual" });
    let idle = api.create_session(&manual).await?;
    let watched = api.create_session(&manual).await?;
    let _viewer = watched.ws(10.0, false).await?;
    let busy = api.create_session(&manual).await?;
    // Full: the answer says when the idle one will have ended.
    tokio::time::sleep(std::time::Duration::from_millis(600)).await;
    let r = api.post("/api/v1/sessions", None, &manual).await?;
    assert_eq!(r.status, StatusCode::TOO_MANY_REQUESTS, "{}", r.json);
    let msg = r.json["error"]["message"].as_str().unwrap_or("");
    assert!(msg.contains("retry in"), "{msg}");
    let t0 = std::time::Instant::now();
    while t0.elapsed() < std::time::Duration::from_millis(4500) {
        busy.step(1).await?; // operator activity keeps it
        tokio::time::sleep(std::time::Duration::from_millis(300)).await;
    }
    let gone = api.get(&idle.path("")).await?;
    assert_eq!(
        gone.status,
        StatusCode::NOT_FOUND,
        "the idle session is still there"
    );
    assert_eq!(
        api.get(&watched.path("")).await?.status,
        StatusCode::OK,
        "a watched session ended"
    );
    assert_eq!(
        api.get(&busy.path("")).await?.status,
        StatusCode::OK,
        "a used session ended"
    );
    // Its place is free again.
    let r = api.post("/api/v1/sessions", None, &manual).await?;
    assert_eq!(r.status, StatusCode::CREATED, "{}", r.json);
    srv.stop().await?;
    Ok(())
}

/// Issue 12 item 3: `--sessions-need-api-token` makes creating a session need the API token
/// (401 without, 403 wrong), and creations are rate-limited per client address (a burst of
/// 20, then `--session-creates-per-min`): 429 `rate_limited` saying when to retry.
#[tokio::test]
async fn creating_sessions_can_need_the_token_and_is_rate_limited() -> anyhow::Result<()> {
    let (mut cfg, _dir) = test_config(Backend::Sqlite).await?;
    cfg.api_token = Some("secret".into());
    cfg.sessions_need_api_token = true;
    cfg.session_creates_per_min = 6;
    let srv = TestServer::spawn_with(cfg).await?;
    let api = srv.api();
    let manual = json!({ "clock": "manual" });
    let (status, body) = create_session_as(&api, None, &manual).await?;
    assert_eq!(status, StatusCode::UNAUTHORIZED, "{body}");
    let (status, body) = create_session_as(&api, Some("guess"), &manual).await?;
    assert_eq!(status, StatusCode::FORBIDDEN, "{body}");
    // The two refusals above were not charged: auth comes first. Twenty go through …
    for i in 0..20 {
        let (status, body) = create_session_as(&api, Some("secret"), &manual).await?;
        assert_eq!(status, StatusCode::CREATED, "creation {i}: {body}");
    }
    // … the 21st is refused until a token has refilled (one per 10 s at 6 a minute).
    let (status, body) = create_session_as(&api, Some("secret"), &manual).await?;
    assert_eq!(status, StatusCode::TOO_MANY_REQUESTS, "{body}");
    assert_eq!(body["error"]["code"], "rate_limited");
    let retry = body["error"]["details"]["retry_after_s"]
        .as_u64()
        .unwrap_or(0);
    assert!((1..=10).contains(&retry), "{body}");
    // Other calls are not limited.
    assert_eq!(api.get("/api/v1/sessions").await?.status, StatusCode::OK);
    Ok(())
}
