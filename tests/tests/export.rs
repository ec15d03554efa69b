//! Guide export for other controllers (issue 17, item 3; docs/export.md), against the real
//! server: `GET /api/v1/guides/{id}/versions/{v}/export?format=json|csv&step_m=…`.
//!
//! What another controller relies on, each checked here: samples every `step_m` in s with
//! s_max last; poses and J_s bit-equal to the server's own `/samples`; J_s the derivative of
//! the exported poses (central differences inside each segment, independent of the spline
//! code); |J_s|_L = 1 in
//! `arc_length`; key points on the path at their s; the CSV carries the same numbers bit for
//! bit; bad parameters are 4xx JSON errors naming the parameter.

use anyhow::Result;
use nalgebra::{UnitQuaternion, Vector3};
use reqwest::StatusCode;
use serde_json::{Value, json};
use std::f64::consts::FRAC_1_SQRT_2;
use vguide_shared::protocol::{GuideExport, GuideSamples};
use vguide_tests::TestServer;

/// A curve in space with the tool turning 90° about z and tilting on the way.
fn key_points() -> Value {
    json!([
        { "position": [0.40, -0.20, 0.30], "orientation": [0.0, 1.0, 0.0, 0.0] },
        { "position": [0.48, -0.10, 0.36], "orientation": [0.0, 0.9659258, 0.258819, 0.0] },
        { "position": [0.52, 0.02, 0.40], "orientation": [0.0, 0.8660254, 0.5, 0.0] },
        { "position": [0.50, 0.12, 0.34], "orientation": [0.0, 0.7933533, 0.5, 0.3474395] },
        { "position": [0.42, 0.20, 0.30], "orientation": [0.0, FRAC_1_SQRT_2, FRAC_1_SQRT_2, 0.0] }
    ])
}

async fn get_raw(
    base: &str,
    path: &str,
) -> Result<(StatusCode, reqwest::header::HeaderMap, String)> {
    let r = reqwest::get(format!("{base}{path}")).await?;
    let (status, headers) = (r.status(), r.headers().clone());
    Ok((status, headers, r.text().await?))
}

fn wxyz(q: &[f64; 4]) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]))
}

/// Checks one export against the guide it came from.
async fn check_export(base: &str, id: i64, step_m: f64, arc_length: bool) -> Result<GuideExport> {
    let path = format!("/api/v1/guides/{id}/versions/1/export?format=json&step_m={step_m}");
    let (status, headers, body) = get_raw(base, &path).await?;
    assert_eq!(status, 200, "{body}");
    assert_eq!(headers["content-type"], "application/json");
    assert_eq!(
        headers["content-disposition"],
        format!("attachment; filename=\"guide-{id}-v1.json\"").as_str()
    );
    let e: GuideExport = serde_json::from_str(&body)?;
    assert_eq!(
        (e.format.as_str(), e.format_version),
        ("vguide.guide_export", 1)
    );
    assert_eq!(e.quaternion_order, "wxyz");
    assert_eq!((e.id, e.version, e.step_m), (id, 1, step_m));
    assert_eq!(e.key_points.len(), 5);

    // Spacing: k·step, then s_max.
    let n = e.samples.len();
    assert_eq!(
        n,
        (e.s_max / step_m).ceil() as usize + 1,
        "s_max {}",
        e.s_max
    );
    for (k, p) in e.samples[..n - 1].iter().enumerate() {
        assert_eq!(p.s, k as f64 * step_m);
    }
    assert_eq!(e.samples[n - 1].s, e.s_max);

    // The same numbers as the server's own sampling.
    let picks: Vec<usize> = (0..n).step_by(n / 17 + 1).chain([n - 1]).collect();
    let s_list: Vec<String> = picks
        .iter()
        .map(|&k| format!("{}", e.samples[k].s))
        .collect();
    let r = reqwest::get(format!(
        "{base}/api/v1/guides/{id}/samples?version=1&s={}",
        s_list.join(",")
    ))
    .await?;
    assert_eq!(r.status(), 200);
    let own: GuideSamples = r.json().await?;
    for (&k, p) in picks.iter().zip(&own.samples) {
        assert_eq!(&e.samples[k], p, "sample {k}");
    }

    // J_s is the derivative of the exported path: central differences over interior samples.
    let l = e.lever_arm_m;
    let mut worst_fd = 0.0_f64;
    for w in e.samples.windows(3).take(n - 3) {
        // The spline is C¹: across a knot X'' jumps and the difference is only O(h) exact.
        if w[0].t.floor() != w[2].t.floor() {
            continue;
        }
        let h = w[2].s - w[0].s;
        let dp = (Vector3::from(w[2].position) - Vector3::from(w[0].position)) / h;
        let dq = wxyz(&w[2].orientation) * wxyz(&w[0].orientation).inverse();
        let omega = dq.scaled_axis() / h;
        let j = &w[1].jacobian;
        let err = (dp - Vector3::new(j[0], j[1], j[2])).norm()
            + l * (omega - Vector3::new(j[3], j[4], j[5])).norm();
        worst_fd = worst_fd.max(err);
    }
    assert!(worst_fd < 2e-3, "J_s vs central differences: {worst_fd}");
    if arc_length {
        for p in &e.samples {
            let j = &p.jacobian;
            let norm = (j[0] * j[0]
                + j[1] * j[1]
                + j[2] * j[2]
                + l * l * (j[3] * j[3] + j[4] * j[4] + j[5] * j[5]))
                .sqrt();
            assert!((norm - 1.0).abs() < 1e-6, "|J_s|_L = {norm} at s = {}", p.s);
        }
    }

    // Key points: t = index, on the path at their s, first at 0 and last at s_max.
    assert_eq!(e.key_points[0].s, 0.0);
    assert_eq!(e.key_points[4].s, e.s_max);
    let s_list: Vec<String> = e.key_points.iter().map(|k| format!("{}", k.s)).collect();
    let at_keys: GuideSamples = reqwest::get(format!(
        "{base}/api/v1/guides/{id}/samples?version=1&s={}",
        s_list.join(",")
    ))
    .await?
    .json()
    .await?;
    for (k, p) in e.key_points.iter().zip(&at_keys.samples) {
        assert_eq!(k.t, k.index as f64);
        let gap = (Vector3::from(k.position) - Vector3::from(p.position)).norm();
        assert!(gap < 1e-9, "key point {} is {gap} m off the path", k.index);
        assert!(wxyz(&k.orientation).angle_to(&wxyz(&p.orientation)) < 1e-7);
        assert_eq!(k.jacobian, p.jacobian);
    }
    Ok(e)
}

