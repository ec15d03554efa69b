//! A server with three robots (`--robot panda=… --robot ur10=…` beside the built-in ur5e,
//! docs/robots.md): the catalogue over REST, sessions on each robot, their state and
//! WebSocket `hello`, the checks that name the field, and a restart on the same robot.

use reqwest::StatusCode;
use serde_json::{Value, json};
use std::time::Duration;
use vguide_tests::{Backend, TestServer, robot_data_dir, test_config};

async fn three_robots() -> anyhow::Result<(vguide_server::config::Config, tempfile::TempDir)> {
    let (mut config, dir) = test_config(Backend::Sqlite).await?;
    let root = robot_data_dir();
    config.robots = vec![
        format!(
            "panda={}",
            root.join("robots/panda_description/urdf/panda.urdf")
                .display()
        )
        .parse()
        .map_err(anyhow::Error::msg)?,
        format!(
            "ur10={}:tool0",
            root.join("robots/ur_description/urdf/ur10_robot.urdf")
                .display()
        )
        .parse()
        .map_err(anyhow::Error::msg)?,
    ];
    Ok((config, dir))
}

#[tokio::test]
async fn three_robots_are_served_and_each_runs_a_session() -> anyhow::Result<()> {
    let (config, _dir) = three_robots().await?;
    let server = TestServer::spawn_with(config).await?;
    let api = server.api();

    let list = api.get("/api/v1/robots").await?;
    assert_eq!(list.status, StatusCode::OK);
    let names: Vec<&str> = list
        .json
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["ur5e", "panda", "ur10"]);
    assert_eq!(list.json[0]["default"], true);
    let panda = api.get("/api/v1/robots/panda").await?;
    assert_eq!(panda.json["dof"], 7);
    assert_eq!(panda.json["tip_link"], "panda_hand_tcp");
    assert_eq!(panda.json["joints"].as_array().unwrap().len(), 7);
    assert_eq!(panda.json["home_q"].as_array().unwrap().len(), 7);
    assert_eq!(panda.json["joints"][3]["upper_rad"], -0.0698);
    // The Panda's meshes, revalidated by ETag; the built-in arm has none.
    let url = format!("{}/api/v1/robots/panda/meshes", server.base);
    let r = api.http.get(&url).send().await?;
    assert_eq!(r.status(), StatusCode::OK);
    let etag = r.headers()["etag"].to_str()?.to_string();
    let bytes = r.bytes().await?;
    let meshes = vguide_shared::robot_mesh::RobotMeshes::decode(&bytes)?;
    assert!(meshes.triangle_count() > 1000);
    let r = api
        .http
        .get(&url)
        .header("if-none-match", &etag)
        .send()
        .await?;
    assert_eq!(r.status(), StatusCode::NOT_MODIFIED);
    let r = api.get("/api/v1/robots/ur5e/meshes").await?;
    assert_eq!(r.status, StatusCode::NOT_FOUND);
    let missing = api.get("/api/v1/robots/nope").await?;
    assert_eq!(missing.status, StatusCode::NOT_FOUND, "{}", missing.json);

    for (name, dof) in [("ur5e", 6), ("panda", 7), ("ur10", 6)] {
        let s = api
            .create_session(&json!({"clock": "manual", "robot": name}))
            .await?;
        let st = s.step(200).await?;
        assert_eq!(st["robot"], name);
        for key in ["q", "dq", "links"] {
            assert_eq!(st[key].as_array().unwrap().len(), dof, "{name}: {key}");
        }
        // At rest at home: gravity compensation holds it.
        let moved: f64 = st["dq"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap().abs())
            .sum();
        assert!(moved < 1e-3, "{name}: dq {}", st["dq"]);
        let mut ws = s.ws(30.0, false).await?;
        let hello = ws.next_of("hello", Duration::from_secs(5)).await?;
        assert_eq!(hello["robot"]["name"], name);
        assert_eq!(hello["robot"]["dof"], dof);
        assert!(
            !hello["robot"]["shapes"].as_array().unwrap().is_empty(),
            "{name}: nothing to draw"
        );
        // A reset with the wrong number of angles names `q`.
        let r = api
            .post(
                &s.path("/reset"),
                Some(&s.token),
                &json!({"q": [0.0, 0.0, 0.0, 0.0, 0.0]}),
            )
            .await?;
        assert_eq!(r.status, StatusCode::UNPROCESSABLE_ENTITY);
        assert_eq!(r.field(), "q", "{}", r.json);
        let home: Value = api.get(&format!("/api/v1/robots/{name}")).await?.json["home_q"].clone();
        let r = api
            .post(&s.path("/reset"), Some(&s.token), &json!({"q": home}))
            .await?;
        assert_eq!(r.status, StatusCode::OK, "{name}: {}", r.json);
    }

    let r = api
        .post("/api/v1/sessions", None, &json!({"robot": "kuka"}))
        .await?;
    assert_eq!(r.status, StatusCode::UNPROCESSABLE_ENTITY);
    assert_eq!(r.field(), "robot");
    assert!(
        r.json["error"]["message"]
            .as_str()
            .unwrap()
            .contains("panda"),
        "{}",
        r.json
    );
    let r = api
        .post(
            "/api/v1/sessions",
            None,
            &json!({"robot": "panda", "scenario": "contour"}),
        )
        .await?;
    assert_eq!(r.status, StatusCode::UNPROCESSABLE_ENTITY, "{}", r.json);
    assert_eq!(r.field(), "scenario");
    server.stop().await?;
    Ok(())
}

#[tokio::test]
async fn a_panda_session_comes_back_on_the_panda_after_a_restart() -> anyhow::Result<()> {
    let (config, _dir) = three_robots().await?;
    let server = TestServer::spawn_with(config.clone()).await?;
    let s = server
        .api()
        .create_session(&json!({"clock": "manual", "robot": "panda"}))
        .await?;
    let before = s.step(100).await?;
    server.stop().await?;
    let server = TestServer::spawn_with(config).await?;
    let after = server.api().get(&s.path("")).await?;
    assert_eq!(after.status, StatusCode::OK, "{}", after.json);
    assert_eq!(after.json["robot"], "panda");
    let (a, b) = (
        after.json["q"].as_array().unwrap(),
        before["q"].as_array().unwrap(),
    );
    assert_eq!(a.len(), 7);
    for (x, y) in a.iter().zip(b) {
        assert!((x.as_f64().unwrap() - y.as_f64().unwrap()).abs() < 1e-6);
    }
    server.stop().await?;
    Ok(())
}
