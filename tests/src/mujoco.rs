//! MuJoCo as a session's external plant for the tests: `tests/bridge/mujoco_plant.py`, either
//! in lockstep stepped on request (`--steps-from-stdin`), so a test advances a MuJoCo session
//! exactly as it steps a manual-clock Rapier one ([`Stepper`]), or at 1 kHz wall-clock
//! deadlines on a realtime session (what a person in the browser drives).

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

/// How the plant's time runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Pace {
    /// Lockstep session, N steps per [`Stepper::step`] call.
    OnRequest,
    /// Realtime session, the plant at 1 kHz deadlines; `step` waits for the ticks.
    Realtime,
}

struct Pipes {
    child: Child,
    stdin: Option<ChildStdin>,
    stdout: Lines<BufReader<ChildStdout>>,
}

/// A lockstep external session with MuJoCo as its plant.
pub struct MujocoPlant {
    pub session: SessionHandle,
    pace: Pace,
    pipes: Mutex<Pipes>,
}

impl MujocoPlant {
    /// Creates `POST /api/v1/sessions` with `body` plus `plant: external` and the clock of
    /// `pace`, and starts MuJoCo on `urdf` (the file the server loaded for `robot`, tip `tip`).
    pub async fn start(
        srv: &TestServer,
        mut body: Value,
        robot: &str,
        urdf: &Path,
        tip: &str,
        pace: Pace,
    ) -> Result<Self> {
        body["plant"] = "external".into();
        body["clock"] = match pace {
            Pace::OnRequest => "lockstep",
            Pace::Realtime => "realtime",
        }
        .into();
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
            .args(match pace {
                Pace::OnRequest => &["--steps-from-stdin", "--clock", "lockstep"][..],
                Pace::Realtime => &["--exit-after-idle-s", "10", "--clock", "realtime"][..],
            })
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
            pace,
            pipes: Mutex::new(Pipes {
                child,
                stdin,
                stdout,
            }),
        })
    }

    /// Ends the plant (EOF on its stdin; SIGTERM at 1 kHz); returns its final report line.
    pub async fn finish(self) -> Result<Value> {
        let mut p = self.pipes.into_inner();
        p.stdin.take();
        if let (Pace::Realtime, Some(pid)) = (self.pace, p.child.id()) {
            tokio::process::Command::new("kill")
                .args(["-TERM", &pid.to_string()])
                .status()
                .await?;
        }
        let mut last = Value::Null;
        while let Some(line) = p.stdout.next_line().await? {
            last = serde_json::from_str(&line).unwrap_or(Value::Null);
        }
        p.child.wait().await?;
        Ok(last)
    }
}

impl Stepper for MujocoPlant {
    /// Runs `ticks` lockstep steps of MuJoCo (each one tick of the session), or waits for
    /// `ticks` realtime ticks; the state after.
    async fn step(&self, ticks: u64) -> Result<Value> {
        if self.pace == Pace::Realtime {
            let t0 = self.session.state().await?["tick"].as_u64().unwrap_or(0);
            let started = std::time::Instant::now();
            loop {
                let st = self.session.state().await?;
                if st["tick"].as_u64().unwrap_or(0) >= t0 + ticks {
                    return Ok(st);
                }
                if started.elapsed() > std::time::Duration::from_secs(60) {
                    bail!("the realtime session stopped ticking: {st}");
                }
                tokio::time::sleep(std::time::Duration::from_millis(10)).await;
            }
        }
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