/// Parses the CSV export and compares every number with the JSON export's, bit for bit.
fn check_csv_matches(csv: &str, e: &GuideExport) {
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("# vguide.guide_export 1"));
    assert!(
        lines
            .next()
            .unwrap()
            .starts_with(&format!("# guide {} version 1 name", e.id))
    );
    let params = lines.next().unwrap();
    assert!(params.contains(&format!("s_max {}", e.s_max)), "{params}");
    assert!(params.contains("quaternion_order wxyz"), "{params}");
    assert_eq!(
        lines.next(),
        Some("kind,index,s,t,x_m,y_m,z_m,qw,qx,qy,qz,js_x,js_y,js_z,js_rx,js_ry,js_rz")
    );
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), e.key_points.len() + e.samples.len());
    let num = |c: &str| {
        c.parse::<f64>()
            .unwrap_or_else(|_| panic!("not a number: {c}"))
    };
    for (row, k) in rows.iter().zip(&e.key_points) {
        assert_eq!(
            (row[0], row[1]),
            ("key_point", k.index.to_string().as_str())
        );
        let want: Vec<f64> = [k.s, k.t]
            .iter()
            .chain(&k.position)
            .chain(&k.orientation)
            .chain(&k.jacobian)
            .copied()
            .collect();
        let got: Vec<f64> = row[2..].iter().map(|c| num(c)).collect();
        assert_eq!(got, want);
    }
    for (i, (row, p)) in rows[e.key_points.len()..]
        .iter()
        .zip(&e.samples)
        .enumerate()
    {
        assert_eq!((row[0], row[1]), ("sample", i.to_string().as_str()));
        let want: Vec<f64> = [p.s, p.t]
            .iter()
            .chain(&p.position)
            .chain(&p.orientation)
            .chain(&p.jacobian)
            .copied()
            .collect();
        let got: Vec<f64> = row[2..].iter().map(|c| num(c)).collect();
        assert_eq!(got, want, "sample row {i}");
    }
}

