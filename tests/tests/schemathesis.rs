//! The OpenAPI document as served is the contract (issue 12, finding 4): schemathesis, which
//! nobody here wrote, generates requests from `GET /api/v1/openapi.json` — valid ones and
//! ones that break the schema — sends them to a real server and checks every answer against
//! the document: no 5xx, only documented status codes, bodies and content types as declared,
//! schema-breaking requests refused with a 4xx, schema-valid ones not refused with a 400.
//! Configuration and the reasons for what it leaves out: `tests/schemathesis.toml`,
//! docs/architecture.md §13.
//!
//! `VGUIDE_SCHEMATHESIS` is the CLI (`cargo xtask test` installs it into
//! `target/venv-schemathesis`); `VGUIDE_SCHEMATHESIS_MAX_EXAMPLES` the cases per operation
//! (default 25; `cargo xtask schemathesis --max-examples N` runs the long run).

use anyhow::{Context, Result, bail};
use serde_json::json;
use std::path::PathBuf;
use std::process::Stdio;
use vguide_tests::TestServer;

fn schemathesis() -> Result<PathBuf> {
    std::env::var_os("VGUIDE_SCHEMATHESIS")
        .map(PathBuf::from)
        .context(
            "VGUIDE_SCHEMATHESIS is not set: run `cargo xtask test` (it installs schemathesis \
             into target/venv-schemathesis), or point it at a schemathesis executable",
        )
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_served_openapi_document_holds() -> Result<()> {
    let cli = schemathesis()?;
    let max_examples: u32 = std::env::var("VGUIDE_SCHEMATHESIS_MAX_EXAMPLES")
        .ok()
        .map(|v| v.parse())
        .transpose()
        .context("VGUIDE_SCHEMATHESIS_MAX_EXAMPLES must be a number")?
        .unwrap_or(25);
    let srv = TestServer::spawn().await?;
    let api = srv.api();
    // Something behind the id-taking routes: guides 1 and 2.
    for name in ["line", "arc"] {
        api.create_guide(
            name,
            &json!([
                { "position": [0.4, 0.0, 0.4], "orientation": [0.0, 1.0, 0.0, 0.0] },
                { "position": [0.5, 0.1, 0.4], "orientation": [0.0, 1.0, 0.0, 0.0] },
                { "position": [0.6, 0.0, 0.4], "orientation": [0.0, 1.0, 0.0, 0.0] }
            ]),
        )
        .await?;
    }
    // The session the session routes run on (`tests/schemathesis.toml`).
    let session = api.create_session(&json!({ "clock": "manual" })).await?;
    let config = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("schemathesis.toml");
    let report = tempfile::tempdir()?;
    let out = tokio::process::Command::new(&cli)
        .arg("--config-file")
        .arg(&config)
        .args(["run", &format!("{}/api/v1/openapi.json", srv.base)])
        .args(["--max-examples", &max_examples.to_string()])
        // One worker: with two, CPython 3.11's parser failed inside hypothesis on a worker
        // thread ("AST constructor recursion depth mismatch"), a runtime error of the tool.
        .args(["--seed", "12", "--no-color", "--workers", "1"])
        .arg("--report-dir")
        .arg(report.path())
        .current_dir(report.path())
        .env("VGUIDE_ST_SESSION", &session.id)
        .env("VGUIDE_ST_TOKEN", &session.token)
        .stdin(Stdio::null())
        .kill_on_drop(true)
        .output()
        .await
        .with_context(|| format!("could not run {}", cli.display()))?;
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    // The summary: operations, test cases, failures.
    let summary: Vec<&str> = stdout
        .lines()
        .skip_while(|l| !l.contains("SUMMARY"))
        .collect();
    eprintln!("{}", summary.join("\n"));
    if !out.status.success() {
        bail!(
            "schemathesis found the document and the server disagree ({}):\n{stdout}\n{stderr}",
            out.status
        );
    }
    // "Test cases:" then "  2225 generated, 2225 passed, 16 skipped".
    let cases: u64 = stdout
        .lines()
        .skip_while(|l| l.trim() != "Test cases:")
        .nth(1)
        .and_then(|l| l.split_whitespace().next()?.parse().ok())
        .context("schemathesis printed no test case count")?;
    // 39 operations: most get the whole budget, the ones with few possible inputs less.
    assert!(
        cases >= 20 * u64::from(max_examples),
        "schemathesis generated only {cases} test cases"
    );
    // The server is still up and answering.
    assert_eq!(api.get("/healthz").await?.status, reqwest::StatusCode::OK);
    srv.stop().await?;
    Ok(())
}
