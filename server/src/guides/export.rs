//! A guide version for other controllers: dense samples at a fixed step in s, the key points
//! with their s, t and tangents, and the parameterization (docs/export.md). Pure functions of
//! a built guide; the HTTP side (`api/export.rs`) runs them on the compute pool.

use super::GuidesError;
use crate::session::BuiltGuide;
use std::fmt::Write as _;
use vguide_shared::protocol::{
    ExportKeyPoint, GUIDE_EXPORT_FORMAT, GUIDE_EXPORT_FORMAT_VERSION, GuideExport,
};

/// Smallest and largest `step_m`, m.
pub const STEP_RANGE_M: (f64, f64) = (1e-4, 1.0);
/// Most samples in one export (a 100 m guide at 1 mm).
pub const MAX_EXPORT_SAMPLES: usize = 100_000;

/// s = 0, step, 2·step, …, and s_max last (the last interval may be shorter). Errors name
/// `step_m`: outside [`STEP_RANGE_M`], or more than [`MAX_EXPORT_SAMPLES`] samples.
pub fn export_s_values(s_max_m: f64, step_m: f64) -> Result<Vec<f64>, GuidesError> {
    let (lo, hi) = STEP_RANGE_M;
    if !(step_m.is_finite() && (lo..=hi).contains(&step_m)) {
        return Err(GuidesError::invalid(
            "step_m",
            format!("must be within {lo} ‥ {hi} m, got {step_m}"),
        ));
    }
    // Whole steps strictly inside [0, s_max), then s_max itself. A step that lands within
    // 1e-9·step of s_max is s_max (no sliver interval from rounding).
    let whole = (s_max_m / step_m * (1.0 - 1e-9)).ceil().max(1.0) as usize;
    if whole + 1 > MAX_EXPORT_SAMPLES {
        return Err(GuidesError::invalid(
            "step_m",
            format!(
                "{step_m} m gives {} samples on a {s_max_m} m guide; at most \
                 {MAX_EXPORT_SAMPLES} (use a larger step)",
                whole + 1
            ),
        ));
    }
    let mut s: Vec<f64> = (0..whole).map(|k| k as f64 * step_m).collect();
    s.push(s_max_m);
    Ok(s)
}

/// The export of `g` at `s_values` (from [`export_s_values`], with its `step_m`).
pub fn export(g: &BuiltGuide, step_m: f64, s_values: &[f64]) -> GuideExport {
    let spline = &g.active.spline;
    let point = |s: f64| super::sample_point(spline, s);
    let key_points = spline
        .spec()
        .key_points
        .iter()
        .zip(spline.knot_s())
        .enumerate()
        .map(|(index, (kp, &s))| ExportKeyPoint {
            index,
            s,
            t: index as f64,
            position: kp.position,
            orientation: kp.orientation,
            jacobian: point(s).jacobian,
        })
        .collect();
    let v = &g.version;
    GuideExport {
        format: GUIDE_EXPORT_FORMAT.into(),
        format_version: GUIDE_EXPORT_FORMAT_VERSION,
        id: v.id,
        version: v.version,
        name: v.name.clone(),
        parameterization: v.parameterization,
        lever_arm_m: spline.lever_arm_m(),
        s_max: spline.s_max(),
        step_m,
        quaternion_order: "wxyz".into(),
        key_points,
        samples: s_values.iter().map(|&s| point(s)).collect(),
    }
}

/// The CSV columns (docs/export.md): one row per key point (`kind = key_point`), then one per
/// sample (`kind = sample`, `index` counting samples).
pub const CSV_HEADER: &str =
    "kind,index,s,t,x_m,y_m,z_m,qw,qx,qy,qz,js_x,js_y,js_z,js_rx,js_ry,js_rz";

