//! The whole teaching workflow through the API with a scripted operator hand (manual clock):
//! phase 1 (key points in `free`), phase 2 (orientations in `guided_translation`), a local
//! refinement in `soft` with continuous sampling, ending with a 6D guide on the demonstrated
//! path. Also the same buttons over the WebSocket. Each test once on SQLite and once on
//! Postgres; the API workflow also with MuJoCo as the arm over the external-plant bridge.

use nalgebra::{UnitQuaternion, Vector3};
use serde_json::{Value, json};
use std::time::Duration;
use vguide_tests::mujoco::{MujocoPlant, Pace};
use vguide_tests::{
    Backend, SessionHandle, Stepper, TestServer, arr, backend_tests, distance_to_polyline,
};

/// The demonstrated path: a curve in the plane z = 0.30 in front of the arm.
fn path(u: f64) -> Vector3<f64> {
    Vector3::new(
        0.45 + 0.08 * (std::f64::consts::PI * u).sin(),
        0.05 + 0.25 * u,
        0.30,
    )
}

/// Tool orientation taught in phase 2: pointing down, tilted about world x by 0.3·u rad.
fn taught(u: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_scaled_axis(Vector3::new(0.3 * u, 0.0, 0.0))
        * UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.0)
}

fn wxyz(q: &UnitQuaternion<f64>) -> [f64; 4] {
    [q.w, q.i, q.j, q.k]
}

fn quat(v: &Value) -> UnitQuaternion<f64> {
    let a = arr::<4>(v);
    UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(a[0], a[1], a[2], a[3]))
}

/// Moves the hand from `a` to `b` in `secs` (updating every 20 ms), then holds `settle` s.
async fn drive(
    s: &SessionHandle,
    plant: &impl Stepper,
    a: Vector3<f64>,
    b: Vector3<f64>,
    q: Option<(UnitQuaternion<f64>, UnitQuaternion<f64>)>,
    secs: f64,
    settle: f64,
) -> anyhow::Result<Value> {
    let n = (secs / 0.02).ceil().max(1.0) as usize;
    for k in 1..=n {
        let u = k as f64 / n as f64;
        let p = a + (b - a) * u;
        let o = q.map(|(qa, qb)| wxyz(&qa.slerp(&qb, u)));
        s.hand(p.into(), o).await?;
        plant.step(20).await?;
    }
    plant.step((settle * 1000.0) as u64).await
}

fn tool_p(st: &Value) -> Vector3<f64> {
    Vector3::from(arr::<3>(&st["tool"]["position"]))
}

backend_tests!(
    phase_1_phase_2_refinement_through_the_api,
    teaching_over_the_websocket,
);

async fn phase_1_phase_2_refinement_through_the_api(backend: Backend) -> anyhow::Result<()> {
    let srv = TestServer::spawn_with_backend(backend).await?;
    let api = srv.api();
    let s = api.create_session(&json!({ "clock": "manual" })).await?;
    whole_workflow(&api, &s, &s).await
}

/// The same workflow with MuJoCo as the arm, over the external-plant bridge (docs/bridge.md),
/// stepped tick by tick as the manual clock is.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn phase_1_phase_2_refinement_on_mujoco_over_the_bridge() -> anyhow::Result<()> {
    let srv = TestServer::spawn().await?;
    let urdf = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../server/robots/ur5e.urdf");
    let m = MujocoPlant::start(&srv, json!({}), "ur5e", &urdf, "tool0", Pace::OnRequest).await?;
    whole_workflow(&srv.api(), &m.session, &m).await?;
    let st = m.session.state().await?;
    assert_eq!(st["plant"], "external");
    assert_eq!(st["bridge"]["lost"], 0);
    eprintln!(
        "TEACHING on MuJoCo: plant {}, bridge {}",
        m.finish().await?,
        st["bridge"]
    );
    Ok(())
}

