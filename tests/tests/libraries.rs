//! Libraries of guides through the API (docs/blending.md "Libraries"), on SQLite and on
//! Postgres: CRUD with validation, and demonstrations taught on the simulated arm (manual
//! clock, a scripted hand) clustered into a library — one near a guide refines it, one far
//! from every guide becomes a new guide of the library; the answer says which and why.

use nalgebra::Vector3;
use reqwest::StatusCode;
use serde_json::{Value, json};
use vguide_shared::protocol::{ClusterDecision, FinishReply, Library};
use vguide_tests::{Backend, SessionHandle, TestServer, backend_tests};

const DOWN: [f64; 4] = [0.0, 1.0, 0.0, 0.0];

/// A straight path along +y at (x, z = 0.30), from y 0.05 to 0.25.
fn path(x: f64, u: f64) -> Vector3<f64> {
    Vector3::new(x, 0.05 + 0.2 * u, 0.30)
}

fn key_points(x: f64) -> Value {
    json!(
        (0..=4)
            .map(|k| {
                let p = path(x, k as f64 / 4.0);
                json!({ "position": [p.x, p.y, p.z], "orientation": DOWN })
            })
            .collect::<Vec<_>>()
    )
}

/// Records `n` key points along `path(x, ·)` in `free` (the hand leads the tool to each).
async fn demonstrate(s: &SessionHandle, x: f64, n: usize) -> anyhow::Result<()> {
    s.mode("free").await?;
    for k in 0..n {
        let target = path(x, k as f64 / (n - 1) as f64);
        let st = s.state().await?;
        let from = Vector3::from(vguide_tests::arr::<3>(&st["tool"]["position"]));
        for j in 1..=25 {
            let p = from + (target - from) * (j as f64 / 25.0);
            s.hand(p.into(), Some(DOWN)).await?;
            s.step(20).await?;
        }
        s.step(800).await?;
        s.record(None).await?;
    }
    Ok(())
}

backend_tests!(
    libraries_crud_and_validation,
    demonstrations_cluster_into_a_library
);

async fn libraries_crud_and_validation(backend: Backend) -> anyhow::Result<()> {
    let srv = TestServer::spawn_with_backend(backend).await?;
    let api = srv.api();
    let a = api.create_guide("a", &key_points(0.45)).await?;
    let b = api.create_guide("b", &key_points(0.50)).await?;
    let (ida, idb) = (a["id"].as_i64().unwrap(), b["id"].as_i64().unwrap());

    let r = api
        .post(
            "/api/v1/libraries",
            None,
            &json!({ "name": " pick ", "guides": [ida] }),
        )
        .await?;
    assert_eq!(r.status, StatusCode::CREATED, "{}", r.json);
    let lib: Library = serde_json::from_value(r.json)?;
    assert_eq!(
        (lib.name.as_str(), lib.guides.as_slice()),
        ("pick", &[ida][..])
    );
    assert_eq!(lib.merge_threshold_m, 0.02);
    let path_of = format!("/api/v1/libraries/{}", lib.id);
    assert_eq!(api.get(&path_of).await?.json["guides"], json!([ida]));

    let r = api
        .put(
            &path_of,
            None,
            &json!({ "name": "pick", "guides": [ida, idb], "merge_threshold_m": 0.01 }),
        )
        .await?;
    assert_eq!(r.status, StatusCode::OK, "{}", r.json);
    assert_eq!(r.json["guides"], json!([ida, idb]));
    assert_eq!(r.json["merge_threshold_m"], 0.01);
    let list = api.get("/api/v1/libraries").await?.json;
    assert_eq!(list.as_array().unwrap().len(), 1);

    let bad = [
        (json!({ "name": "" }), "name"),
        (
            json!({ "name": "x", "merge_threshold_m": 0.0 }),
            "merge_threshold_m",
        ),
        (
            json!({ "name": "x", "merge_threshold_m": -1.0 }),
            "merge_threshold_m",
        ),
        (json!({ "name": "x", "guides": [987654] }), "guides[0]"),
        (json!({ "name": "x", "guides": [ida, ida] }), "guides[1]"),
    ];
    for (body, field) in bad {
        for r in [
            api.post("/api/v1/libraries", None, &body).await?,
            api.put(&path_of, None, &body).await?,
        ] {
            assert_eq!(
                r.status,
                StatusCode::UNPROCESSABLE_ENTITY,
                "{body}: {}",
                r.json
            );
            assert_eq!(r.field(), field, "{body}: {}", r.json);
        }
    }
    // The refusals changed nothing.
    assert_eq!(api.get(&path_of).await?.json["guides"], json!([ida, idb]));

    // A deleted guide leaves the library.
    assert_eq!(
        api.delete(&format!("/api/v1/guides/{idb}"), None)
            .await?
            .status,
        StatusCode::NO_CONTENT
    );
    assert_eq!(api.get(&path_of).await?.json["guides"], json!([ida]));

    assert_eq!(
        api.delete(&path_of, None).await?.status,
        StatusCode::NO_CONTENT
    );
    assert_eq!(api.get(&path_of).await?.status, StatusCode::NOT_FOUND);
    assert_eq!(
        api.delete(&path_of, None).await?.status,
        StatusCode::NOT_FOUND
    );
    assert_eq!(
        api.get(&format!("/api/v1/guides/{ida}")).await?.status,
        StatusCode::OK
    );
    srv.stop().await?;
    Ok(())
}

