//! Several guides at once through the API (docs/blending.md): two guides that share a start
//! and part ways, blended by likelihood, on the simulated arm with a scripted operator hand
//! (manual clock, stepped tick by tick). The operator picks a branch by moving along it; the
//! weights hand over to that branch's guide without a force step. Also the request's
//! validation, the WebSocket's set message and `PUT …/guide` replacing the set.

use nalgebra::Vector3;
use reqwest::StatusCode;
use serde_json::{Value, json};
use std::time::Duration;
use vguide_shared::protocol::{BlendMode, SessionState};
use vguide_tests::{SessionHandle, TestServer};

/// Tool pointing down (π about world x), `[w, x, y, z]`.
const DOWN: [f64; 4] = [0.0, 1.0, 0.0, 0.0];
/// Where the branches part, m along the shared segment from the start.
const FORK_Y: f64 = 0.12;

/// A branch of the fork: along +y from (0.45, 0.05) to the fork, then towards x_end.
fn branch(x_end: f64, u: f64) -> Vector3<f64> {
    let y = 0.05 + 0.23 * u;
    let x = if y <= FORK_Y {
        0.45
    } else {
        let v = (y - FORK_Y) / (0.28 - FORK_Y);
        // Smooth departure: tangent along y at the fork.
        0.45 + (x_end - 0.45) * v * v * (3.0 - 2.0 * v)
    };
    Vector3::new(x, y, 0.30)
}

fn key_points(x_end: f64) -> Value {
    let kps: Vec<Value> = (0..=8)
        .map(|k| {
            let p = branch(x_end, k as f64 / 8.0);
            json!({ "position": [p.x, p.y, p.z], "orientation": DOWN })
        })
        .collect();
    json!(kps)
}

async fn typed(v: Value) -> anyhow::Result<SessionState> {
    Ok(serde_json::from_value(v)?)
}