#[tokio::test]
async fn exports_follow_the_guide_in_json_and_csv() -> Result<()> {
    let srv = TestServer::spawn().await?;
    let api = srv.api();
    let arc = api.create_guide("curve", &key_points()).await?;
    let id = arc["id"].as_i64().unwrap();
    let r = api
        .post(
            "/api/v1/guides",
            None,
            &json!({ "name": "curve, chord", "key_points": key_points(), "parameterization": "chord" }),
        )
        .await?;
    assert_eq!(r.status, 201, "{}", r.json);
    let chord_id = r.json["id"].as_i64().unwrap();

    let e = check_export(&srv.base, id, 0.001, true).await?;
    assert_eq!(e.name, "curve");
    let c = check_export(&srv.base, chord_id, 0.002, false).await?;
    assert_eq!(c.parameterization.as_str(), "chord");

    // The default step is 5 mm and the default format JSON.
    let (status, _, body) =
        get_raw(&srv.base, &format!("/api/v1/guides/{id}/versions/1/export")).await?;
    assert_eq!(status, 200);
    let d: GuideExport = serde_json::from_str(&body)?;
    assert_eq!(d.step_m, 0.005);
    assert_eq!(d.samples[1].s, 0.005);

    // CSV: the same numbers.
    let path = format!("/api/v1/guides/{id}/versions/1/export?format=csv&step_m=0.001");
    let (status, headers, csv) = get_raw(&srv.base, &path).await?;
    assert_eq!(status, 200);
    assert_eq!(headers["content-type"], "text/csv; charset=utf-8");
    assert_eq!(
        headers["content-disposition"],
        format!("attachment; filename=\"guide-{id}-v1.csv\"").as_str()
    );
    check_csv_matches(&csv, &e);
    srv.stop().await?;
    Ok(())
}

#[tokio::test]
async fn bad_export_parameters_are_named() -> Result<()> {
    let srv = TestServer::spawn().await?;
    let api = srv.api();
    let id = api.create_guide("curve", &key_points()).await?["id"]
        .as_i64()
        .unwrap();
    let base = format!("/api/v1/guides/{id}/versions/1/export");
    for (query, status, code, field) in [
        ("step_m=0", 422, "invalid_field", "step_m"),
        ("step_m=-0.01", 422, "invalid_field", "step_m"),
        ("step_m=2", 422, "invalid_field", "step_m"),
        ("step_m=NaN", 422, "invalid_field", "step_m"),
        ("step_m=0.00001", 422, "invalid_field", "step_m"),
        ("step_m=abc", 400, "invalid_query", ""),
        ("format=xml", 400, "invalid_query", ""),
        ("formats=json", 400, "invalid_query", ""),
    ] {
        let r = api.get(&format!("{base}?{query}")).await?;
        assert_eq!(r.status.as_u16(), status, "{query}: {}", r.json);
        assert_eq!(r.code(), code, "{query}: {}", r.json);
        assert_eq!(r.field(), field, "{query}: {}", r.json);
    }
    // The message of a bad query names the parameter.
    let r = api.get(&format!("{base}?format=xml")).await?;
    assert!(
        r.json["error"]["message"]
            .as_str()
            .unwrap()
            .contains("format"),
        "{}",
        r.json
    );
    for path in [
        format!("/api/v1/guides/{id}/versions/2/export"),
        "/api/v1/guides/999/versions/1/export".to_string(),
    ] {
        let r = api.get(&path).await?;
        assert_eq!(r.status, 404, "{path}: {}", r.json);
        assert_eq!(r.code(), "not_found");
    }
    // A long guide at the finest step: more than 100 000 samples is refused, naming step_m.
    let long: Vec<Value> = (0..=120)
        .map(|i| {
            json!({ "position": [0.3 + 0.1 * (i % 2) as f64, 0.1 * i as f64, 0.4],
                          "orientation": [0.0, 1.0, 0.0, 0.0] })
        })
        .collect();
    let long_id = api.create_guide("long", &json!(long)).await?["id"]
        .as_i64()
        .unwrap();
    let r = api
        .get(&format!(
            "/api/v1/guides/{long_id}/versions/1/export?step_m=0.0001"
        ))
        .await?;
    assert_eq!(r.status, 422, "{}", r.json);
    assert_eq!(r.field(), "step_m");
    assert!(
        r.json["error"]["message"]
            .as_str()
            .unwrap()
            .contains("100000"),
        "{}",
        r.json
    );
    srv.stop().await?;
    Ok(())
}

