//! MuJoCo as a session's external plant for the tests: `tests/bridge/mujoco_plant.py` in
//! lockstep, stepped on request (`--steps-from-stdin`), so a test advances a MuJoCo session
//! exactly as it steps a manual-clock Rapier one ([`Stepper`]).

use crate::{SessionHandle, Stepper, TestServer};
use anyhow::{Context, Result, bail};
use serde_json::Value;
use std::path::{Path, PathBuf};
use tokio::io::{AsyncBufReadExt, AsyncWriteExt, BufReader, Lines};
use tokio::process::{Child, ChildStdin, ChildStdout};
use tokio::sync::Mutex;

/// The interpreter with mujoco and numpy: `VGUIDE_MUJOCO_PYTHON`, which `cargo xtask test`
/// sets (it installs them into `target/venv-mujoco`). Never skipped: a clear error instead.
pub fn mujoco_python() -> Result<PathBuf> {
    std::env::var_os("VGUIDE_MUJOCO_PYTHON")
        .map(PathBuf::from)
        .context(
            "VGUIDE_MUJOCO_PYTHON is not set: run `cargo xtask test` (it installs mujoco into \
             target/venv-mujoco), or point it at a python with mujoco and numpy",
        )
}

fn workspace() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

struct Pipes {
    child: Child,
    stdin: Option<ChildStdin>,
    stdout: Lines<BufReader<ChildStdout>>,
}

/// A lockstep external session with MuJoCo as its plant.
pub struct MujocoPlant {
    pub session: SessionHandle,
    pipes: Mutex<Pipes>,
}

impl MujocoPlant {
    /// Creates `POST /api/v1/sessions` with `body` plus `plant: external, clock: lockstep`,
    /// and starts MuJoCo on `urdf` (the file the server loaded for `robot`, tip `tip`).
    pub async fn start(
        srv: &TestServer,
        mut body: Value,
        robot: &str,
        urdf: &Path,
        tip: &str,
    ) -> Result<Self> {
        body["plant"] = "external".into();
        body["clock"] = "lockstep".into();
        body["robot"] = robot.into();
        let r = srv.api().post("/api/v1/sessions", None, &body).await?;
        if r.status.as_u16() != 201 {
            bail!("create session: {} {}", r.status, r.json);
        }
        let bridge = &r.json["bridge"];
        let mut child = tokio::process::Command::new(mujoco_python()?)
            .arg(workspace().join("tests/bridge/mujoco_plant.py"))
            .args(["--endpoint", bridge["endpoint"].as_str().unwrap_or("")])
            .args(["--token", bridge["token"].as_str().unwrap_or("")])
            .args(["--server", &srv.base, "--robot", robot, "--tip", tip])
            .arg("--urdf")
            .arg(urdf)
            .arg("--steps-from-stdin")
            .kill_on_drop(true)
            .stdin(std::process::Stdio::piped())
            .stdout(std::process::Stdio::piped())
            .spawn()
            .context("starting tests/bridge/mujoco_plant.py")?;
        let stdin = child.stdin.take();
        let stdout = BufReader::new(child.stdout.take().context("plant stdout")?).lines();
        Ok(Self {
            session: SessionHandle {
                api: srv.api(),
                id: r.json["id"].as_str().unwrap_or_default().into(),
                token: r.json["operator_token"].as_str().unwrap_or_default().into(),
            },
            pipes: Mutex::new(Pipes {
                child,
                stdin,
                stdout,
            }),
        })
    }

    /// Ends the plant (EOF on its stdin); returns its final report line.
    pub async fn finish(self) -> Result<Value> {
        let mut p = self.pipes.into_inner();
        p.stdin.take();
        let mut last = Value::Null;
        while let Some(line) = p.stdout.next_line().await? {
            last = serde_json::from_str(&line).unwrap_or(Value::Null);
        }
        p.child.wait().await?;
        Ok(last)
    }
}

impl Stepper for MujocoPlant {
    /// Runs `ticks` lockstep steps of MuJoCo (each one tick of the session); the state after.
    async fn step(&self, ticks: u64) -> Result<Value> {
        {
            let mut p = self.pipes.lock().await;
            let stdin = p.stdin.as_mut().context("the plant has finished")?;
            stdin.write_all(format!("{ticks}\n").as_bytes()).await?;
            stdin.flush().await?;
            let line = p
                .stdout
                .next_line()
                .await?
                .context("the MuJoCo plant ended")?;
            let done: Value = serde_json::from_str(&line)
                .with_context(|| format!("the plant answered {line:?}"))?;
            if done["steps"].as_u64() != Some(ticks) {
                bail!("the plant ran {done} for {ticks} steps");
            }
        }
        self.session.state().await
    }
}
