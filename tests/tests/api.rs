//! REST API end to end against a real server on an ephemeral port: every route's happy path,
//! auth failures, invalid input of each kind (4xx naming the field, nothing changed), versions
//! and revert, restart on the same database, concurrent writers; each test once on SQLite and
//! once on Postgres (`sqlite::NAME`, `postgres::NAME`).

use reqwest::{Method, StatusCode};
use serde_json::{Value, json};
use std::sync::Arc;
use vguide_tests::{Api, Backend, TestServer, arr, backend_tests, pg, test_config};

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
    guide_routes_happy_path,
    session_routes_happy_path,
    meta_routes,
    every_auth_failure,
    invalid_input_is_rejected_and_changes_nothing,
    session_limit,
    restart_on_the_same_database_keeps_everything,
    concurrent_writers_on_two_servers,
);

async fn guide_routes_happy_path(backend: Backend) -> anyhow::Result<()> {
    let srv = TestServer::spawn_with_backend(backend).await?;
    let api = srv.api();
    let v1 = api.create_guide("demo", &line(5)).await?;
    assert_eq!(v1["version"], 1);
    assert_eq!(v1["change"]["kind"], "created");
    assert_eq!(v1["parameterization"], "arc_length");
    assert!(v1["s_max"].as_f64().unwrap() > 0.2);
    let id = v1["id"].as_i64().unwrap();
    let g = |p: &str| format!("/api/v1/guides/{id}{p}");

    let list = api.get("/api/v1/guides").await?;
    assert_eq!(list.status, StatusCode::OK);
    assert_eq!(list.json[0]["id"], id);
    assert_eq!(api.get(&g("")).await?.json["version"], 1);

    // Key point edits, each a version.
    let moved = api
        .put(&g("/key_points/2"), None, &kp(0.5, 0.17, 0.33))
        .await?;
    assert_eq!(moved.status, StatusCode::CREATED, "{}", moved.json);
    assert_eq!(moved.json["version"], 2);
    assert_eq!(
        moved.json["change"],
        json!({"kind": "key_point_moved", "index": 2})
    );
    assert_eq!(
        arr::<3>(&moved.json["key_points"][2]["position"]),
        [0.5, 0.17, 0.33]
    );
    let ins = api
        .post(
            &g("/key_points"),
            None,
            &json!({ "index": 1, "key_point": kp(0.42, 0.105, 0.3) }),
        )
        .await?;
    assert_eq!(ins.status, StatusCode::CREATED, "{}", ins.json);
    assert_eq!(ins.json["key_points"].as_array().unwrap().len(), 6);
    let del = api.delete(&g("/key_points/1"), None).await?;
    assert_eq!(del.status, StatusCode::CREATED);
    assert_eq!(del.json["version"], 4);
    assert_eq!(del.json["key_points"].as_array().unwrap().len(), 5);

    // Sec. 7.2 refinement with a portion 1 cm above the middle.
    let smp = api.get(&g("/samples?count=11")).await?;
    assert_eq!(smp.status, StatusCode::OK);
    let samples = smp.json["samples"].as_array().unwrap().clone();
    assert_eq!(samples.len(), 11);
    assert_eq!(samples[0]["s"], 0.0);
    assert_eq!(samples[0]["jacobian"].as_array().unwrap().len(), 6);
    let portion: Vec<Value> = samples[4..7]
        .iter()
        .map(|s| {
            let p = arr::<3>(&s["position"]);
            json!({ "position": [p[0], p[1], p[2] + 0.01], "orientation": s["orientation"] })
        })
        .collect();
    let refined = api
        .post(
            &g("/refine"),
            None,
            &json!({ "portion": portion, "alpha_1": 2.0 }),
        )
        .await?;
    assert_eq!(refined.status, StatusCode::CREATED, "{}", refined.json);
    assert_eq!(refined.json["change"]["kind"], "refined");
    assert_eq!(refined.json["change"]["alpha_1"], 2.0);
    // Sec. 7.3.
    let ro = api
        .post(
            &g("/refine_orientation"),
            None,
            &json!({ "s": 0.05, "orientation": [0.0, 0.9950042, 0.0998334, 0.0] }),
        )
        .await?;
    assert_eq!(ro.status, StatusCode::CREATED, "{}", ro.json);
    assert_eq!(ro.json["change"]["kind"], "orientation_taught");
    // Revert to version 1.
    let rv = api
        .post(&g("/revert"), None, &json!({ "version": 1 }))
        .await?;
    assert_eq!(rv.status, StatusCode::CREATED);
    assert_eq!(
        rv.json["change"],
        json!({"kind": "reverted", "to_version": 1})
    );
    assert_eq!(rv.json["key_points"], v1["key_points"]);
    let latest = rv.json["version"].as_u64().unwrap();

    let versions = api.get(&g("/versions")).await?;
    let kinds: Vec<&str> = versions
        .json
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v["change"]["kind"].as_str().unwrap())
        .collect();
    assert_eq!(
        kinds,
        [
            "created",
            "key_point_moved",
            "key_point_inserted",
            "key_point_deleted",
            "refined",
            "orientation_taught",
            "reverted"
        ]
    );
    // Old versions stay readable.
    let old = api.get(&g("/versions/2")).await?;
    assert_eq!(old.json, moved.json);
    // Samples at given s, of an old version.
    let at = api.get(&g("/samples?s=0,0.01,0.02&version=1")).await?;
    assert_eq!(at.json["version"], 1);
    assert_eq!(at.json["samples"][1]["s"], 0.01);
    // Optimistic concurrency: a stale base version is a conflict.
    let stale = api
        .put(
            &g("/key_points/0?base_version=1"),
            None,
            &kp(0.4, 0.1, 0.31),
        )
        .await?;
    assert_eq!(stale.status, StatusCode::CONFLICT);
    assert_eq!(stale.json["error"]["details"]["latest_version"], latest);
    // Delete.
    assert_eq!(
        api.delete(&g(""), None).await?.status,
        StatusCode::NO_CONTENT
    );
    assert_eq!(api.get(&g("")).await?.status, StatusCode::NOT_FOUND);
    Ok(())
}