/// `format=mcap`, read back by Foxglove's `mcap` library (PyPI, `target/venv-mcap`, made by
/// `cargo xtask test`; `VGUIDE_MCAP_PYTHON`), every message validated against the JSON
/// Schema its channel carries: the same numbers as the JSON export, Foxglove's schema names.
#[tokio::test]
async fn mcap_export_reads_back_with_the_mcap_library() -> Result<()> {
    let python = std::env::var_os("VGUIDE_MCAP_PYTHON").ok_or_else(|| {
        anyhow::anyhow!(
            "VGUIDE_MCAP_PYTHON is not set: run `cargo xtask test` (it installs the mcap reader \
             into target/venv-mcap), or point it at a python with `mcap` and `jsonschema`"
        )
    })?;
    let srv = TestServer::spawn().await?;
    let id = srv.api().create_guide("curve, mcap", &key_points()).await?["id"]
        .as_i64()
        .unwrap();
    let path = format!("/api/v1/guides/{id}/versions/1/export?step_m=0.002");
    let (_, _, body) = get_raw(&srv.base, &path).await?;
    let e: GuideExport = serde_json::from_str(&body)?;
    let r = reqwest::get(format!("{}{path}&format=mcap", srv.base)).await?;
    assert_eq!(r.status(), 200);
    assert_eq!(r.headers()["content-type"], "application/x-mcap");
    assert_eq!(
        r.headers()["content-disposition"],
        format!("attachment; filename=\"guide-{id}-v1.mcap\"").as_str()
    );
    let bytes = r.bytes().await?;
    let dir = tempfile::tempdir()?;
    let file = dir.path().join("guide.mcap");
    std::fs::write(&file, &bytes)?;
    let script = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("mcap/read_mcap.py");
    let out = std::process::Command::new(&python)
        .arg(&script)
        .arg(&file)
        .output()?;
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let m: Value = serde_json::from_slice(&out.stdout)?;
    eprintln!(
        "MCAP export: {} bytes ({} samples), chunks {}, compression {}",
        bytes.len(),
        e.samples.len(),
        m["chunk_count"],
        m["compression"]
    );
    assert_eq!(m["invalid"], json!([]), "schema violations");
    assert_eq!(
        m["foxglove_checked"], 2,
        "parsed into Foxglove's own definitions"
    );
    assert!(
        m["library"].as_str().unwrap().starts_with("vguide "),
        "{}",
        m["library"]
    );
    assert_eq!(m["has_summary"], true);
    assert_eq!(m["message_count"], 3);
    assert_eq!(m["compression"], json!(["zstd"]));
    for (topic, schema) in [
        ("/guide", "vguide.GuideExport"),
        ("/guide/scene", "foxglove.SceneUpdate"),
        ("/guide/poses", "foxglove.PosesInFrame"),
    ] {
        let c = &m["channels"][topic];
        assert_eq!(c["schema_name"], schema, "{topic}");
        assert_eq!(c["schema_encoding"], "jsonschema", "{topic}");
        assert_eq!(c["message_encoding"], "json", "{topic}");
        assert_eq!(c["count"], 1, "{topic}");
    }
    let meta = &m["metadata"][0];
    assert_eq!(meta["name"], "vguide.guide_export");
    assert_eq!(meta["metadata"]["id"], id.to_string());
    assert_eq!(meta["metadata"]["parameterization"], "arc_length");

    // The export itself, bit for bit.
    let msg = |topic: &str| m["messages"][topic][0].clone();
    let guide: GuideExport = serde_json::from_value(msg("/guide")["data"].clone())?;
    assert_eq!(guide, e);
    // All three at the version's creation time.
    let t = msg("/guide")["log_time"].as_u64().unwrap();
    assert!(t > 1_700_000_000_000_000_000, "log_time {t}");
    assert_eq!(msg("/guide/scene")["log_time"], t);
    assert_eq!(msg("/guide/poses")["log_time"], t);
    // Foxglove's poses: {x, y, z, w} quaternions, the samples' [w, x, y, z].
    let poses = msg("/guide/poses")["data"]["poses"]
        .as_array()
        .unwrap()
        .clone();
    assert_eq!(poses.len(), e.samples.len());
    for (p, s) in poses.iter().zip(&e.samples) {
        let pos = &p["position"];
        assert_eq!(
            [pos["x"].as_f64(), pos["y"].as_f64(), pos["z"].as_f64()],
            s.position.map(Some)
        );
        let q = &p["orientation"];
        let wxyz = [&q["w"], &q["x"], &q["y"], &q["z"]].map(|v| v.as_f64().unwrap());
        assert_eq!(wxyz, s.orientation);
    }
    // The scene: the path as a line strip through the samples, key points as spheres.
    let entity = &msg("/guide/scene")["data"]["entities"][0];
    assert_eq!(entity["frame_id"], "world");
    let line = &entity["lines"][0];
    assert_eq!(line["type"], 0);
    assert_eq!(line["points"].as_array().unwrap().len(), e.samples.len());
    let spheres = entity["spheres"].as_array().unwrap();
    assert_eq!(spheres.len(), e.key_points.len());
    for (s, k) in spheres.iter().zip(&e.key_points) {
        assert_eq!(s["pose"]["position"]["x"].as_f64(), Some(k.position[0]));
    }
    srv.stop().await?;
    Ok(())
}
