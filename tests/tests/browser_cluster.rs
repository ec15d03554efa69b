//! Two servers on one Postgres, a person's browser on the second (docs/cluster.md): the page
//! served by B watches a session that A runs — the viewer asks B where the session is
//! (`GET …/info` → A's `ws_url`) and opens A's WebSocket, cross-origin — and when A stops, the
//! session comes back on B and the same page, without a reload, reconnects to it there.
//! Screenshots: `target/browser-cluster-{on-a,on-b}.png`.

use serde_json::{Value, json};
use std::path::PathBuf;
use std::time::Duration;
use vguide_tests::cdp::Browser;
use vguide_tests::{Backend, TestServer, fresh_database};

fn workspace() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

async fn server(url: &str, id: &str, dir: &tempfile::TempDir) -> anyhow::Result<TestServer> {
    let dist = workspace().join("web/dist");
    assert!(
        dist.join("index.html").is_file(),
        "the viewer bundle is missing in {}: run `cargo xtask build-web`",
        dist.display()
    );
    let mut cfg = vguide_server::config::Config::for_tests(dir.path().join(format!("{id}.db")));
    cfg.database_url = Some(url.to_string());
    cfg.instance_id = Some(id.to_string());
    cfg.web_dir = dist;
    TestServer::spawn_with(cfg).await
}

async fn live_instances(srv: &TestServer) -> anyhow::Result<usize> {
    let r = srv.api().get("/api/v1/instances").await?;
    Ok(r.json.as_array().map_or(0, Vec::len))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_page_on_b_follows_its_session_from_a_to_b() -> anyhow::Result<()> {
    let db = fresh_database(Backend::Postgres).await?;
    let dir = tempfile::tempdir()?;
    let a = server(&db.url, "a", &dir).await?;
    let b = server(&db.url, "b", &dir).await?;
    for _ in 0..100 {
        if live_instances(&a).await? == 2 && live_instances(&b).await? == 2 {
            break;
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    assert_eq!(live_instances(&b).await?, 2, "B does not see A");
    let s = b
        .api()
        .create_session(&json!({ "clock": "realtime", "mode": "free", "instance": "a" }))
        .await?;
    let info = b
        .api()
        .get(&format!("/api/v1/sessions/{}/info", s.id))
        .await?;
    assert_eq!(info.json["instance"], "a", "{}", info.json);

    let browser = Browser::launch().await?;
    let url = format!("{}/?session={}&token={}", b.base, s.id, s.token);
    let page = browser.page(&url, 1000, 640).await?;
    page.wait_for(
        "window.vguideStatus && vguideStatus.connected && vguideStatus.frames > 10 && vguideStatus.controls_enabled",
        Duration::from_secs(90),
    )
    .await?;
    // Its frames come from A: B refuses the session's WebSocket (421).
    let viewers_on_a = a.api().get("/metrics").await?;
    let text = viewers_on_a.json.as_str().unwrap_or_default().to_string();
    assert!(
        text.lines()
            .any(|l| l.starts_with("vguide_ws_clients") && !l.ends_with(" 0")),
        "A has no WebSocket viewer:\n{text}"
    );
    std::fs::write(
        workspace().join("target/browser-cluster-on-a.png"),
        page.screenshot().await?,
    )?;
    let frames: f64 = page
        .eval("vguideStatus.frames")
        .await?
        .as_f64()
        .unwrap_or(0.0);

    // A stops (its leases end at once); B takes the session over, and the page follows.
    a.stop().await?;
    page.wait_for("vguideStatus.connected === false", Duration::from_secs(10))
        .await?;
    page.wait_for(
        &format!(
            "vguideStatus.connected && vguideStatus.frames > {} && vguideStatus.controls_enabled",
            frames + 10.0
        ),
        Duration::from_secs(30),
    )
    .await?;
    let info = b
        .api()
        .get(&format!("/api/v1/sessions/{}/info", s.id))
        .await?;
    assert_eq!(info.json["instance"], "b", "{}", info.json);
    let st: Value = page.eval("vguideStatus").await?;
    assert_eq!(st["session"], s.id.as_str(), "{st}");
    std::fs::write(
        workspace().join("target/browser-cluster-on-b.png"),
        page.screenshot().await?,
    )?;
    // The person still drives it from the same page: a click on the `soft` tab.
    page.click_control("mode:soft").await?;
    let mut mode = Value::Null;
    for _ in 0..50 {
        mode = b.api().get(&s.path("")).await?.json["mode"].clone();
        if mode == "soft" {
            break;
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    assert_eq!(
        mode, "soft",
        "the click on `soft` did not reach the session on B"
    );
    let errors: Vec<String> = page
        .console()
        .lines()
        .filter(|l| l.contains("exception"))
        .map(String::from)
        .collect();
    assert!(errors.is_empty(), "page exceptions: {errors:?}");
    Ok(())
}