async fn demonstrations_cluster_into_a_library(backend: Backend) -> anyhow::Result<()> {
    let srv = TestServer::spawn_with_backend(backend).await?;
    let api = srv.api();
    let a = api.create_guide("a", &key_points(0.45)).await?;
    let ida = a["id"].as_i64().unwrap();
    let r = api
        .post(
            "/api/v1/libraries",
            None,
            &json!({ "name": "pick", "guides": [ida], "merge_threshold_m": 0.02 }),
        )
        .await?;
    let lib = r.json["id"].as_i64().unwrap();
    let s = api.create_session(&json!({ "clock": "manual" })).await?;

    // A demonstration 6 mm beside A: A is refined.
    demonstrate(&s, 0.456, 4).await?;
    let reply: FinishReply =
        serde_json::from_value(s.finish(Some(&json!({ "library": lib }))).await?)?;
    let c = reply.cluster.expect("a clustering outcome");
    assert_eq!(c.decision, ClusterDecision::Merged, "{}", c.reason);
    assert_eq!((reply.version.id, reply.version.version), (ida, 2));
    assert_eq!(c.distances.len(), 1);
    let d = c.distances[0].distance_m;
    assert!((0.002..0.012).contains(&d), "distance to A {d} m");
    assert!(c.reason.contains("refined"), "{}", c.reason);

    // One 10 cm away: a new guide joins the library.
    demonstrate(&s, 0.55, 4).await?;
    let reply: FinishReply = serde_json::from_value(
        s.finish(Some(&json!({ "library": lib, "name": "the far bin" })))
            .await?,
    )?;
    let c = reply.cluster.expect("a clustering outcome");
    assert_eq!(c.decision, ClusterDecision::NewGuide, "{}", c.reason);
    assert!(c.distances[0].distance_m > 0.08, "{:?}", c.distances);
    assert_eq!(reply.version.name, "the far bin");
    let idc = reply.version.id;
    assert_ne!(idc, ida);
    let l = api.get(&format!("/api/v1/libraries/{lib}")).await?.json;
    assert_eq!(l["guides"], json!([ida, idc]));
    eprintln!(
        "LIBRARY ({}): merged at {:.1} mm, new guide at {:.1} mm; {}",
        backend.name(),
        d * 1e3,
        c.distances[0].distance_m * 1e3,
        c.reason
    );

    // The session follows the whole library; a demonstration far from both guides becomes a
    // third guide of the library and joins the session's set.
    let r = api
        .put(
            &s.path("/guides"),
            Some(&s.token),
            &json!({ "library": lib, "blend": "probabilistic" }),
        )
        .await?;
    assert_eq!(r.status, StatusCode::OK, "{}", r.json);
    let ids = |st: &Value| -> Vec<i64> {
        st["blend"]["guides"]
            .as_array()
            .unwrap()
            .iter()
            .map(|g| g["id"].as_i64().unwrap())
            .collect()
    };
    assert_eq!(ids(&r.json), [ida, idc]);
    demonstrate(&s, 0.65, 3).await?;
    // A viewer connected to the session hears how it was clustered.
    let mut ws = s.ws(10.0, false).await?;
    let set = ws
        .next_of("guide_set_changed", std::time::Duration::from_secs(10))
        .await?;
    assert_eq!(set["library"], lib, "{set}");
    let reply: FinishReply =
        serde_json::from_value(s.finish(Some(&json!({ "library": lib }))).await?)?;
    let heard = ws
        .next_of("clustered", std::time::Duration::from_secs(10))
        .await?;
    assert_eq!(heard["cluster"]["decision"], "new_guide", "{heard}");
    assert_eq!(heard["guide"]["id"], reply.version.id);
    assert_eq!(
        heard["cluster"]["reason"],
        reply.cluster.as_ref().unwrap().reason.as_str()
    );
    drop(ws);
    let c = reply.cluster.expect("a clustering outcome");
    assert_eq!(c.decision, ClusterDecision::NewGuide, "{}", c.reason);
    let idd = reply.version.id;
    assert_eq!(ids(&s.state().await?), [ida, idc, idd]);

    // A library that does not exist is the body's fault; the recording stays.
    demonstrate(&s, 0.45, 2).await?;
    let r = api
        .post(
            &s.path("/record/finish"),
            Some(&s.token),
            &json!({ "library": 987654 }),
        )
        .await?;
    assert_eq!(r.status, StatusCode::UNPROCESSABLE_ENTITY, "{}", r.json);
    assert_eq!(r.field(), "library");
    assert_eq!(
        s.state().await?["recording"]["points"]
            .as_array()
            .unwrap()
            .len(),
        2
    );
    srv.stop().await?;
    Ok(())
}
