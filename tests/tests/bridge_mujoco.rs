//! The guide's feel on two physics engines: vguide's Rapier arm (manual clock) and MuJoCo
//! driven over the external-plant bridge (lockstep, `tests/bridge/mujoco_plant.py`, the same
//! URDF with the server's armature, damping and friction). The same scenarios over REST on
//! both: lateral stiffness, orientation stiffness, free motion along the guide, the virtual
//! stop, the soft guide's escape. Prints the comparison table of docs/bridge.md.
//!
//! Needs MuJoCo: `VGUIDE_MUJOCO_PYTHON` (set by `cargo xtask test`, which installs mujoco into
//! `target/venv-mujoco`). Never skipped: without it the test fails and says so.

use serde_json::{Value, json};
use std::path::PathBuf;
use std::time::{Duration, Instant};
use vguide_tests::{SessionHandle, TestServer, arr};

fn workspace() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The plant under a session, and how time advances on it.
enum Plant {
    /// Manual clock: `POST …/step`.
    Rapier,
    /// MuJoCo in lockstep, stepping as fast as the bridge answers: wait for the ticks.
    Mujoco(tokio::process::Child),
}

struct Run {
    s: SessionHandle,
    plant: Plant,
}

impl Run {
    async fn start(srv: &TestServer, mujoco: bool) -> anyhow::Result<Self> {
        if !mujoco {
            let s = srv
                .api()
                .create_session(&json!({ "clock": "manual", "mode": "free" }))
                .await?;
            return Ok(Self {
                s,
                plant: Plant::Rapier,
            });
        }
        let python = std::env::var("VGUIDE_MUJOCO_PYTHON").map_err(|_| {
            anyhow::anyhow!(
                "VGUIDE_MUJOCO_PYTHON is not set: run `cargo xtask test` (it installs mujoco \
                 into target/venv-mujoco), or point it at a python with mujoco and numpy"
            )
        })?;
        let r = srv
            .api()
            .post(
                "/api/v1/sessions",
                None,
                &json!({ "plant": "external", "clock": "lockstep", "mode": "free" }),
            )
            .await?;
        anyhow::ensure!(r.status.as_u16() == 201, "{}", r.json);
        let child = tokio::process::Command::new(python)
            .arg(workspace().join("tests/bridge/mujoco_plant.py"))
            .args([
                "--endpoint",
                r.json["bridge"]["endpoint"].as_str().unwrap_or(""),
            ])
            .args(["--token", r.json["bridge"]["token"].as_str().unwrap_or("")])
            .args(["--server", &srv.base, "--robot", "ur5e"])
            .arg("--urdf")
            .arg(workspace().join("server/robots/ur5e.urdf"))
            .args(["--tip", "tool0", "--exit-after-idle-s", "3"])
            .kill_on_drop(true)
            .stdout(std::process::Stdio::piped())
            .spawn()?;
        let s = SessionHandle {
            api: srv.api(),
            id: r.json["id"].as_str().unwrap_or_default().into(),
            token: r.json["operator_token"].as_str().unwrap_or_default().into(),
        };
        let run = Self {
            s,
            plant: Plant::Mujoco(child),
        };
        // The plant connects and ticks.
        run.advance(100).await?;
        Ok(run)
    }

    fn name(&self) -> &'static str {
        match self.plant {
            Plant::Rapier => "rapier",
            Plant::Mujoco(_) => "mujoco",
        }
    }

    /// Lets at least `ticks` control periods pass; returns the state after them.
    async fn advance(&self, ticks: u64) -> anyhow::Result<Value> {
        match self.plant {
            Plant::Rapier => self.s.step(ticks).await,
            Plant::Mujoco(_) => {
                let t0 = self.s.state().await?["tick"].as_u64().unwrap_or(0);
                let started = Instant::now();
                loop {
                    let st = self.s.state().await?;
                    if st["tick"].as_u64().unwrap_or(0) >= t0 + ticks {
                        return Ok(st);
                    }
                    anyhow::ensure!(
                        started.elapsed() < Duration::from_secs(60),
                        "MuJoCo stopped ticking: {st}"
                    );
                    tokio::time::sleep(Duration::from_millis(5)).await;
                }
            }
        }
    }

    async fn finish(self) -> anyhow::Result<Option<Value>> {
        let Plant::Mujoco(child) = self.plant else {
            return Ok(None);
        };
        self.s
            .api
            .delete(&self.s.path(""), Some(&self.s.token))
            .await?;
        let out = tokio::time::timeout(Duration::from_secs(20), child.wait_with_output()).await??;
        let stdout = String::from_utf8_lossy(&out.stdout);
        Ok(serde_json::from_str(stdout.lines().last().unwrap_or("null")).ok())
    }
}