/// Phase 1 → phase 2 → refinement on session `s`, whose time `plant` advances.
async fn whole_workflow(
    api: &vguide_tests::Api,
    s: &SessionHandle,
    plant: &impl Stepper,
) -> anyhow::Result<()> {
    let start = tool_p(&s.state().await?);

    // Phase 1: free mode, a key point at 8 places along the path.
    let us: Vec<f64> = (0..8).map(|k| k as f64 / 7.0).collect();
    let mut hand = start;
    for &u in &us {
        let st = drive(s, plant, hand, path(u), None, 0.6, 1.2).await?;
        hand = path(u);
        let err = (tool_p(&st) - hand).norm();
        assert!(err < 0.004, "tool {err} m from the hand at u = {u}");
        s.record(None).await?;
    }
    let v1 = s.finish(Some(&json!({ "name": "taught path" }))).await?;
    assert_eq!(v1["version"], 1);
    assert_eq!(
        v1["change"],
        json!({ "kind": "created", "source": "recording" })
    );
    assert_eq!(v1["key_points"].as_array().unwrap().len(), 8);
    let t1 = v1["programming_time_s"].as_f64().unwrap();
    assert!(t1 > 10.0 && t1 < 20.0, "programming time {t1} s");
    let id = v1["id"].as_i64().unwrap();
    let demo: Vec<[f64; 3]> = (0..=200).map(|k| path(k as f64 / 200.0).into()).collect();
    for kp in v1["key_points"].as_array().unwrap() {
        let d = distance_to_polyline(arr::<3>(&kp["position"]), &demo);
        assert!(
            d < 0.004,
            "phase-1 key point {d} m off the demonstrated path"
        );
    }
    // The next tick follows it (a lockstep plant's session ticks on its next state).
    let st = plant.step(1).await?;
    assert_eq!(st["guide"], json!({ "id": id, "version": 1 }));

    // Phase 2: guided_translation, teach the orientation at every key point.
    s.mode("guided_translation").await?;
    // The hand takes the tool as it is (its orientation drifted freely in phase 1), then
    // turns it.
    let mut qprev = quat(&s.state().await?["tool"]["orientation"]);
    for &u in us.iter().rev() {
        let q = taught(u);
        let st = drive(s, plant, hand, path(u), Some((qprev, q)), 0.6, 1.5).await?;
        hand = path(u);
        qprev = q;
        let got = quat(&st["tool"]["orientation"]);
        assert!(
            got.angle_to(&q) < 0.02,
            "tool orientation {} rad from the hand's",
            got.angle_to(&q)
        );
        s.record(None).await?;
    }
    let v2 = s.finish(None).await?;
    assert_eq!(v2["version"], 2);
    assert_eq!(
        v2["change"],
        json!({ "kind": "orientation_taught", "replaced": 8, "inserted": 0 })
    );
    assert!(v2["programming_time_s"].as_f64().unwrap() > 10.0);
    for (kp, &u) in v2["key_points"].as_array().unwrap().iter().zip(&us) {
        let a = quat(&kp["orientation"]).angle_to(&taught(u));
        assert!(
            a < 0.02,
            "key point at u = {u} has orientation {a} rad from the taught one"
        );
    }
    assert_eq!(plant.step(1).await?["guide"]["version"], 2);

    // Refinement: soft mode, leave the guide 2.5 cm sideways, record a new portion by
    // continuous sampling, finish.
    s.mode("soft").await?;
    let off = Vector3::new(0.025, 0.0, 0.0);
    let (ua, ub) = (0.35, 0.65);
    drive(
        s,
        plant,
        hand,
        path(ua),
        Some((qprev, taught(ua))),
        1.0,
        1.0,
    )
    .await?;
    // Pull hard enough to escape the soft guide, then come back to 2.5 cm off.
    drive(
        s,
        plant,
        path(ua),
        path(ua) + Vector3::new(0.15, 0.0, 0.0),
        None,
        0.3,
        0.5,
    )
    .await?;
    let st = drive(
        s,
        plant,
        path(ua) + Vector3::new(0.15, 0.0, 0.0),
        path(ua) + off,
        Some((taught(ua), taught(ua))),
        0.5,
        1.5,
    )
    .await?;
    let escaped = tool_p(&st) - path(ua);
    assert!(
        (escaped - off).norm() < 0.004,
        "tool at {escaped:?} off the path, want {off:?}"
    );
    assert_eq!(
        st["beta"], 0.0,
        "beyond d_max the soft guide pulls with β = 0"
    );
    s.record(Some(&json!({ "sample_period_s": 0.02 }))).await?;
    let n = 150;
    for k in 1..=n {
        let u = ua + (ub - ua) * k as f64 / n as f64;
        s.hand((path(u) + off).into(), Some(wxyz(&taught(u))))
            .await?;
        plant.step(20).await?;
    }
    plant.step(500).await?;
    let v3 = s.finish(Some(&json!({ "alpha": 2.0 }))).await?;
    assert_eq!(v3["version"], 3);
    assert_eq!(v3["change"]["kind"], "refined");
    // ~150 samples decimated into key points centimetres apart (README "Decisions").
    let portion_points = v3["change"]["portion_points"].as_u64().unwrap();
    assert!(
        (3..=15).contains(&portion_points),
        "{portion_points} key points from the sampled portion"
    );
    assert!(v3["programming_time_s"].as_f64().unwrap() > 3.0);
    // The refined guide is hot-swapped into the session.
    assert_eq!(plant.step(1).await?["guide"]["version"], 3);

    // The final 6D guide: every key point lies on what was demonstrated (the phase-1 path,
    // or the refined portion), with the taught orientation; only the neighbours that Sec. 7.2
    // blends (within α·|d| = 5 cm of the portion's ends along the path) lie in between.
    let portion: Vec<[f64; 3]> = (0..=100)
        .map(|k| (path(ua + (ub - ua) * k as f64 / 100.0) + off).into())
        .collect();
    let blend_y = (path(ua).y - 0.06, path(ub).y + 0.06);
    let mut on_demo = 0;
    for kp in v3["key_points"].as_array().unwrap() {
        let p = arr::<3>(&kp["position"]);
        let d = distance_to_polyline(p, &demo).min(distance_to_polyline(p, &portion));
        let blended = p[1] > blend_y.0 && p[1] < blend_y.1 && d < off.norm() + 0.004;
        assert!(
            d < 0.006 || blended,
            "key point {p:?} is {d} m from the demonstration"
        );
        on_demo += usize::from(d < 0.006);
        // Orientation matches the taught rule at the nearest u.
        let u = (0..=200)
            .min_by(|&a, &b| {
                let da = (path(a as f64 / 200.0) - Vector3::from(p)).xy().norm();
                let db = (path(b as f64 / 200.0) - Vector3::from(p)).xy().norm();
                da.total_cmp(&db)
            })
            .unwrap() as f64
            / 200.0;
        let a = quat(&kp["orientation"]).angle_to(&taught(u));
        assert!(
            a < 0.05,
            "key point {p:?}: orientation {a} rad from the taught rule"
        );
    }
    assert!(
        on_demo + 2 >= v3["key_points"].as_array().unwrap().len(),
        "{on_demo} key points on the demonstration"
    );
    let versions = api
        .get(&format!("/api/v1/guides/{id}/versions"))
        .await?
        .json;
    let kinds: Vec<&str> = versions
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v["change"]["kind"].as_str().unwrap())
        .collect();
    assert_eq!(kinds, ["created", "orientation_taught", "refined"]);
    Ok(())
}