/// The CSV form: three `#` comment lines (format, guide, parameters), the header, key point
/// rows, sample rows. Numbers are written in Rust's shortest round-trip form, so a reader
/// that parses them as f64 gets the JSON's values bit for bit.
pub fn to_csv(e: &GuideExport) -> String {
    let mut out = String::with_capacity(200 * (e.samples.len() + e.key_points.len() + 4));
    // The name is the only free text: quotes, commas and line breaks stay out of the comment.
    let name: String = e
        .name
        .chars()
        .map(|c| if c.is_control() { ' ' } else { c })
        .collect();
    let _ = writeln!(out, "# {} {}", e.format, e.format_version);
    let _ = writeln!(out, "# guide {} version {} name {name:?}", e.id, e.version);
    let _ = writeln!(
        out,
        "# parameterization {} lever_arm_m {} s_max {} step_m {} quaternion_order {}",
        e.parameterization.as_str(),
        e.lever_arm_m,
        e.s_max,
        e.step_m,
        e.quaternion_order
    );
    let _ = writeln!(out, "{CSV_HEADER}");
    let mut row = |kind: &str, index: usize, s: f64, t: f64, p: &[f64], q: &[f64], j: &[f64]| {
        let _ = write!(out, "{kind},{index},{s},{t}");
        for x in p.iter().chain(q).chain(j) {
            let _ = write!(out, ",{x}");
        }
        out.push('\n');
    };
    for k in &e.key_points {
        row(
            "key_point",
            k.index,
            k.s,
            k.t,
            &k.position,
            &k.orientation,
            &k.jacobian,
        );
    }
    for (i, p) in e.samples.iter().enumerate() {
        row(
            "sample",
            i,
            p.s,
            p.t,
            &p.position,
            &p.orientation,
            &p.jacobian,
        );
    }
    out
}

/// The MCAP topics of an export (docs/export.md, "MCAP").
pub const MCAP_TOPICS: [&str; 3] = ["/guide", "/guide/scene", "/guide/poses"];

/// The MCAP form: one message on each of [`MCAP_TOPICS`], all JSON-encoded and stamped with
/// the version's creation time: `/guide` the whole [`GuideExport`] (schema
/// `vguide.GuideExport`), `/guide/scene` a `foxglove.SceneUpdate` (the path as a line strip,
/// the key points as spheres, frame `world`), `/guide/poses` a `foxglove.PosesInFrame` of the
/// samples. Chunked, zstd-compressed, with a summary, and a `vguide.guide_export` metadata
/// record with the parameters.
pub fn to_mcap(e: &GuideExport, created_at: &str) -> Result<Vec<u8>, mcap::McapError> {
    use crate::foxglove;
    use std::collections::BTreeMap;
    // The store writes RFC 3339; a time it cannot read is the epoch (the file stays valid).
    let ns =
        time::OffsetDateTime::parse(created_at, &time::format_description::well_known::Rfc3339)
            .map(|t| t.unix_timestamp_nanos().clamp(0, u64::MAX as i128) as u64)
            .unwrap_or(0);
    let opts = mcap::WriteOptions::new()
        .library(concat!("vguide ", env!("CARGO_PKG_VERSION")))
        .compression(Some(mcap::Compression::Zstd));
    let mut w = opts.create(std::io::Cursor::new(Vec::new()))?;
    let params: BTreeMap<String, String> = [
        ("id", e.id.to_string()),
        ("version", e.version.to_string()),
        ("name", e.name.clone()),
        ("parameterization", e.parameterization.as_str().to_string()),
        ("lever_arm_m", e.lever_arm_m.to_string()),
        ("s_max", e.s_max.to_string()),
        ("step_m", e.step_m.to_string()),
        ("quaternion_order", e.quaternion_order.clone()),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v))
    .collect();
    w.write_metadata(&mcap::records::Metadata {
        name: GUIDE_EXPORT_FORMAT.into(),
        metadata: params,
    })?;
    let positions: Vec<[f64; 3]> = e.samples.iter().map(|p| p.position).collect();
    let label = format!("guide {} v{}: {}", e.id, e.version, e.name);
    let scene = foxglove::scene_update(vec![foxglove::scene_entity(
        ns,
        "world",
        &format!("guide-{}-v{}", e.id, e.version),
        vec![foxglove::line_strip(
            &positions,
            0.004,
            [0.2, 0.6, 1.0, 1.0],
        )],
        e.key_points
            .iter()
            .map(|k| foxglove::sphere(&k.position, 0.012, [1.0, 0.6, 0.1, 1.0]))
            .collect(),
        &[("label", label)],
    )]);
    let poses = foxglove::poses_in_frame(
        ns,
        "world",
        e.samples
            .iter()
            .map(|p| foxglove::pose(&p.position, &p.orientation))
            .collect(),
    );
    let guide = serde_json::to_value(e).map_err(std::io::Error::other)?;
    let messages = [
        (
            MCAP_TOPICS[0],
            "vguide.GuideExport",
            guide_export_schema(),
            guide,
        ),
        (
            MCAP_TOPICS[1],
            "foxglove.SceneUpdate",
            foxglove::schema("foxglove.SceneUpdate"),
            scene,
        ),
        (
            MCAP_TOPICS[2],
            "foxglove.PosesInFrame",
            foxglove::schema("foxglove.PosesInFrame"),
            poses,
        ),
    ];
    for (topic, schema_name, schema, msg) in messages {
        let schema = serde_json::to_vec(&schema).map_err(std::io::Error::other)?;
        let schema_id = w.add_schema(schema_name, "jsonschema", &schema)?;
        let channel_id = w.add_channel(schema_id, topic, "json", &BTreeMap::new())?;
        let data = serde_json::to_vec(&msg).map_err(std::io::Error::other)?;
        let header = mcap::records::MessageHeader {
            channel_id,
            sequence: 0,
            log_time: ns,
            publish_time: ns,
        };
        w.write_to_known_channel(&header, &data)?;
    }
    w.finish()?;
    Ok(w.into_inner().into_inner())
}

