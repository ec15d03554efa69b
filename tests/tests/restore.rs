//! Sessions survive a server restart (docs/architecture.md §9, "Session summaries"): a real
//! server is stopped and a new one started on the same database; the session comes back with
//! its id, robot configuration, mode, gains, guide version (or guide set) and operator token. Once on
//! SQLite, once on Postgres. (`server/tests/durability.rs` does the same after `kill -9`.)

use reqwest::StatusCode;
use serde_json::{Value, json};
use vguide_tests::{Backend, TestServer, arr, backend_tests, test_config};

fn kp(x: f64, y: f64, z: f64) -> Value {
    json!({ "position": [x, y, z], "orientation": [0.0, 1.0, 0.0, 0.0] })
}

fn line(n: usize) -> Value {
    Value::Array(
        (0..n)
            .map(|i| kp(0.4 + 0.05 * i as f64, 0.1 + 0.01 * (i * i) as f64, 0.3))
            .collect(),
    )
}

backend_tests!(
    a_session_survives_a_restart,
    a_following_session_comes_back_on_the_latest_version,
    deleted_sessions_stay_deleted,
    a_guide_set_survives_a_restart,
);

async fn a_session_survives_a_restart(backend: Backend) -> anyhow::Result<()> {
    let (config, dir) = test_config(backend).await?;
    let url = config.database_url();
    let server = TestServer::spawn_with(config.clone()).await?;
    let api = server.api();
    let g = api.create_guide("line", &line(5)).await?;
    let gid = g["id"].as_i64().unwrap();
    let s = api
        .create_session(&json!({"clock": "manual", "guide_id": gid, "version": 1}))
        .await?;
    let gains = json!({"vm_damping": 7.5, "max_force_n": 120.0});
    let r = api.put(&s.path("/gains"), Some(&s.token), &gains).await?;
    assert_eq!(r.status, StatusCode::OK, "{}", r.json);
    s.mode("guided").await?;
    // Push the arm somewhere else than its start, then let it rest.
    s.wrench([0.0, 20.0, 10.0, 0.0, 0.0, 0.0]).await?;
    s.step(300).await?;
    s.release().await?;
    s.step(1500).await?;
    let before = s.state().await?;
    let q_before: [f64; 6] = arr(&before["q"]);
    let q_start: [f64; 6] = arr(&api
        .create_session(&json!({"clock": "manual"}))
        .await?
        .state()
        .await?["q"]);
    assert!(
        q_before
            .iter()
            .zip(&q_start)
            .any(|(a, b)| (a - b).abs() > 1e-3),
        "the arm should have moved from its start: {q_before:?}"
    );
    server.stop().await?;

    let server = TestServer::spawn_with(config).await?;
    let api = server.api();
    let r = api.get(&s.path("")).await?;
    assert_eq!(r.status, StatusCode::OK, "restored session: {}", r.json);
    let after = r.json;
    assert_eq!(after["mode"], "guided");
    assert_eq!(after["clock"], "manual");
    assert_eq!(after["guide"], json!({"id": gid, "version": 1}));
    let q_after: [f64; 6] = arr(&after["q"]);
    for (a, b) in q_before.iter().zip(&q_after) {
        assert!(
            (a - b).abs() < 1e-6,
            "q restored: {q_before:?} vs {q_after:?}"
        );
    }
    // The old operator token still works; a wrong one does not.
    let r = api
        .put(&s.path("/mode"), Some(&s.token), &json!({"mode": "free"}))
        .await?;
    assert_eq!(r.status, StatusCode::OK, "{}", r.json);
    let r = api
        .put(
            &s.path("/mode"),
            Some(&"0".repeat(64)),
            &json!({"mode": "soft"}),
        )
        .await?;
    assert_eq!(r.status, StatusCode::FORBIDDEN);
    let r = api
        .post(&s.path("/step"), Some(&s.token), &json!({"ticks": 10}))
        .await?;
    assert_eq!(r.status, StatusCode::OK, "{}", r.json);
    let listed = api.get("/api/v1/sessions").await?.json;
    assert!(
        listed
            .as_array()
            .unwrap()
            .iter()
            .any(|x| x["id"] == s.id.as_str()),
        "listed after restore: {listed}"
    );
    server.stop().await?;
    // The gains came back too: the restored session's own summary, as it stored it.
    let store = vguide_server::storage::open(&url).await?;
    let row = store.session(&s.id).await?.expect("summary");
    let g = row.gains.expect("gains stored");
    assert_eq!((g.vm_damping, g.max_force_n), (7.5, 120.0));
    store.close().await?;
    drop(dir);
    Ok(())
}