/// The record / finish / cancel / mode buttons and the hand over the WebSocket.
async fn teaching_over_the_websocket(backend: Backend) -> anyhow::Result<()> {
    let srv = TestServer::spawn_with_backend(backend).await?;
    let api = srv.api();
    let s = api.create_session(&json!({ "clock": "manual" })).await?;
    let mut ws = s.ws(100.0, true).await?;
    let hello = ws.next_of("hello", Duration::from_secs(5)).await?;
    assert_eq!(hello["can_control"], true);
    assert_eq!(hello["protocol_version"], 1);
    let start = tool_p(&s.state().await?);
    for (i, dx) in [0.0, 0.05, 0.1].iter().enumerate() {
        let p = start + Vector3::new(0.0, *dx, -0.05);
        ws.send(&json!({ "type": "hand", "hand_pose": { "position": [p.x, p.y, p.z] } }))
            .await?;
        // The WS command is applied by the next tick.
        tokio::time::sleep(Duration::from_millis(50)).await;
        s.step(2000).await?;
        ws.send(&json!({ "type": "record" })).await?;
        let rc = ws
            .next_of("recording_changed", Duration::from_secs(5))
            .await?;
        assert_eq!(rc["recording"]["points"].as_array().unwrap().len(), i + 1);
    }
    ws.send(&json!({ "type": "finish", "request": { "name": "ws guide" } }))
        .await?;
    let gc = ws.next_of("guide_changed", Duration::from_secs(5)).await?;
    assert_eq!(gc["guide"]["name"], "ws guide");
    assert_eq!(gc["guide"]["key_points"].as_array().unwrap().len(), 3);
    ws.send(&json!({ "type": "mode", "mode": "guided" }))
        .await?;
    tokio::time::sleep(Duration::from_millis(50)).await;
    s.step(10).await?;
    let mc = ws.next_of("mode_changed", Duration::from_secs(5)).await?;
    assert_eq!(mc["mode"], "guided");
    ws.send(&json!({ "type": "release" })).await?;
    // A cancelled recording.
    ws.send(&json!({ "type": "mode", "mode": "free" })).await?;
    tokio::time::sleep(Duration::from_millis(50)).await;
    s.step(10).await?;
    ws.send(&json!({ "type": "record" })).await?;
    ws.next_of("recording_changed", Duration::from_secs(5))
        .await?;
    ws.send(&json!({ "type": "cancel" })).await?;
    let rc = ws
        .next_of("recording_changed", Duration::from_secs(5))
        .await?;
    assert_eq!(rc["recording"], Value::Null);
    // Errors come back as error frames.
    ws.send(&json!({ "type": "finish" })).await?;
    let e = ws.next_of("error", Duration::from_secs(5)).await?;
    assert_eq!(e["code"], "no_recording");
    ws.send(&json!({ "type": "hand", "hand_pose": { "position": [99.0, 0.0, 0.0] } }))
        .await?;
    let e = ws.next_of("error", Duration::from_secs(5)).await?;
    assert_eq!(e["code"], "invalid_field");
    ws.send(&json!({ "type": "warp" })).await?;
    assert_eq!(
        ws.next_of("error", Duration::from_secs(5)).await?["code"],
        "bad_message"
    );
    Ok(())
}
