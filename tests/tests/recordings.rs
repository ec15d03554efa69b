//! Session recordings as MCAP (issue 17, items 1, 2 and 6; docs/recordings.md), against the
//! real server: a scripted manual-clock session is recorded at 100 Hz, downloaded, and read
//! back by Foxglove's Python `mcap` library (`tests/mcap/read_mcap.py`, every message validated
//! against its channel's JSON Schema). Checked: the channels and schema names, message counts
//! equal to rate × duration, the recorded poses and joints bit-equal to the session's own REST
//! state at the same ticks, 10 ms between log times, the events (mode, guide version, start
//! and stop), the guide scene replaced when the guide gets a new version; the listing
//! survives a restart; errors (second start, stop without one, bad rate, delete) are named.

use anyhow::{Context, Result};
use reqwest::StatusCode;
use serde_json::{Value, json};
use vguide_shared::protocol::{SessionRecordingInfo, SessionRecordingStatus, SessionState};
use vguide_tests::TestServer;

fn mcap_python() -> Result<std::ffi::OsString> {
    std::env::var_os("VGUIDE_MCAP_PYTHON").context(
        "VGUIDE_MCAP_PYTHON is not set: run `cargo xtask test` (it installs the mcap reader into \
         target/venv-mcap), or point it at a python with `mcap` and `jsonschema`",
    )
}