/// Moves the hand from `a` to `b` in `secs` (a new hand pose every 20 ms), stepping one tick
/// at a time; returns every tick's state.
async fn drive_ticks(
    s: &SessionHandle,
    path: impl Fn(f64) -> Vector3<f64>,
    secs: f64,
) -> anyhow::Result<Vec<SessionState>> {
    let n = (secs / 0.02).ceil() as usize;
    let mut out = Vec::with_capacity(n * 20);
    for k in 1..=n {
        let p = path(k as f64 / n as f64);
        s.hand(p.into(), Some(DOWN)).await?;
        for _ in 0..20 {
            out.push(typed(s.step(1).await?).await?);
        }
    }
    Ok(out)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_operator_picks_a_branch_and_the_weights_follow() -> anyhow::Result<()> {
    let srv = TestServer::spawn().await?;
    let api = srv.api();
    let a = api.create_guide("branch A", &key_points(0.38)).await?;
    let b = api.create_guide("branch B", &key_points(0.52)).await?;
    let (ida, idb) = (a["id"].as_i64().unwrap(), b["id"].as_i64().unwrap());
    let s = api.create_session(&json!({ "clock": "manual" })).await?;

    // Carry the tool to the start in `free`.
    let start = typed(s.state().await?).await?;
    let p0 = Vector3::from(start.tool.position);
    let s0 = branch(0.52, 0.0);
    for k in 1..=50 {
        let p = p0 + (s0 - p0) * (k as f64 / 50.0);
        s.hand(p.into(), Some(DOWN)).await?;
        s.step(20).await?;
    }
    s.step(1000).await?;

    let r = api
        .put(
            &s.path("/guides"),
            Some(&s.token),
            &json!({ "guides": [{ "id": ida }, { "id": idb }], "blend": "probabilistic", "sigma_m": 0.01 }),
        )
        .await?;
    assert_eq!(r.status, StatusCode::OK, "{}", r.json);
    s.mode("guided").await?;
    let st = typed(s.step(300).await?).await?;
    let blend = st.blend.clone().expect("a set shows its blend");
    assert_eq!(blend.params.blend, BlendMode::Probabilistic);
    assert_eq!(
        blend.guides.iter().map(|g| g.id).collect::<Vec<_>>(),
        [ida, idb]
    );
    // On the shared segment both guides are as likely.
    for g in &blend.guides {
        assert!((g.weight - 0.5).abs() < 0.05, "{blend:?}");
    }

    // The operator follows branch B to its end.
    let states = drive_ticks(&s, |u| branch(0.52, u), 4.0).await?;
    let mut past_fork_at_09 = None;
    let mut max_step_n: f64 = 0.0;
    for w in states.windows(2) {
        let f = |st: &SessionState| Vector3::new(st.force[0], st.force[1], st.force[2]);
        max_step_n = max_step_n.max((f(&w[1]) - f(&w[0])).norm());
    }
    for st in &states {
        let bl = st.blend.as_ref().unwrap();
        let sum: f64 = bl.guides.iter().map(|g| g.weight).sum();
        assert!(sum <= 1.0 + 1e-9 && bl.guides.iter().all(|g| g.weight >= 0.0));
        if past_fork_at_09.is_none() && bl.guides[1].weight > 0.9 {
            past_fork_at_09 = Some(st.tool.position[1] - FORK_Y);
        }
    }
    // The hand holds at B's end while the arm settles there.
    let last = typed(s.step(1000).await?).await?;
    let bl = last.blend.as_ref().unwrap();
    assert_eq!(bl.followed, 1, "{bl:?}");
    assert!(bl.guides[1].weight > 0.99, "{bl:?}");
    assert_eq!(last.guide.map(|g| g.id), Some(idb));
    let end = branch(0.52, 1.0);
    let err = (Vector3::from(last.tool.position) - end).norm();
    let past = past_fork_at_09.expect("B's weight passed 0.9");
    eprintln!(
        "GUIDE SET fork: w_B > 0.9 at {:.1} mm past the fork, largest guide force step {:.2} N/tick, \
         tool {:.1} mm from B's end, tank {:.3} J",
        past * 1e3,
        max_step_n,
        err * 1e3,
        bl.tank_j
    );
    assert!(past < 0.06, "B took over {past} m past the fork");
    assert!(err < 0.01, "tool {err} m from B's end");

    // A viewer joining gets the set right after the hello.
    let mut ws = s.ws(30.0, false).await?;
    let hello = ws.next_json(Duration::from_secs(5)).await?;
    assert_eq!(hello["type"], "hello");
    let set = ws.next_json(Duration::from_secs(5)).await?;
    assert_eq!(set["type"], "guide_set_changed", "{set}");
    assert_eq!(set["guides"].as_array().unwrap().len(), 2);
    assert_eq!(set["params"]["blend"], "probabilistic");

    // Editing a member (REST, as the viewer's gizmo does) swaps its new version into its
    // slot: the weights carry over, the viewer hears of it.
    let kp = branch(0.52, 1.0) + Vector3::new(0.0, 0.0, 0.01);
    let r = api
        .put(
            &format!("/api/v1/guides/{idb}/key_points/8"),
            None,
            &json!({ "position": [kp.x, kp.y, kp.z], "orientation": DOWN }),
        )
        .await?;
    assert_eq!(r.status, StatusCode::CREATED, "{}", r.json);
    let set = ws
        .next_of("guide_set_changed", Duration::from_secs(5))
        .await?;
    assert_eq!(set["guides"][1]["version"], 2, "{set}");
    let st = typed(s.step(5).await?).await?;
    let bl = st.blend.as_ref().unwrap();
    assert_eq!((bl.guides[1].id, bl.guides[1].version), (idb, 2));
    assert!(bl.guides[1].weight > 0.99, "{bl:?}");

    // A demonstration finished as a new guide joins the set.
    s.mode("free").await?;
    for k in 0..3 {
        let p = Vector3::new(0.50, 0.25 - 0.05 * k as f64, 0.32);
        for j in 1..=25 {
            let from = Vector3::from(typed(s.state().await?).await?.tool.position);
            s.hand((from + (p - from) * (j as f64 / 25.0)).into(), Some(DOWN))
                .await?;
            s.step(20).await?;
        }
        s.step(500).await?;
        s.record(None).await?;
    }
    let made = s
        .finish(Some(&json!({ "new_guide": true, "name": "third" })))
        .await?;
    let idc = made["id"].as_i64().unwrap();
    let st = typed(s.step(5).await?).await?;
    let ids: Vec<i64> = st
        .blend
        .as_ref()
        .unwrap()
        .guides
        .iter()
        .map(|g| g.id)
        .collect();
    assert_eq!(ids, [ida, idb, idc]);

    // One guide replaces the set: no `blend` any more.
    let st = typed(s.attach(ida, None).await?).await?;
    assert!(st.blend.is_none());
    assert_eq!(st.guide.map(|g| g.id), Some(ida));
    srv.stop().await?;
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_sets_are_refused_naming_the_field() -> anyhow::Result<()> {
    let srv = TestServer::spawn().await?;
    let api = srv.api();
    let a = api.create_guide("a", &key_points(0.38)).await?;
    let ida = a["id"].as_i64().unwrap();
    let s = api.create_session(&json!({ "clock": "manual" })).await?;
    let nine: Vec<Value> = (0..9).map(|i| json!({ "id": ida + i })).collect();
    let b = api.create_guide("b", &key_points(0.52)).await?;
    let idb = b["id"].as_i64().unwrap();
    let library = |guides: Vec<i64>| {
        let api = api.clone();
        async move {
            let body = json!({ "name": "lib", "guides": guides });
            let r = api.post("/api/v1/libraries", None, &body).await?;
            anyhow::Ok(r.json["id"].as_i64().unwrap())
        }
    };
    let (empty, one, two) = (
        library(vec![]).await?,
        library(vec![ida]).await?,
        library(vec![ida, idb]).await?,
    );
    let cases = [
        (json!({ "guides": [] }), "guides"),
        (json!({ "guides": nine }), "guides"),
        (
            json!({ "guides": [{ "id": ida }, { "id": ida + 1 }] }),
            "blend",
        ),
        (
            json!({ "guides": [{ "id": ida }, { "id": ida }], "blend": "nearest" }),
            "guides[1].id",
        ),
        (
            json!({ "guides": [{ "id": ida }], "blend": "probabilistic", "sigma_m": 0.0 }),
            "sigma_m",
        ),
        (
            json!({ "guides": [{ "id": ida }], "blend": "nearest", "hysteresis_m": -1.0 }),
            "hysteresis_m",
        ),
        (
            json!({ "guides": [{ "id": ida }], "tank_max_j": 0.0 }),
            "tank_max_j",
        ),
        (
            json!({ "guides": [{ "id": ida }, { "id": 987654 }], "blend": "nearest" }),
            "guides[1].id",
        ),
        (
            json!({ "guides": [{ "id": ida, "version": 7 }] }),
            "guides[0].id",
        ),
        (json!({}), "guides"),
        (json!({ "library": 987654 }), "library"),
        (
            json!({ "library": empty, "blend": "probabilistic" }),
            "library",
        ),
        (
            json!({ "library": one, "blend": "probabilistic", "guides": [{ "id": ida }] }),
            "library",
        ),
        (json!({ "library": two }), "blend"),
    ];
    for (body, field) in cases {
        let r = api.put(&s.path("/guides"), Some(&s.token), &body).await?;
        assert_eq!(
            r.status,
            StatusCode::UNPROCESSABLE_ENTITY,
            "{body}: {}",
            r.json
        );
        assert_eq!(r.field(), field, "{body}: {}", r.json);
    }
    // Nothing was attached by the refusals.
    let st = typed(s.state().await?).await?;
    assert!(st.guide.is_none() && st.blend.is_none());
    // Without the operator token.
    let r = api
        .put(
            &s.path("/guides"),
            None,
            &json!({ "guides": [{ "id": ida }] }),
        )
        .await?;
    assert_eq!(r.status, StatusCode::UNAUTHORIZED);
    srv.stop().await?;
    Ok(())
}