/// JSON Schema of [`GuideExport`] as it is written on the `/guide` channel.
fn guide_export_schema() -> Option<serde_json::Value> {
    use serde_json::json;
    let num = json!({ "type": "number" });
    let fixed = |n: usize| json!({ "type": "array", "items": num, "minItems": n, "maxItems": n });
    let point = |extra: &[(&str, serde_json::Value)]| {
        let mut props = json!({ "s": num, "t": num, "position": fixed(3),
            "orientation": fixed(4), "jacobian": fixed(6) });
        for (k, v) in extra {
            props[*k] = v.clone();
        }
        json!({ "type": "object", "properties": props,
                "required": ["s", "t", "position", "orientation", "jacobian"] })
    };
    Some(json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "vguide.GuideExport",
        "description": "A vguide guide version as dense samples and key points (docs/export.md). \
                        Quaternions [w, x, y, z]; J_s = [dp/ds; ω/ds]; metres, radians.",
        "type": "object",
        "properties": {
            "format": { "const": GUIDE_EXPORT_FORMAT },
            "format_version": { "type": "integer" },
            "id": { "type": "integer" }, "version": { "type": "integer" },
            "name": { "type": "string" },
            "parameterization": { "enum": ["arc_length", "chord"] },
            "lever_arm_m": num, "s_max": num, "step_m": num,
            "quaternion_order": { "const": "wxyz" },
            "key_points": { "type": "array",
                            "items": point(&[("index", json!({ "type": "integer" }))]) },
            "samples": { "type": "array", "items": point(&[]) },
        },
        "required": ["format", "format_version", "id", "version", "name", "parameterization",
                     "lever_arm_m", "s_max", "step_m", "quaternion_order", "key_points",
                     "samples"],
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn s_values_end_at_s_max_with_the_step_between() {
        let s = export_s_values(0.1, 0.03).unwrap();
        assert_eq!(s.len(), 5);
        assert_eq!(s[0], 0.0);
        assert!((s[3] - 0.09).abs() < 1e-15);
        assert_eq!(*s.last().unwrap(), 0.1);
        // An exact multiple: no sliver interval at the end.
        let s = export_s_values(0.3, 0.1).unwrap();
        assert_eq!(s.len(), 4, "{s:?}");
        assert_eq!(*s.last().unwrap(), 0.3);
        // A step longer than the guide: the two ends.
        assert_eq!(export_s_values(0.05, 0.5).unwrap(), vec![0.0, 0.05]);
    }

    #[test]
    fn bad_steps_name_the_field() {
        for step in [0.0, -1.0, f64::NAN, f64::INFINITY, 5e-5, 1.5] {
            let e = export_s_values(1.0, step).unwrap_err();
            assert!(
                matches!(&e, GuidesError::InvalidInput { field, .. } if field == "step_m"),
                "{step}: {e}"
            );
        }
        // 100 m at 0.1 mm: a million samples.
        assert!(export_s_values(100.0, 1e-4).is_err());
        assert!(export_s_values(9.0, 1e-4).is_ok());
    }
}