fn p(st: &Value) -> [f64; 3] {
    arr::<3>(&st["tool"]["position"])
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt()
}

/// What one plant measured.
#[derive(Debug, Default)]
struct Feel {
    lateral_n_per_m: f64,
    rotational_n_m_per_rad: f64,
    along_m: f64,
    along_lateral_m: f64,
    past_stop_m: f64,
    soft_held_m: f64,
    soft_escaped_m: f64,
    soft_escaped_force_n: f64,
}

/// The scenarios, in order, on one session.
async fn feel(srv: &TestServer, run: &Run) -> anyhow::Result<Feel> {
    let s = &run.s;
    let mut out = Feel::default();
    let home = run.advance(200).await?;
    let p0 = p(&home);
    let q0 = &home["tool"]["orientation"];
    // A straight guide along world y through the tool, the tool's orientation.
    let kps: Vec<Value> = (0..3)
        .map(|i| json!({ "position": [p0[0], p0[1] - 0.15 + 0.15 * i as f64, p0[2]], "orientation": q0 }))
        .collect();
    let g = srv
        .api()
        .create_guide(&format!("feel-{}", run.name()), &json!(kps))
        .await?;
    s.attach(g["id"].as_i64().unwrap_or(0), None).await?;
    s.mode("guided").await?;
    let rest = p(&run.advance(1000).await?);
    // Lateral stiffness: 20 N across the guide, 10 s to settle (MuJoCo's friction creeps).
    s.wrench([20.0, 0.0, 0.0, 0.0, 0.0, 0.0]).await?;
    let pushed = p(&run.advance(10_000).await?);
    out.lateral_n_per_m = 20.0 / (pushed[0] - rest[0]);
    // Orientation stiffness: 2 N·m about world x.
    s.release().await?;
    let st = run.advance(2000).await?;
    let q_rest = arr::<4>(&st["tool"]["orientation"]);
    s.wrench([0.0, 0.0, 0.0, 2.0, 0.0, 0.0]).await?;
    let st = run.advance(10_000).await?;
    let q1 = arr::<4>(&st["tool"]["orientation"]);
    // Rotation vector of q1·q_rest⁻¹, x component ([w, x, y, z]).
    let rel = vguide_shared::quat::mul(
        &vguide_shared::quat::from_wxyz(q1),
        &vguide_shared::quat::conj(&vguide_shared::quat::from_wxyz(q_rest)),
    );
    let angle_x = vguide_shared::quat::rotation_vector(&rel).x;
    out.rotational_n_m_per_rad = 2.0 / angle_x;
    // Free along the guide: a hand 5 cm along it and 1 cm to the side.
    s.release().await?;
    let start = p(&run.advance(2000).await?);
    s.hand([start[0] + 0.01, start[1] + 0.05, start[2]], None)
        .await?;
    let st = run.advance(4000).await?;
    out.along_m = p(&st)[1] - start[1];
    out.along_lateral_m = (p(&st)[0] - start[0]).abs();
    // The virtual stop: the hand 5 cm past the guide's end.
    let end_y = p0[1] + 0.15;
    s.hand([p0[0], end_y + 0.05, p0[2]], None).await?;
    let st = run.advance(5000).await?;
    out.past_stop_m = p(&st)[1] - end_y;
    // The soft guide: 15 N is held, a hand 15 cm away escapes.
    s.release().await?;
    s.mode("soft").await?;
    let rest = p(&run.advance(2000).await?);
    s.wrench([15.0, 0.0, 0.0, 0.0, 0.0, 0.0]).await?;
    out.soft_held_m = p(&run.advance(3000).await?)[0] - rest[0];
    s.hand([rest[0] + 0.15, rest[1], rest[2]], None).await?;
    let st = run.advance(3000).await?;
    out.soft_escaped_m = p(&st)[0] - rest[0];
    let f = arr::<3>(&st["force"]);
    out.soft_escaped_force_n = dist(f, [0.0; 3]);
    s.release().await?;
    Ok(out)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_guide_feels_the_same_on_rapier_and_on_mujoco_over_the_bridge() -> anyhow::Result<()> {
    let srv = TestServer::spawn().await?;
    let mut feels = Vec::new();
    for mujoco in [false, true] {
        let run = Run::start(&srv, mujoco).await?;
        let name = run.name();
        let f = feel(&srv, &run).await;
        let report = run.finish().await?;
        let f = f?;
        eprintln!("FEEL {name}: {f:?}; plant report {report:?}");
        feels.push(f);
    }
    let (r, m) = (&feels[0], &feels[1]);
    let gains = vguide_shared::protocol::Gains::default();
    let rows = [
        (
            "lateral stiffness, N/m",
            gains.stiffness[0],
            r.lateral_n_per_m,
            m.lateral_n_per_m,
        ),
        (
            "orientation stiffness, N·m/rad",
            gains.stiffness[3],
            r.rotational_n_m_per_rad,
            m.rotational_n_m_per_rad,
        ),
        (
            "free along the guide (hand 5 cm ahead), m",
            0.05,
            r.along_m,
            m.along_m,
        ),
        (
            "… lateral error meanwhile, m",
            0.0,
            r.along_lateral_m,
            m.along_lateral_m,
        ),
        (
            "past the virtual stop (hand 5 cm past), m",
            0.0,
            r.past_stop_m,
            m.past_stop_m,
        ),
        (
            "soft guide: 15 N held at, m",
            0.0,
            r.soft_held_m,
            m.soft_held_m,
        ),
        (
            "soft guide: hand 15 cm away escapes to, m",
            0.15,
            r.soft_escaped_m,
            m.soft_escaped_m,
        ),
    ];
    eprintln!("FEEL | scenario | target | Rapier | MuJoCo | MuJoCo vs Rapier |");
    eprintln!("FEEL |---|---|---|---|---|");
    for (what, target, a, b) in rows {
        eprintln!(
            "FEEL | {what} | {target:.4} | {a:.4} | {b:.4} | {:+.1} % |",
            100.0 * (b - a) / a
        );
    }
    for (name, f) in [("rapier", r), ("mujoco", m)] {
        let k = gains.stiffness[0];
        assert!(
            (f.lateral_n_per_m - k).abs() <= 0.1 * k,
            "{name}: lateral stiffness {} N/m, want {k} ± 10 %",
            f.lateral_n_per_m
        );
        // docs/bridge.md "Rapier and MuJoCo": MuJoCo's dry friction is a soft constraint
        // that lets a joint at rest creep towards equilibrium (seconds), Rapier's holds it;
        // the wrist's friction against a 2 N·m twist shows it most.
        let kr = gains.stiffness[3];
        let tol = if name == "mujoco" { 0.25 } else { 0.1 };
        assert!(
            (f.rotational_n_m_per_rad - kr).abs() <= tol * kr,
            "{name}: orientation stiffness {} N·m/rad, want {kr} ± {:.0} %",
            f.rotational_n_m_per_rad,
            tol * 100.0
        );
        assert!(
            f.along_m > 0.03,
            "{name}: moved {} m along the guide",
            f.along_m
        );
        assert!(
            f.along_lateral_m < 1e-3,
            "{name}: {} m off the guide",
            f.along_lateral_m
        );
        assert!(
            f.past_stop_m < 0.01,
            "{name}: {} m past the stop",
            f.past_stop_m
        );
        assert!(
            f.soft_held_m < 0.01,
            "{name}: 15 N pushed it {} m",
            f.soft_held_m
        );
        assert!(
            f.soft_escaped_m > 0.01 && f.soft_escaped_force_n < 1e-6,
            "{name}: escaped to {} m with {} N",
            f.soft_escaped_m,
            f.soft_escaped_force_n
        );
    }
    for (what, a, b) in [
        ("lateral stiffness", r.lateral_n_per_m, m.lateral_n_per_m),
        ("motion along the guide", r.along_m, m.along_m),
    ] {
        assert!(
            (b - a).abs() <= 0.1 * a.abs(),
            "{what}: MuJoCo {b} vs Rapier {a}, more than 10 % apart"
        );
    }
    srv.stop().await?;
    Ok(())
}
