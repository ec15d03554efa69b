//! The guide's feel on two physics engines: vguide's Rapier arm (manual clock) and MuJoCo
//! driven over the external-plant bridge (lockstep, `tests/bridge/mujoco_plant.py`, the same
//! URDF with the server's armature, damping and friction). The same scenarios over REST on
//! both: lateral stiffness, orientation stiffness, free motion along the guide, the virtual
//! stop, the soft guide's escape. Prints the comparison table of docs/bridge.md.
//!
//! MuJoCo is stepped on request, tick by tick as the manual clock is, so both runs are
//! deterministic. Needs MuJoCo: `VGUIDE_MUJOCO_PYTHON` (set by `cargo xtask test`, which
//! installs mujoco into `target/venv-mujoco`). Never skipped: without it the test fails and
//! says so.

use serde_json::{Value, json};
use std::path::PathBuf;
use vguide_tests::mujoco::{MujocoPlant, Pace};
use vguide_tests::{SessionHandle, Stepper, TestServer, arr};

fn workspace() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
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
    hot_swap_step_n: f64,
}

/// The scenarios, in order, on session `s`, whose time `run` advances.
async fn feel(
    srv: &TestServer,
    s: &SessionHandle,
    run: &impl Stepper,
    name: &str,
) -> anyhow::Result<Feel> {
    let mut out = Feel::default();
    let home = run.step(200).await?;
    let p0 = p(&home);
    let q0 = &home["tool"]["orientation"];
    // A straight guide along world y through the tool, the tool's orientation.
    let kps: Vec<Value> = (0..3)
        .map(|i| json!({ "position": [p0[0], p0[1] - 0.15 + 0.15 * i as f64, p0[2]], "orientation": q0 }))
        .collect();
    let g = srv
        .api()
        .create_guide(&format!("feel-{name}"), &json!(kps))
        .await?;
    s.attach(g["id"].as_i64().unwrap_or(0), None).await?;
    s.mode("guided").await?;
    let rest = p(&run.step(1000).await?);
    // Lateral stiffness: 20 N across the guide, 10 s to settle (MuJoCo's friction creeps).
    s.wrench([20.0, 0.0, 0.0, 0.0, 0.0, 0.0]).await?;
    let pushed = p(&run.step(10_000).await?);
    out.lateral_n_per_m = 20.0 / (pushed[0] - rest[0]);
    // Orientation stiffness: 2 N·m about world x.
    s.release().await?;
    let st = run.step(2000).await?;
    let q_rest = arr::<4>(&st["tool"]["orientation"]);
    s.wrench([0.0, 0.0, 0.0, 2.0, 0.0, 0.0]).await?;
    let st = run.step(10_000).await?;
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
    let start = p(&run.step(2000).await?);
    s.hand([start[0] + 0.01, start[1] + 0.05, start[2]], None)
        .await?;
    let st = run.step(4000).await?;
    out.along_m = p(&st)[1] - start[1];
    out.along_lateral_m = (p(&st)[0] - start[0]).abs();
    // The virtual stop: the hand 5 cm past the guide's end.
    let end_y = p0[1] + 0.15;
    s.hand([p0[0], end_y + 0.05, p0[2]], None).await?;
    let st = run.step(5000).await?;
    out.past_stop_m = p(&st)[1] - end_y;
    // The soft guide: 15 N is held, a hand 15 cm away escapes.
    s.release().await?;
    s.mode("soft").await?;
    let rest = p(&run.step(2000).await?);
    s.wrench([15.0, 0.0, 0.0, 0.0, 0.0, 0.0]).await?;
    out.soft_held_m = p(&run.step(3000).await?)[0] - rest[0];
    s.hand([rest[0] + 0.15, rest[1], rest[2]], None).await?;
    let st = run.step(3000).await?;
    out.soft_escaped_m = p(&st)[0] - rest[0];
    let f = arr::<3>(&st["force"]);
    out.soft_escaped_force_n = dist(f, [0.0; 3]);
    s.release().await?;
    // A hot swap while the hand leads the tool along the guide at 0.1 m/s: to a refined
    // guide on the same line (7 key points, chord parameterization).
    // Mid-guide, clear of the virtual stops: the hand 5 cm before the middle, then walking.
    s.mode("guided").await?;
    let start = [p0[0], p0[1] - 0.05, p0[2]];
    s.hand(start, None).await?;
    run.step(3000).await?;
    let kps: Vec<Value> = (0..7)
        .map(|i| json!({ "position": [p0[0], p0[1] - 0.15 + 0.05 * i as f64, p0[2]], "orientation": q0 }))
        .collect();
    let refined = srv
        .api()
        .post(
            "/api/v1/guides",
            None,
            &json!({ "name": format!("feel-{name}-refined"), "key_points": kps, "parameterization": "chord" }),
        )
        .await?;
    anyhow::ensure!(refined.status.as_u16() == 201, "{}", refined.json);
    let mut forces = Vec::new();
    for k in 0..220 {
        let y = start[1] + 0.1 * (5 * k) as f64 * 1e-3;
        s.hand([start[0], y, start[2]], None).await?;
        if k == 200 {
            s.attach(refined.json["id"].as_i64().unwrap_or(0), None)
                .await?;
        }
        if (195..215).contains(&k) {
            for _ in 0..5 {
                forces.push(arr::<3>(&run.step(1).await?["force"]));
            }
        } else {
            run.step(5).await?;
        }
    }
    out.hot_swap_step_n = forces
        .windows(2)
        .map(|w| dist(w[0], w[1]))
        .fold(0.0, f64::max);
    s.release().await?;
    Ok(out)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_guide_feels_the_same_on_rapier_and_on_mujoco_over_the_bridge() -> anyhow::Result<()> {
    let srv = TestServer::spawn().await?;
    let rapier = srv
        .api()
        .create_session(&json!({ "clock": "manual", "mode": "free" }))
        .await?;
    let r = feel(&srv, &rapier, &rapier, "rapier").await?;
    eprintln!("FEEL rapier: {r:?}");
    let urdf = workspace().join("server/robots/ur5e.urdf");
    let mujoco = MujocoPlant::start(
        &srv,
        json!({ "mode": "free" }),
        "ur5e",
        &urdf,
        "tool0",
        Pace::OnRequest,
    )
    .await?;
    let m = feel(&srv, &mujoco.session, &mujoco, "mujoco").await;
    let bridge = mujoco.session.state().await?["bridge"].clone();
    let report = mujoco.finish().await?;
    let m = m?;
    eprintln!("FEEL mujoco: {m:?}; plant {report}; bridge {bridge}");
    let feels = [r, m];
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
        (
            "hot swap while moving: largest force step per tick, N",
            0.0,
            r.hot_swap_step_n,
            m.hot_swap_step_n,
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
        let kr = gains.stiffness[3];
        assert!(
            (f.rotational_n_m_per_rad - kr).abs() <= 0.1 * kr,
            "{name}: orientation stiffness {} N·m/rad, want {kr} ± 10 %",
            f.rotational_n_m_per_rad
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
        assert!(
            f.hot_swap_step_n <= 2.0,
            "{name}: a {} N force step at the hot swap",
            f.hot_swap_step_n
        );
    }
    for (what, a, b) in [
        ("lateral stiffness", r.lateral_n_per_m, m.lateral_n_per_m),
        (
            "orientation stiffness",
            r.rotational_n_m_per_rad,
            m.rotational_n_m_per_rad,
        ),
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