async fn session_routes_happy_path(backend: Backend) -> anyhow::Result<()> {
    let srv = TestServer::spawn_with_backend(backend).await?;
    let api = srv.api();
    let v = api.create_guide("line", &line(4)).await?;
    let id = v["id"].as_i64().unwrap();
    let r = api
        .post(
            "/api/v1/sessions",
            None,
            &json!({ "guide_id": id, "clock": "manual", "mode": "guided" }),
        )
        .await?;
    assert_eq!(r.status, StatusCode::CREATED, "{}", r.json);
    let st = &r.json["state"];
    for field in [
        "id",
        "mode",
        "clock",
        "guide",
        "tick",
        "time_s",
        "q",
        "dq",
        "tool",
        "tool_twist",
        "vm",
        "force",
        "beta",
        "operator",
        "stats",
        "faults",
    ] {
        assert!(st.get(field).is_some(), "state lacks {field}");
    }
    assert_eq!(st["mode"], "guided");
    assert_eq!(st["guide"], json!({ "id": id, "version": 1 }));
    let s = api.create_session(&json!({ "clock": "manual" })).await?;
    let after = s.step(500).await?;
    assert_eq!(after["tick"], 501);
    assert!((after["time_s"].as_f64().unwrap() - 0.501).abs() < 1e-9);
    // The most one call may step (docs: ≤ 20 000 ticks).
    assert_eq!(s.step(20_000).await?["tick"], 20_501);
    assert_eq!(s.mode("soft").await?["mode"], "soft");
    let attached = s.attach(id, Some(1)).await?;
    assert_eq!(attached["guide"]["version"], 1);
    assert!(attached["vm"].is_object());
    // Hot swap to a new version.
    api.put(
        &format!("/api/v1/guides/{id}/key_points/1"),
        None,
        &kp(0.45, 0.115, 0.31),
    )
    .await?;
    assert_eq!(s.attach(id, None).await?["guide"]["version"], 2);
    let w = s.wrench([5.0, 0.0, 0.0, 0.0, 0.0, 0.0]).await?;
    assert_eq!(
        arr::<6>(&w["operator"]["wrench"]),
        [5.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    );
    let h = s.hand([0.5, 0.1, 0.3], Some([0.0, 1.0, 0.0, 0.0])).await?;
    assert_eq!(
        h["operator"]["hand_pose"]["position"],
        json!([0.5, 0.1, 0.3])
    );
    assert_eq!(s.release().await?["operator"].get("hand_pose"), None);
    let gains = api
        .put(
            &s.path("/gains"),
            Some(&s.token),
            &json!({ "stiffness": [5000, 5000, 5000, 1000, 1000, 1000] }),
        )
        .await?;
    assert_eq!(gains.status, StatusCode::OK, "{}", gains.json);
    let reset = api
        .post(&s.path("/reset"), Some(&s.token), &json!({}))
        .await?;
    assert_eq!(reset.status, StatusCode::OK);
    assert!(arr::<6>(&reset.json["dq"]).iter().all(|v| *v == 0.0));
    // Record and cancel.
    s.mode("free").await?;
    let rec = s.record(None).await?;
    assert_eq!(rec["kind"], "key_points");
    assert_eq!(rec["points"].as_array().unwrap().len(), 1);
    assert_eq!(
        api.request(
            Method::POST,
            &s.path("/record/cancel"),
            Some(&s.token),
            None
        )
        .await?
        .status,
        StatusCode::NO_CONTENT
    );
    let list = api.get("/api/v1/sessions").await?;
    assert_eq!(list.json.as_array().unwrap().len(), 2);
    assert_eq!(
        api.delete(&s.path(""), Some(&s.token)).await?.status,
        StatusCode::NO_CONTENT
    );
    assert_eq!(api.get(&s.path("")).await?.status, StatusCode::NOT_FOUND);
    Ok(())
}

async fn meta_routes(backend: Backend) -> anyhow::Result<()> {
    let srv = TestServer::spawn_with_backend(backend).await?;
    let api = srv.api();
    // Every error is the JSON error format, a wrong method and an unknown route included
    // (issue 12 finding 5: `POST /api/v1/robot` was a 405 with an empty body).
    let r = api.post("/api/v1/robot", None, &json!({})).await?;
    assert_eq!(r.status, StatusCode::METHOD_NOT_ALLOWED);
    assert_eq!(r.code(), "method_not_allowed", "{}", r.json);
    let r = api.get("/api/v1/no/such/route").await?;
    assert_eq!(r.status, StatusCode::NOT_FOUND);
    assert_eq!(r.code(), "not_found", "{}", r.json);
    let doc = api.get("/api/v1/openapi.json").await?;
    assert_eq!(doc.status, StatusCode::OK);
    assert_eq!(doc.json["openapi"], "3.1.0");
    let paths = doc.json["paths"].as_object().unwrap();
    for p in [
        "/api/v1/guides",
        "/api/v1/guides/{id}",
        "/api/v1/guides/{id}/versions/{version}",
        "/api/v1/guides/{id}/key_points",
        "/api/v1/guides/{id}/key_points/{index}",
        "/api/v1/guides/{id}/refine",
        "/api/v1/guides/{id}/refine_orientation",
        "/api/v1/guides/{id}/revert",
        "/api/v1/guides/{id}/samples",
        "/api/v1/guides/{id}/metrics",
        "/api/v1/sessions",
        "/api/v1/sessions/{id}",
        "/api/v1/sessions/{id}/step",
        "/api/v1/sessions/{id}/mode",
        "/api/v1/sessions/{id}/guide",
        "/api/v1/sessions/{id}/operator",
        "/api/v1/sessions/{id}/record",
        "/api/v1/sessions/{id}/record/finish",
        "/api/v1/sessions/{id}/record/cancel",
        "/api/v1/sessions/{id}/ws",
        "/api/v1/scenarios",
        "/api/v1/scenarios/{name}",
        "/metrics",
        "/healthz",
    ] {
        assert!(paths.contains_key(p), "OpenAPI lacks {p}");
    }
    let docs = api.get("/api/v1/docs").await?;
    assert!(docs.json.as_str().unwrap().contains("openapi.json"));
    assert_eq!(api.get("/healthz").await?.json["status"], "ok");
    let robot = api.get("/api/v1/robot").await?;
    assert_eq!(robot.json["joint_names"].as_array().unwrap().len(), 6);
    assert!(robot.json["shapes"].as_array().unwrap().len() > 6);
    let sc = api.get("/api/v1/scenarios").await?;
    assert_eq!(sc.json[0]["name"], "contour");
    let m = api
        .http
        .get(format!("{}/metrics", api.base))
        .send()
        .await?
        .text()
        .await?;
    for name in [
        "vguide_sessions",
        "vguide_ticks_total",
        "vguide_missed_deadlines_total",
        "vguide_tick_duration_seconds_bucket",
        "vguide_ws_clients",
        "vguide_http_requests_total",
        "vguide_http_request_duration_seconds_bucket",
    ] {
        assert!(m.contains(name), "metrics lack {name}");
    }
    assert_eq!(api.get("/api/v1/nope").await?.code(), "not_found");
    Ok(())
}

async fn every_auth_failure(backend: Backend) -> anyhow::Result<()> {
    let srv = TestServer::spawn_with_backend(backend).await?;
    let api = srv.api();
    let s = api.create_session(&json!({ "clock": "manual" })).await?;
    let calls: Vec<(Method, &str, Value)> = vec![
        (Method::DELETE, "", Value::Null),
        (Method::POST, "/step", json!({ "ticks": 1 })),
        (Method::PUT, "/mode", json!({ "mode": "free" })),
        (Method::PUT, "/guide", json!({ "guide_id": null })),
        (Method::PUT, "/operator", json!({})),
        (Method::PUT, "/gains", json!({})),
        (Method::POST, "/reset", json!({})),
        (Method::POST, "/record", json!({})),
        (Method::POST, "/record/finish", json!({})),
        (Method::POST, "/record/cancel", Value::Null),
    ];
    for (m, p, body) in &calls {
        let b = if body.is_null() { None } else { Some(body) };
        let none = api.request(m.clone(), &s.path(p), None, b).await?;
        assert_eq!(
            none.status,
            StatusCode::UNAUTHORIZED,
            "{m} {p} without a token"
        );
        assert_eq!(none.code(), "unauthorized");
        let wrong = api
            .request(m.clone(), &s.path(p), Some("not-the-token"), b)
            .await?;
        assert_eq!(
            wrong.status,
            StatusCode::FORBIDDEN,
            "{m} {p} with a wrong token"
        );
    }
    // Observers may read.
    assert_eq!(api.get(&s.path("")).await?.status, StatusCode::OK);
    // Another session's token is wrong here.
    let other = api.create_session(&json!({ "clock": "manual" })).await?;
    let r = api
        .post(&s.path("/step"), Some(&other.token), &json!({ "ticks": 1 }))
        .await?;
    assert_eq!(r.status, StatusCode::FORBIDDEN);
    srv.stop().await?;

    // With --api-token, guide mutations need it; reads do not.
    let (mut cfg, _dir) = test_config(backend).await?;
    cfg.api_token = Some("secret".into());
    let srv = TestServer::spawn_with(cfg).await?;
    let api = srv.api();
    let body = json!({ "name": "g", "key_points": line(3) });
    let r = api.post("/api/v1/guides", None, &body).await?;
    assert_eq!(r.status, StatusCode::UNAUTHORIZED);
    let r = api.post("/api/v1/guides", Some("nope"), &body).await?;
    assert_eq!(r.status, StatusCode::FORBIDDEN);
    let r = api.post("/api/v1/guides", Some("secret"), &body).await?;
    assert_eq!(r.status, StatusCode::CREATED);
    let id = r.json["id"].as_i64().unwrap();
    for (m, p, b) in [
        (
            Method::PUT,
            format!("/api/v1/guides/{id}/key_points/0"),
            Some(kp(0.4, 0.1, 0.32)),
        ),
        (
            Method::POST,
            format!("/api/v1/guides/{id}/key_points"),
            Some(json!({ "index": 0, "key_point": kp(0.3, 0.1, 0.3) })),
        ),
        (
            Method::DELETE,
            format!("/api/v1/guides/{id}/key_points/0"),
            None,
        ),
        (
            Method::POST,
            format!("/api/v1/guides/{id}/revert"),
            Some(json!({ "version": 1 })),
        ),
        (
            Method::POST,
            format!("/api/v1/guides/{id}/refine_orientation"),
            Some(json!({ "s": 0.0, "orientation": [0, 1, 0, 0] })),
        ),
        (
            Method::POST,
            format!("/api/v1/guides/{id}/refine"),
            Some(json!({ "portion": [kp(0.4, 0.1, 0.3)] })),
        ),
        (Method::DELETE, format!("/api/v1/guides/{id}"), None),
    ] {
        let r = api.request(m.clone(), &p, None, b.as_ref()).await?;
        assert_eq!(r.status, StatusCode::UNAUTHORIZED, "{m} {p}");
        let r = api.request(m.clone(), &p, Some("nope"), b.as_ref()).await?;
        assert_eq!(r.status, StatusCode::FORBIDDEN, "{m} {p}");
    }
    assert_eq!(
        api.get(&format!("/api/v1/guides/{id}")).await?.json["version"],
        1
    );
    Ok(())
}

/// Every invalid request gets a 4xx naming the field, and changes nothing.
async fn invalid_input_is_rejected_and_changes_nothing(backend: Backend) -> anyhow::Result<()> {
    let srv = TestServer::spawn_with_backend(backend).await?;
    let api = srv.api();
    let v1 = api.create_guide("base", &line(4)).await?;
    let id = v1["id"].as_i64().unwrap();
    let g = |p: &str| format!("/api/v1/guides/{id}{p}");
    let nan_like = "1e999";
    let cases: Vec<(Method, String, String, u16, &str)> = vec![
        // (method, path, raw JSON body, status, field)
        (Method::POST, "/api/v1/guides".into(), json!({"name": "x", "key_points": [kp(0.4, 0.0, 0.3)]}).to_string(), 422, "key_points"),
        (Method::POST, "/api/v1/guides".into(), json!({"name": "x", "key_points": [kp(0.4, 0.0, 0.3), {"position": [0.5, 0, 0.3], "orientation": [0, 0, 0, 0]}]}).to_string(), 422, "key_points[1].orientation"),
        (Method::POST, "/api/v1/guides".into(), json!({"name": "x", "key_points": [kp(0.4, 0.0, 0.3), {"position": [0.5, 0, 0.3], "orientation": [2, 0, 0, 0]}]}).to_string(), 422, "key_points[1].orientation"),
        (Method::POST, "/api/v1/guides".into(), json!({"name": "x", "key_points": [kp(0.4, 0.0, 0.3), kp(0.4, 0.0, 0.3)]}).to_string(), 422, "key_points[1]"),
        (Method::POST, "/api/v1/guides".into(), json!({"name": "x", "key_points": line(3), "lever_arm_m": 0.0}).to_string(), 422, "lever_arm_m"),
        (Method::POST, "/api/v1/guides".into(), json!({"name": "x", "key_points": line(3), "lever_arm_m": -1.0}).to_string(), 422, "lever_arm_m"),
        (Method::POST, "/api/v1/guides".into(), json!({"name": "", "key_points": line(3)}).to_string(), 422, "name"),
        (Method::POST, "/api/v1/guides".into(), json!({"name": "x", "key_points": line(3), "parameterization": "spline"}).to_string(), 422, "parameterization"),
        (Method::POST, "/api/v1/guides".into(), json!({"name": "x", "key_points": line(3), "colour": 1}).to_string(), 422, "colour"),
        (Method::POST, "/api/v1/guides".into(), json!({"name": "x"}).to_string(), 422, "body"),
        (Method::POST, "/api/v1/guides".into(), format!(r#"{{"name":"x","key_points":[{{"position":[{nan_like},0,0],"orientation":[1,0,0,0]}},{{"position":[1,0,0],"orientation":[1,0,0,0]}}]}}"#), 422, "key_points[0].position[0]"),
        (Method::POST, "/api/v1/guides".into(), json!({"name": "x", "key_points": [{"position": [0.4, 0.0], "orientation": [1, 0, 0, 0]}]}).to_string(), 422, "key_points[0].position"),
        // Issue 12 finding 12: one element too many was a 400 with no field.
        (Method::POST, "/api/v1/guides".into(), json!({"name": "x", "key_points": [{"position": [0.4, 0.0, 0.0, 9.0], "orientation": [1, 0, 0, 0]}, kp(0.5, 0.0, 0.3)]}).to_string(), 422, "key_points[0].position"),
        // …and an array body created a session.
        (Method::POST, "/api/v1/sessions".into(), "[null, null]".into(), 422, "body"),
        (Method::POST, "/api/v1/guides".into(), "{\"name\": \"x\", ".into(), 400, ""),
        (Method::PUT, g("/key_points/9"), kp(0.4, 0.1, 0.3).to_string(), 404, "index"),
        (Method::PUT, g("/key_points/1"), json!({"position": [0.4, 0.1, 0.3], "orientation": [0, 0, 0, 0]}).to_string(), 422, "orientation"),
        (Method::PUT, g("/key_points/1"), kp(0.4, 0.1, 0.3).to_string(), 422, "key_points[1]"),
        (Method::POST, g("/key_points"), json!({"index": 9, "key_point": kp(0.3, 0.1, 0.3)}).to_string(), 422, "index"),
        (Method::POST, g("/refine"), json!({"portion": [kp(0.45, 0.11, 0.31)], "alpha_1": 0.0}).to_string(), 422, "alpha_1"),
        (Method::POST, g("/refine"), json!({"portion": []}).to_string(), 422, "portion"),
        (Method::POST, g("/refine_orientation"), json!({"s": 99.0, "orientation": [0, 1, 0, 0]}).to_string(), 422, "s"),
        (Method::POST, g("/refine_orientation"), json!({"s": 0.1, "orientation": [0, 0, 0, 0]}).to_string(), 422, "orientation"),
        (Method::POST, g("/revert"), json!({"version": 42}).to_string(), 422, "version"),
    ];
    for (m, p, body, status, field) in &cases {
        let r = api
            .raw(
                m.clone(),
                p,
                None,
                "application/json",
                body.clone().into_bytes(),
            )
            .await?;
        assert_eq!(r.status.as_u16(), *status, "{m} {p} {body}: {}", r.json);
        if !field.is_empty() {
            assert_eq!(r.field(), *field, "{m} {p} {body}: {}", r.json);
        }
        assert!(
            r.json["error"]["message"]
                .as_str()
                .is_some_and(|s| !s.is_empty())
        );
    }
    // Content type, body size, query and path errors.
    let r = api
        .raw(
            Method::POST,
            "/api/v1/guides",
            None,
            "text/plain",
            b"{}".to_vec(),
        )
        .await?;
    assert_eq!(r.status, StatusCode::UNSUPPORTED_MEDIA_TYPE);
    // Not JSON either (issue 12 finding 12), while a charset parameter is fine.
    let r = api
        .raw(
            Method::POST,
            "/api/v1/sessions",
            None,
            "application/jsonx",
            b"{}".to_vec(),
        )
        .await?;
    assert_eq!(r.status, StatusCode::UNSUPPORTED_MEDIA_TYPE, "{}", r.json);
    let r = api
        .raw(
            Method::POST,
            "/api/v1/sessions",
            None,
            "application/json; charset=utf-8",
            br#"{"clock":"manual"}"#.to_vec(),
        )
        .await?;
    assert_eq!(r.status, StatusCode::CREATED, "{}", r.json);
    let huge = vec![b' '; 3 * 1024 * 1024];
    let r = api
        .raw(
            Method::POST,
            "/api/v1/guides",
            None,
            "application/json",
            huge,
        )
        .await?;
    assert_eq!(r.status, StatusCode::PAYLOAD_TOO_LARGE);
    assert_eq!(r.code(), "body_too_large");
    let many: Vec<Value> = (0..10_001).map(|i| kp(i as f64 * 1e-3, 0.0, 0.3)).collect();
    let r = api
        .post(
            "/api/v1/guides",
            None,
            &json!({"name": "many", "key_points": many}),
        )
        .await?;
    assert_eq!(r.status, StatusCode::UNPROCESSABLE_ENTITY);
    assert_eq!(r.code(), "too_many_key_points");
    assert_eq!(api.get(&g("/samples?count=1")).await?.field(), "count");
    assert_eq!(api.get(&g("/samples?s=0,abc")).await?.field(), "s");
    // Out of range: 422 naming it; not a number: 400 naming it.
    assert_eq!(
        api.get(&g("/samples?s=-1")).await?.status,
        StatusCode::UNPROCESSABLE_ENTITY
    );
    assert_eq!(api.get(&g("/samples?s=-1")).await?.field(), "s");
    assert_eq!(
        api.get(&g("/samples?s=0,abc")).await?.status,
        StatusCode::BAD_REQUEST
    );
    assert_eq!(
        api.get(&g("/samples?bogus=1")).await?.status,
        StatusCode::BAD_REQUEST
    );
    assert_eq!(
        api.get("/api/v1/guides/abc").await?.status,
        StatusCode::BAD_REQUEST
    );
    assert_eq!(
        api.get("/api/v1/guides/999").await?.status,
        StatusCode::NOT_FOUND
    );
    assert_eq!(
        api.get(&g("/metrics?scenario=nope")).await?.status,
        StatusCode::NOT_FOUND
    );
    // Nothing changed.
    let list = api.get("/api/v1/guides").await?;
    assert_eq!(list.json.as_array().unwrap().len(), 1);
    assert_eq!(api.get(&g("")).await?.json, v1);

    // Sessions.
    let s = api.create_session(&json!({ "clock": "manual" })).await?;
    let before = s.state().await?;
    let t = Some(s.token.as_str());
    let scases: Vec<(Method, String, String, u16, &str)> = vec![
        (
            Method::POST,
            s.path("/step"),
            json!({"ticks": 0}).to_string(),
            422,
            "ticks",
        ),
        (
            Method::POST,
            s.path("/step"),
            json!({"ticks": -1}).to_string(),
            422,
            "ticks",
        ),
        (
            Method::POST,
            s.path("/step"),
            json!({"ticks": 10_000_000}).to_string(),
            422,
            "ticks",
        ),
        (
            // One past the documented limit (issue 12 finding 8).
            Method::POST,
            s.path("/step"),
            json!({"ticks": 20_001}).to_string(),
            422,
            "ticks",
        ),
        (
            Method::PUT,
            s.path("/mode"),
            json!({"mode": "turbo"}).to_string(),
            422,
            "mode",
        ),
        (
            Method::PUT,
            s.path("/operator"),
            json!({"wrench": [1, 2, 3]}).to_string(),
            422,
            "wrench",
        ),
        (
            Method::PUT,
            s.path("/operator"),
            format!(r#"{{"wrench":[{nan_like},0,0,0,0,0]}}"#),
            422,
            "wrench[0]",
        ),
        (
            Method::PUT,
            s.path("/operator"),
            json!({"wrench": [5000, 0, 0, 0, 0, 0]}).to_string(),
            422,
            "wrench[0]",
        ),
        (
            Method::PUT,
            s.path("/operator"),
            json!({"hand_pose": {"position": [50, 0, 0]}}).to_string(),
            422,
            "hand_pose.position[0]",
        ),
        (
            Method::PUT,
            s.path("/operator"),
            json!({"hand_pose": {"position": [0.5, 0, 0.3], "orientation": [0, 0, 0, 0]}})
                .to_string(),
            422,
            "hand_pose.orientation",
        ),
        (
            Method::PUT,
            s.path("/operator"),
            json!({"wrench": [0, 0, 0, 0, 0, 0], "hand_pose": {"position": [0.5, 0, 0.3]}})
                .to_string(),
            422,
            "body",
        ),
        (
            Method::PUT,
            s.path("/gains"),
            json!({"d_max_m": -0.01}).to_string(),
            422,
            "gains.d_max_m",
        ),
        (
            Method::PUT,
            s.path("/gains"),
            json!({"stiffness": [1, 2]}).to_string(),
            422,
            "stiffness",
        ),
        (
            Method::PUT,
            s.path("/guide"),
            json!({"guide_id": 999}).to_string(),
            422,
            "guide_id",
        ),
        (
            Method::PUT,
            s.path("/guide"),
            json!({"guide_id": id, "version": 7}).to_string(),
            422,
            "guide_id",
        ),
        (
            Method::POST,
            s.path("/reset"),
            json!({"q": [0, 0, 0, 0, 0, 99]}).to_string(),
            422,
            "q[5]",
        ),
        (
            Method::POST,
            s.path("/record"),
            json!({"sample_period_s": 0.0}).to_string(),
            422,
            "sample_period_s",
        ),
        (Method::POST, s.path("/record/finish"), "{}".into(), 409, ""),
        (Method::POST, s.path("/record/cancel"), "{}".into(), 409, ""),
    ];
    for (m, p, body, status, field) in &scases {
        let r = api
            .raw(
                m.clone(),
                p,
                t,
                "application/json",
                body.clone().into_bytes(),
            )
            .await?;
        assert_eq!(r.status.as_u16(), *status, "{m} {p} {body}: {}", r.json);
        if !field.is_empty() {
            assert_eq!(r.field(), *field, "{m} {p} {body}: {}", r.json);
        }
    }
    let after = s.state().await?;
    assert_eq!(
        before["tick"], after["tick"],
        "an invalid request stepped the session"
    );
    assert_eq!(after["mode"], "free");
    assert_eq!(after["guide"], Value::Null);
    assert_eq!(after["recording"], Value::Null);
    // Session creation errors.
    for (body, field) in [
        (json!({"clock": "sundial"}), "clock"),
        (json!({"guide_id": 999}), "guide_id"),
        (json!({"version": 2}), "version"),
        (json!({"scenario": "nope"}), "scenario"),
        (json!({"gains": {"vm_damping": 0}}), "gains.vm_damping"),
    ] {
        let r = api.post("/api/v1/sessions", None, &body).await?;
        assert_eq!(
            r.status,
            StatusCode::UNPROCESSABLE_ENTITY,
            "{body}: {}",
            r.json
        );
        assert_eq!(r.field(), field);
    }
    // State-dependent conflicts.
    let rt = api.create_session(&json!({ "clock": "realtime" })).await?;
    let r = api
        .post(&rt.path("/step"), Some(&rt.token), &json!({"ticks": 1}))
        .await?;
    assert_eq!(r.status, StatusCode::CONFLICT);
    assert_eq!(r.code(), "not_manual");
    s.mode("guided").await?;
    let r = api.post(&s.path("/record"), t, &json!({})).await?;
    assert_eq!(r.status, StatusCode::CONFLICT);
    assert_eq!(r.code(), "wrong_mode");
    s.mode("soft").await?;
    let r = api.post(&s.path("/record"), t, &json!({})).await?;
    assert_eq!(r.code(), "no_guide");
    s.mode("free").await?;
    s.record(None).await?;
    let r = api.post(&s.path("/record"), t, &json!({})).await?;
    assert_eq!(r.code(), "too_close");
    let r = api.post(&s.path("/record/finish"), t, &json!({})).await?;
    assert_eq!(r.code(), "too_few_key_points");
    assert_eq!(
        api.get("/api/v1/guides")
            .await?
            .json
            .as_array()
            .unwrap()
            .len(),
        1
    );
    assert_eq!(
        api.get("/api/v1/sessions/nope").await?.status,
        StatusCode::NOT_FOUND
    );
    Ok(())
}

async fn session_limit(backend: Backend) -> anyhow::Result<()> {
    let (mut cfg, _dir) = test_config(backend).await?;
    cfg.max_sessions = 2;
    let srv = TestServer::spawn_with(cfg).await?;
    let api = srv.api();
    api.create_session(&json!({ "clock": "manual" })).await?;
    let b = api.create_session(&json!({ "clock": "manual" })).await?;
    let r = api
        .post("/api/v1/sessions", None, &json!({ "clock": "manual" }))
        .await?;
    assert_eq!(r.status, StatusCode::TOO_MANY_REQUESTS);
    assert_eq!(r.code(), "too_many_sessions");
    api.delete(&b.path(""), Some(&b.token)).await?;
    api.create_session(&json!({ "clock": "manual" })).await?;
    Ok(())
}

async fn restart_on_the_same_database_keeps_everything(backend: Backend) -> anyhow::Result<()> {
    let (cfg, _dir) = test_config(backend).await?;
    let srv = TestServer::spawn_with(cfg.clone()).await?;
    let api = srv.api();
    let v = api.create_guide("kept", &line(4)).await?;
    let id = v["id"].as_i64().unwrap();
    api.put(
        &format!("/api/v1/guides/{id}/key_points/0"),
        None,
        &kp(0.39, 0.1, 0.3),
    )
    .await?;
    let s = api.create_session(&json!({ "clock": "manual" })).await?;
    s.record(None).await?;
    s.cancel().await?;
    let before_versions = api
        .get(&format!("/api/v1/guides/{id}/versions"))
        .await?
        .json;
    let before_latest = api.get(&format!("/api/v1/guides/{id}")).await?.json;
    srv.stop().await?;
    let srv = TestServer::spawn_with(cfg).await?;
    let api: Api = srv.api();
    assert_eq!(
        api.get(&format!("/api/v1/guides/{id}/versions"))
            .await?
            .json,
        before_versions
    );
    assert_eq!(
        api.get(&format!("/api/v1/guides/{id}")).await?.json,
        before_latest
    );
    assert_eq!(
        api.get(&format!("/api/v1/guides/{id}/versions/1"))
            .await?
            .json,
        v
    );
    Ok(())
}

/// 8 and 32 concurrent REST writers on one guide, spread over two servers on one database (two
/// instances): with `base_version` exactly one wins and every other gets 409; without, every
/// edit lands as its own version. Never a 5xx.
async fn concurrent_writers_on_two_servers(backend: Backend) -> anyhow::Result<()> {
    let (cfg, _dir) = test_config(backend).await?;
    let a = TestServer::spawn_with(cfg.clone()).await?;
    let b = TestServer::spawn_with(cfg).await?;
    let apis = [a.api(), b.api()];
    let id = apis[0].create_guide("raced", &line(4)).await?["id"]
        .as_i64()
        .unwrap();
    let mut latest = 1;
    for writers in [8usize, 32] {
        for base in [Some(latest), None] {
            let query = base.map_or(String::new(), |b| format!("?base_version={b}"));
            let tasks: Vec<_> = (0..writers)
                .map(|w| {
                    let api = apis[w % 2].clone();
                    let path = format!("/api/v1/guides/{id}/key_points/1{query}");
                    tokio::spawn(async move {
                        api.put(&path, None, &kp(0.45, 0.11 + 1e-4 * w as f64, 0.3))
                            .await
                    })
                })
                .collect();
            let mut versions = Vec::new();
            let mut conflicts = 0;
            for t in tasks {
                let r = t.await??;
                match r.status {
                    StatusCode::CREATED => versions.push(r.json["version"].as_u64().unwrap()),
                    StatusCode::CONFLICT if base.is_some() => {
                        assert_eq!(r.code(), "version_conflict");
                        conflicts += 1;
                    }
                    other => panic!("{writers} writers, base {base:?}: {other} {}", r.json),
                }
            }
            versions.sort();
            let won = if base.is_some() { 1 } else { writers };
            assert_eq!(
                versions,
                (latest + 1..=latest + won as u64).collect::<Vec<_>>()
            );
            assert_eq!(conflicts, writers - won);
            latest += won as u64;
        }
    }
    for api in &apis {
        assert_eq!(
            api.get(&format!("/api/v1/guides/{id}")).await?.json["version"],
            latest
        );
    }
    Ok(())
}

/// Postgres going down under a live session: store calls answer 503 `store_unavailable` (a JSON
/// error), the session's loop keeps running; Postgres back: writes work again.
#[tokio::test]
async fn postgres_outage_is_503_and_recovers() -> anyhow::Result<()> {
    let cluster =
        Arc::new(tokio::task::spawn_blocking(|| pg::PgCluster::start(pg::TEST_SETTINGS)).await??);
    let (mut cfg, _dir) = test_config(Backend::Sqlite).await?;
    cfg.database_url = Some(cluster.create_database()?);
    let srv = TestServer::spawn_with(cfg).await?;
    let api = srv.api();
    let id = api.create_guide("before", &line(4)).await?["id"]
        .as_i64()
        .unwrap();
    let s = api
        .create_session(&json!({ "clock": "manual", "guide_id": id, "mode": "guided" }))
        .await?;
    let c = cluster.clone();
    tokio::task::spawn_blocking(move || c.stop_server()).await??;
    let create = json!({ "name": "during", "key_points": line(3) });
    let r = api.post("/api/v1/guides", None, &create).await?;
    assert_eq!(r.status, StatusCode::SERVICE_UNAVAILABLE, "{}", r.json);
    assert_eq!(r.code(), "store_unavailable");
    assert!(
        r.json["error"]["message"]
            .as_str()
            .is_some_and(|m| !m.is_empty())
    );
    let edit = format!("/api/v1/guides/{id}/key_points/1");
    let r = api.put(&edit, None, &kp(0.45, 0.115, 0.3)).await?;
    assert_eq!(r.status, StatusCode::SERVICE_UNAVAILABLE, "{}", r.json);
    assert_eq!(r.code(), "store_unavailable");
    let r = api.get("/api/v1/guides").await?;
    assert_eq!(r.status, StatusCode::SERVICE_UNAVAILABLE, "{}", r.json);
    // The live session does not need the store.
    let before = s.state().await?["tick"].as_u64().unwrap();
    assert_eq!(s.step(100).await?["tick"].as_u64().unwrap(), before + 100);
    let c = cluster.clone();
    tokio::task::spawn_blocking(move || c.start_server()).await??;
    api.create_guide("after", &line(3)).await?;
    let r = api.put(&edit, None, &kp(0.45, 0.115, 0.3)).await?;
    assert_eq!(r.status, StatusCode::CREATED, "{}", r.json);
    assert_eq!(s.attach(id, None).await?["guide"]["version"], 2);
    assert_eq!(
        api.get("/api/v1/guides")
            .await?
            .json
            .as_array()
            .unwrap()
            .len(),
        2
    );
    srv.stop().await?;
    Ok(())
}