/// Reads an MCAP file with the Python `mcap` library; returns its summary JSON.
fn read_mcap(bytes: &[u8]) -> Result<Value> {
    let dir = tempfile::tempdir()?;
    let file = dir.path().join("rec.mcap");
    std::fs::write(&file, bytes)?;
    let script = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("mcap/read_mcap.py");
    let out = std::process::Command::new(mcap_python()?)
        .arg(&script)
        .arg(&file)
        .output()?;
    anyhow::ensure!(
        out.status.success(),
        "read_mcap.py: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    Ok(serde_json::from_slice(&out.stdout)?)
}

fn line() -> Value {
    json!([
        { "position": [0.35, -0.15, 0.35], "orientation": [0.0, 1.0, 0.0, 0.0] },
        { "position": [0.40, 0.0, 0.40], "orientation": [0.0, 1.0, 0.0, 0.0] },
        { "position": [0.35, 0.15, 0.35], "orientation": [0.0, 1.0, 0.0, 0.0] }
    ])
}

/// Ticks to step so that the session ends on a multiple of 10 (a 100 Hz recording's tick).
fn ticks_to_round(tick: u64, at_least: u64) -> u64 {
    let end = (tick + at_least).div_ceil(10) * 10;
    end - tick
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_recorded_session_reads_back_with_the_mcap_library() -> Result<()> {
    mcap_python()?;
    let srv = TestServer::spawn().await?;
    let api = srv.api();
    let guide = api.create_guide("line", &line()).await?;
    let gid = guide["id"].as_i64().unwrap();
    let s = api.create_session(&json!({ "clock": "manual" })).await?;
    s.attach(gid, None).await?;
    let st = s.state().await?;
    let tool: [f64; 3] = serde_json::from_value(st["tool"]["position"].clone())?;

    // Errors first: a bad rate, a stop with nothing to stop, no token.
    let r = api
        .post(
            &s.path("/recordings"),
            Some(&s.token),
            &json!({ "rate_hz": 0 }),
        )
        .await?;
    assert_eq!(
        (r.status.as_u16(), r.field()),
        (422, "rate_hz"),
        "{}",
        r.json
    );
    let r = api
        .post(&s.path("/recordings/stop"), Some(&s.token), &json!({}))
        .await?;
    assert_eq!(
        (r.status.as_u16(), r.code()),
        (409, "not_recording"),
        "{}",
        r.json
    );
    let r = api.post(&s.path("/recordings"), None, &json!({})).await?;
    assert_eq!(r.status, 401, "{}", r.json);

    let r = api
        .post(
            &s.path("/recordings"),
            Some(&s.token),
            &json!({ "rate_hz": 100 }),
        )
        .await?;
    assert_eq!(r.status, 201, "{}", r.json);
    let started: SessionRecordingInfo = serde_json::from_value(r.json)?;
    assert_eq!(started.rate_hz, 100.0);
    let r = api
        .post(&s.path("/recordings"), Some(&s.token), &json!({}))
        .await?;
    assert_eq!(
        (r.status.as_u16(), r.code()),
        (409, "already_recording"),
        "{}",
        r.json
    );

    // The script: the hand pulls along the guide in `guided`, the guide gets a new version
    // halfway. REST states at ticks that are multiples of 10 are kept to compare.
    let mut rest: Vec<SessionState> = Vec::new();
    let first_tick = started.first_tick;
    s.mode("guided").await?;
    for k in 0..30 {
        let y = -0.1 + 0.2 * k as f64 / 29.0;
        s.hand([tool[0], y, tool[2]], None).await?;
        let tick = s.state().await?["tick"].as_u64().unwrap();
        let st = s.step(ticks_to_round(tick, 90)).await?;
        rest.push(serde_json::from_value(st)?);
        if k == 15 {
            let r = api
                .put(
                    &format!("/api/v1/guides/{gid}/key_points/1"),
                    None,
                    &json!({ "position": [0.42, 0.0, 0.38], "orientation": [0.0, 1.0, 0.0, 0.0] }),
                )
                .await?;
            assert_eq!(r.status, 201, "{}", r.json);
        }
    }
    let last_tick = rest.last().unwrap().tick;
    // A running recording is listed as such.
    let r = api.get("/api/v1/recordings").await?;
    let listed: Vec<SessionRecordingInfo> = serde_json::from_value(r.json)?;
    assert_eq!(listed.len(), 1);
    assert_eq!(listed[0].status, SessionRecordingStatus::Recording);
    let r = api.delete(&started.url, None).await?;
    assert_eq!(
        (r.status.as_u16(), r.code()),
        (409, "recording_in_progress"),
        "{}",
        r.json
    );

    let r = api
        .post(&s.path("/recordings/stop"), Some(&s.token), &json!({}))
        .await?;
    assert_eq!(r.status, 200, "{}", r.json);
    let done: SessionRecordingInfo = serde_json::from_value(r.json)?;
    // 100 Hz: one snapshot per tick that is a multiple of 10, from the first tick on.
    let expected = (last_tick / 10 - first_tick / 10) as u64;
    assert_eq!(done.messages, expected, "{done:?}");
    assert_eq!(done.dropped, 0);
    assert!((done.duration_s - (last_tick - first_tick) as f64 / 1000.0).abs() < 0.011);
    assert_eq!(done.guide_versions.len(), 2, "{:?}", done.guide_versions);
    assert!(done.size_bytes > 0);

    // Download: streamed, named, the size the listing says.
    let resp = reqwest::get(format!("{}{}", srv.base, done.url)).await?;
    assert_eq!(resp.status(), StatusCode::OK);
    assert_eq!(resp.headers()["content-type"], "application/x-mcap");
    let cd = resp.headers()["content-disposition"].to_str()?.to_string();
    assert!(
        cd.starts_with("attachment; filename=\"vguide-") && cd.ends_with(".mcap\""),
        "{cd}"
    );
    let bytes = resp.bytes().await?;
    assert_eq!(bytes.len() as u64, done.size_bytes);
    let m = read_mcap(&bytes)?;
    eprintln!(
        "recording: {} messages over {:.2} s, {} bytes, {} chunks ({}), {} schema violations",
        done.messages,
        done.duration_s,
        done.size_bytes,
        m["chunk_count"],
        m["compression"],
        m["invalid"].as_array().map_or(0, Vec::len)
    );
    assert_eq!(m["invalid"], json!([]), "schema violations");
    // /tf and /guide, parsed into Foxglove's own published definitions.
    assert_eq!(m["foxglove_checked"], expected + 2);
    assert_eq!(m["has_summary"], true);
    assert_eq!(m["compression"], json!(["zstd"]));
    for (topic, schema, count) in [
        ("/tf", "foxglove.FrameTransforms", Some(expected)),
        ("/state", "vguide.SessionState", Some(expected)),
        ("/joint_states", "sensor_msgs/JointState", Some(expected)),
        ("/guide", "foxglove.SceneUpdate", Some(2)),
        ("/events", "vguide.Event", None),
    ] {
        let c = &m["channels"][topic];
        assert_eq!(c["schema_name"], schema, "{topic}");
        assert_eq!(c["message_encoding"], "json", "{topic}");
        if let Some(n) = count {
            assert_eq!(c["count"], n, "{topic}");
        }
    }

    // The recorded states are the REST states at the same ticks, bit for bit.
    let states: Vec<&Value> = m["messages"]["/state"].as_array().unwrap().iter().collect();
    let tfs = m["messages"]["/tf"].as_array().unwrap();
    let joints = m["messages"]["/joint_states"].as_array().unwrap();
    for want in &rest {
        let k = states
            .iter()
            .position(|v| v["data"]["tick"] == want.tick)
            .with_context(|| format!("no recorded state at tick {}", want.tick))?;
        let got: SessionState = serde_json::from_value(states[k]["data"].clone())?;
        assert_eq!(got.tool, want.tool, "tool at tick {}", want.tick);
        assert_eq!(got.q, want.q, "q at tick {}", want.tick);
        assert_eq!(got.vm.map(|v| v.s), want.vm.map(|v| v.s));
        // The same tick's /tf `tool` frame and /joint_states.
        let tool_tf = tfs[k]["data"]["transforms"]
            .as_array()
            .unwrap()
            .iter()
            .find(|t| t["child_frame_id"] == "tool")
            .unwrap();
        let tr = &tool_tf["translation"];
        assert_eq!(
            [
                tr["x"].as_f64().unwrap(),
                tr["y"].as_f64().unwrap(),
                tr["z"].as_f64().unwrap()
            ],
            want.tool.position
        );
        let rot = &tool_tf["rotation"];
        assert_eq!(rot["w"].as_f64().unwrap(), want.tool.orientation[0]);
        let pos: Vec<f64> = serde_json::from_value(joints[k]["data"]["position"].clone())?;
        assert_eq!(pos, want.q);
    }
    // 10 ms of session time between snapshots.
    let times: Vec<u64> = states
        .iter()
        .map(|v| v["log_time"].as_u64().unwrap())
        .collect();
    assert!(
        times.windows(2).all(|w| w[1] - w[0] == 10_000_000),
        "log times not 10 ms apart"
    );
    // The guide's scene: version 1 at the start, version 2 after the edit.
    let scenes = m["messages"]["/guide"].as_array().unwrap();
    let version = |i: usize| -> Value {
        scenes[i]["data"]["entities"][0]["metadata"]
            .as_array()
            .unwrap()
            .iter()
            .find(|kv| kv["key"] == "version")
            .unwrap()["value"]
            .clone()
    };
    assert_eq!((version(0), version(1)), (json!("1"), json!("2")));
    // Events: start, the mode, the new version, stop.
    let kinds: Vec<String> = m["messages"]["/events"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["data"]["type"].as_str().unwrap_or("").to_string())
        .collect();
    for k in [
        "recording_started",
        "mode_changed",
        "guide_changed",
        "recording_stopped",
    ] {
        assert!(kinds.iter().any(|x| x == k), "no {k} event in {kinds:?}");
    }
    assert_eq!(kinds.first().map(String::as_str), Some("recording_started"));
    assert_eq!(kinds.last().map(String::as_str), Some("recording_stopped"));

    // The listing survives a restart of the server on the same folder.
    let config = srv.config.clone();
    let dir = srv.stop().await?;
    let srv = TestServer::spawn_with(config).await?;
    let r = srv.api().get("/api/v1/recordings").await?;
    let listed: Vec<SessionRecordingInfo> = serde_json::from_value(r.json)?;
    assert_eq!(listed, vec![done.clone()]);
    // Delete: gone from the list and the folder.
    let r = srv.api().delete(&done.url, None).await?;
    assert_eq!(r.status, 204, "{}", r.json);
    let r = srv.api().get(&done.url).await?;
    assert_eq!((r.status.as_u16(), r.code()), (404, "not_found"));
    let r = srv.api().get("/api/v1/recordings/..%2Fvguide.db").await?;
    assert_eq!(r.status, 404);
    srv.stop().await?;
    drop(dir);
    Ok(())
}
