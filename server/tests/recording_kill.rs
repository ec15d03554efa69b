//! A server killed with SIGKILL while recording leaves an MCAP file that reads up to its last
//! complete chunk (issue 17, item 6; docs/recordings.md "Files"): the real binary, a realtime
//! session recorded at 100 Hz for ~2.5 s, `kill -9`, then the file is streamed by Foxglove's
//! Python `mcap` reader (`tests/mcap/read_mcap.py --truncated`, `VGUIDE_MCAP_PYTHON`), and a
//! restarted server lists the recording as `interrupted`.

mod procs;

use serde_json::{Value, json};
use std::time::Duration;

async fn post(http: &reqwest::Client, url: &str, token: Option<&str>, body: Value) -> Value {
    let mut rb = http
        .post(url)
        .header("content-type", "application/json")
        .body(body.to_string());
    if let Some(t) = token {
        rb = rb.bearer_auth(t);
    }
    let r = rb.send().await.unwrap();
    let status = r.status();
    let text = r.text().await.unwrap();
    assert!(status.is_success(), "{url}: {status} {text}");
    serde_json::from_str(&text).unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn kill_9_while_recording_leaves_a_readable_file() {
    let python = std::env::var_os("VGUIDE_MCAP_PYTHON").expect(
        "VGUIDE_MCAP_PYTHON is not set: run `cargo xtask test` (it installs the mcap reader \
         into target/venv-mcap)",
    );
    let dir = tempfile::tempdir().unwrap();
    let url = format!("sqlite://{}", dir.path().join("vguide.db").display());
    let rec_dir = dir.path().join("rec");
    let rec_arg = rec_dir.display().to_string();
    let args = ["--log", "warn", "--recordings-dir", rec_arg.as_str()];
    let (mut server, port) = procs::start(&url, &args);
    let base = format!("http://127.0.0.1:{port}");
    let http = reqwest::Client::new();
    let session = post(&http, &format!("{base}/api/v1/sessions"), None, json!({})).await;
    let (id, token) = (
        session["id"].as_str().unwrap(),
        session["operator_token"].as_str().unwrap(),
    );
    let rec = post(
        &http,
        &format!("{base}/api/v1/sessions/{id}/recordings"),
        Some(token),
        json!({ "rate_hz": 100 }),
    )
    .await;
    let rec_id = rec["id"].as_str().unwrap().to_string();
    tokio::time::sleep(Duration::from_millis(2500)).await;
    server.kill().unwrap(); // SIGKILL
    server.wait().unwrap();

    let file = rec_dir.join(format!("{rec_id}.mcap"));
    let out = std::process::Command::new(&python)
        .arg(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../tests/mcap/read_mcap.py"
        ))
        .arg("--truncated")
        .arg(&file)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let m: Value = serde_json::from_slice(&out.stdout).unwrap();
    let states = m["channels"]["/state"]["count"].as_u64().unwrap_or(0);
    eprintln!(
        "killed after 2.5 s: {} bytes on disk, {states} states readable, truncated {}, ({})",
        std::fs::metadata(&file).unwrap().len(),
        m["truncated"],
        m["error"]
    );
    assert_eq!(m["invalid"], json!([]));
    assert!(m["foxglove_checked"].as_u64().unwrap() >= states);
    // Chunks are closed every second: at least the first two seconds are readable.
    assert!(states >= 150, "{states} states readable: {m}");
    assert_eq!(m["channels"]["/tf"]["count"], states);
    assert_eq!(m["channels"]["/joint_states"]["count"], states);

    // Restarted on the same folder, the server lists it as interrupted.
    let (_server, port) = procs::start(&url, &args);
    let text = reqwest::get(format!("http://127.0.0.1:{port}/api/v1/recordings"))
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    let list: Value = serde_json::from_str(&text).unwrap();
    let entry = list
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["id"] == rec_id.as_str())
        .unwrap_or_else(|| panic!("not listed: {list}"));
    assert_eq!(entry["status"], "interrupted", "{entry}");
    assert_eq!(entry["size_bytes"], std::fs::metadata(&file).unwrap().len());
}
