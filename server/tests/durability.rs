//! An acknowledged write survives `kill -9` and restart: the real `vguide-server` binary,
//! killed with SIGKILL right after the 201, restarted on the same database; once on a SQLite
//! file, once on a throwaway Postgres (docs/architecture.md §9).

// The test Postgres of vguide-tests (std and anyhow only), shared by path: vguide-tests
// depends on this crate, so it cannot be a dev-dependency.
#[allow(dead_code)]
#[path = "../../tests/src/pg.rs"]
mod pg;

mod procs;

use std::io::{Read, Write};
use std::net::TcpStream;
use std::time::{Duration, Instant};

/// The server as this test runs it.
fn start(url: &str) -> (procs::Server, u16) {
    procs::start(
        url,
        &["--max-sessions", "4", "--rt-workers", "1", "--log", "warn"],
    )
}

/// A minimal HTTP/1.1 request; returns (status, body).
fn http(port: u16, method: &str, path: &str, body: &str) -> (u16, String) {
    http_as(port, method, path, body, None)
}

/// [`http`] with `Authorization: Bearer <token>`.
fn http_as(port: u16, method: &str, path: &str, body: &str, token: Option<&str>) -> (u16, String) {
    let mut s = TcpStream::connect(("127.0.0.1", port)).unwrap();
    let auth = token.map_or(String::new(), |t| format!("Authorization: Bearer {t}\r\n"));
    let req = format!(
        "{method} {path} HTTP/1.1\r\nHost: 127.0.0.1\r\n{auth}Content-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{body}",
        body.len()
    );
    s.write_all(req.as_bytes()).unwrap();
    let mut out = String::new();
    s.read_to_string(&mut out).unwrap();
    let status = out
        .split_whitespace()
        .nth(1)
        .unwrap_or("0")
        .parse()
        .unwrap_or(0);
    let body = out
        .split_once("\r\n\r\n")
        .map(|x| x.1.to_string())
        .unwrap_or_default();
    (status, body)
}

#[test]
fn acknowledged_writes_survive_kill_9_sqlite() {
    let dir = std::env::temp_dir().join(format!("vguide-kill9-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    kill_9_and_restart(&format!("sqlite://{}", dir.join("k.db").display()));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn acknowledged_writes_survive_kill_9_postgres() {
    let cluster = pg::PgCluster::start(pg::TEST_SETTINGS).expect("start the test Postgres");
    kill_9_and_restart(&cluster.create_database().expect("create a database"));
}

/// Creates guides and a version, SIGKILLs the server right after the 201s, restarts it on
/// the same database and finds every acknowledged write.
fn kill_9_and_restart(url: &str) {
    let (mut server, port) = start(url);
    let kp = |x: f64| format!(r#"{{"position":[{x},0.1,0.3],"orientation":[0,1,0,0]}}"#);
    let mut created = Vec::new();
    for i in 0..5 {
        let body = format!(
            r#"{{"name":"g{i}","key_points":[{},{},{}]}}"#,
            kp(0.4),
            kp(0.5),
            kp(0.6)
        );
        let (status, resp) = http(port, "POST", "/api/v1/guides", &body);
        assert_eq!(status, 201, "{resp}");
        created.push(resp);
    }
    let (status, _) = http(port, "PUT", "/api/v1/guides/1/key_points/1", &kp(0.55));
    assert_eq!(status, 201);
    let (status, session) = http(
        port,
        "POST",
        "/api/v1/sessions",
        r#"{"clock":"realtime","guide_id":1,"mode":"guided"}"#,
    );
    assert_eq!(status, 201, "{session}");
    let field = |name: &str| {
        let at = session.find(&format!(r#""{name}":""#)).unwrap() + name.len() + 4;
        session[at..].split('"').next().unwrap().to_string()
    };
    let (id, token) = (field("id"), field("operator_token"));
    // SIGKILL right after the acknowledgement: no graceful shutdown, no checkpoint.
    server.kill().unwrap();
    server.wait().unwrap();
    // Restarted at another address, i.e. as another instance: the session is taken over once
    // the dead instance's lease (5 s) has run out. Until then the new instance forwards to
    // the dead owner (503 `instance_unreachable`), then says it is moving (503
    // `session_moving`), docs/cluster.md.
    let (mut server, port) = start(url);
    let t0 = Instant::now();
    let restored = loop {
        let (status, body) = http(port, "GET", &format!("/api/v1/sessions/{id}"), "");
        if status == 200 {
            break body;
        }
        assert!(
            status == 503
                && (body.contains("instance_unreachable") || body.contains("session_moving")),
            "{status} {body}"
        );
        assert!(
            t0.elapsed() < Duration::from_secs(15),
            "session {id} not restored"
        );
        std::thread::sleep(Duration::from_millis(100));
    };
    assert!(restored.contains(r#""mode":"guided""#), "{restored}");
    assert!(
        restored.contains(r#""guide":{"id":1,"version":2}"#),
        "{restored}"
    );
    let (status, body) = http_as(
        port,
        "PUT",
        &format!("/api/v1/sessions/{id}/mode"),
        r#"{"mode":"free"}"#,
        Some(&token),
    );
    assert_eq!(status, 200, "the operator token survives: {body}");
    let (status, list) = http(port, "GET", "/api/v1/guides", "");
    assert_eq!(status, 200);
    for i in 0..5 {
        assert!(
            list.contains(&format!(r#""name":"g{i}""#)),
            "guide g{i} lost: {list}"
        );
    }
    let (status, v2) = http(port, "GET", "/api/v1/guides/1/versions/2", "");
    assert_eq!(status, 200, "version 2 lost");
    assert!(v2.contains(r#""position":[0.55,0.1,0.3]"#), "{v2}");
    server.kill().unwrap();
    server.wait().unwrap();
}