async fn a_following_session_comes_back_on_the_latest_version(
    backend: Backend,
) -> anyhow::Result<()> {
    let (config, dir) = test_config(backend).await?;
    let server = TestServer::spawn_with(config.clone()).await?;
    let api = server.api();
    let g = api.create_guide("line", &line(4)).await?;
    let gid = g["id"].as_i64().unwrap();
    let follower = api
        .create_session(&json!({"clock": "realtime", "guide_id": gid}))
        .await?;
    let pinned = api
        .create_session(&json!({"clock": "manual", "guide_id": gid, "version": 1}))
        .await?;
    server.stop().await?;

    // While no server runs, the guide gains a version (another tool, another instance).
    let server = TestServer::spawn_with(config.clone()).await?;
    let r = server
        .api()
        .put(
            &format!("/api/v1/guides/{gid}/key_points/1"),
            None,
            &kp(0.46, 0.12, 0.31),
        )
        .await?;
    assert_eq!(r.status, StatusCode::CREATED, "{}", r.json);
    server.stop().await?;

    let server = TestServer::spawn_with(config).await?;
    let api = server.api();
    let f = api.get(&follower.path("")).await?;
    assert_eq!(f.status, StatusCode::OK, "{}", f.json);
    assert_eq!(
        f.json["guide"],
        json!({"id": gid, "version": 2}),
        "follower on the latest"
    );
    assert_eq!(f.json["clock"], "realtime");
    let p = api.get(&pinned.path("")).await?;
    assert_eq!(
        p.json["guide"],
        json!({"id": gid, "version": 1}),
        "pinned stays pinned"
    );
    server.stop().await?;
    drop(dir);
    Ok(())
}

async fn deleted_sessions_stay_deleted(backend: Backend) -> anyhow::Result<()> {
    let (config, dir) = test_config(backend).await?;
    let server = TestServer::spawn_with(config.clone()).await?;
    let api = server.api();
    let kept = api.create_session(&json!({"clock": "manual"})).await?;
    let gone = api.create_session(&json!({"clock": "manual"})).await?;
    let r = api.delete(&gone.path(""), Some(&gone.token)).await?;
    assert_eq!(r.status, StatusCode::NO_CONTENT);
    // Give the summary task a period to run: it must not re-insert the deleted one.
    tokio::time::sleep(std::time::Duration::from_millis(1200)).await;
    server.stop().await?;

    let server = TestServer::spawn_with(config).await?;
    let api = server.api();
    assert_eq!(api.get(&kept.path("")).await?.status, StatusCode::OK);
    assert_eq!(api.get(&gone.path("")).await?.status, StatusCode::NOT_FOUND);
    server.stop().await?;
    drop(dir);
    Ok(())
}

async fn a_guide_set_survives_a_restart(backend: Backend) -> anyhow::Result<()> {
    let (config, dir) = test_config(backend).await?;
    let server = TestServer::spawn_with(config.clone()).await?;
    let api = server.api();
    let a = api.create_guide("a", &line(4)).await?["id"]
        .as_i64()
        .unwrap();
    let shifted: Vec<Value> = (0..4)
        .map(|i| kp(0.4 + 0.05 * i as f64, 0.14 + 0.01 * (i * i) as f64, 0.3))
        .collect();
    let b = api.create_guide("b", &Value::Array(shifted)).await?["id"]
        .as_i64()
        .unwrap();
    let lib = api
        .post(
            "/api/v1/libraries",
            None,
            &json!({ "name": "two", "guides": [a, b] }),
        )
        .await?
        .json["id"]
        .as_i64()
        .unwrap();
    let s = api.create_session(&json!({ "clock": "manual" })).await?;
    let body = json!({ "library": lib, "blend": "nearest", "hysteresis_m": 0.004 });
    let r = api.put(&s.path("/guides"), Some(&s.token), &body).await?;
    assert_eq!(r.status, StatusCode::OK, "{}", r.json);
    s.step(10).await?;
    server.stop().await?;

    // While no server runs, B gains a version: the set follows it.
    let server = TestServer::spawn_with(config.clone()).await?;
    let r = server
        .api()
        .put(
            &format!("/api/v1/guides/{b}/key_points/1"),
            None,
            &kp(0.45, 0.155, 0.31),
        )
        .await?;
    assert_eq!(r.status, StatusCode::CREATED, "{}", r.json);
    server.stop().await?;

    let server = TestServer::spawn_with(config).await?;
    let api = server.api();
    let st = api.get(&s.path("")).await?;
    assert_eq!(st.status, StatusCode::OK, "{}", st.json);
    let blend = &st.json["blend"];
    assert_eq!(blend["params"]["blend"], "nearest", "{blend}");
    assert_eq!(blend["params"]["hysteresis_m"], 0.004);
    let members: Vec<(i64, u64)> = blend["guides"]
        .as_array()
        .unwrap()
        .iter()
        .map(|g| (g["id"].as_i64().unwrap(), g["version"].as_u64().unwrap()))
        .collect();
    assert_eq!(members, [(a, 1), (b, 2)]);
    // Viewers learn the set and its library after `hello`.
    let restored = vguide_tests::SessionHandle {
        api: api.clone(),
        ..s
    };
    let mut ws = restored.ws(30.0, false).await?;
    let m = ws
        .next_of("guide_set_changed", std::time::Duration::from_secs(10))
        .await?;
    assert_eq!(m["library"], lib);
    drop(ws);
    server.stop().await?;
    drop(dir);
    Ok(())
}
