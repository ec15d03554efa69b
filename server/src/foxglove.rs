//! Messages in Foxglove's well-known schemas, JSON-encoded, so Foxglove (and any reader of
//! its schemas) shows vguide's MCAP files with no plugin (docs/export.md, "MCAP").
//!
//! Foxglove recognizes a channel by its schema *name* (`foxglove.SceneUpdate`, …); the schema
//! data written beside it is a JSON Schema of the fields vguide fills, in vguide's words (the
//! fields, names and units follow Foxglove's published schema reference). Quaternions there
//! are `{x, y, z, w}` objects; everywhere else in vguide they are `[w, x, y, z]` arrays.

use serde_json::{Value, json};

/// `foxglove.Time` / `foxglove.Duration` from nanoseconds.
pub fn time(ns: u64) -> Value {
    json!({ "sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000 })
}

/// `foxglove.Vector3` / `foxglove.Point3`.
pub fn vector3(v: &[f64; 3]) -> Value {
    json!({ "x": v[0], "y": v[1], "z": v[2] })
}

/// `foxglove.Quaternion` from vguide's `[w, x, y, z]`.
pub fn quaternion(q_wxyz: &[f64; 4]) -> Value {
    json!({ "x": q_wxyz[1], "y": q_wxyz[2], "z": q_wxyz[3], "w": q_wxyz[0] })
}

/// `foxglove.Pose`.
pub fn pose(position: &[f64; 3], q_wxyz: &[f64; 4]) -> Value {
    json!({ "position": vector3(position), "orientation": quaternion(q_wxyz) })
}

/// `foxglove.Color`, components in 0 ‥ 1.
pub fn color(rgba: [f64; 4]) -> Value {
    json!({ "r": rgba[0], "g": rgba[1], "b": rgba[2], "a": rgba[3] })
}

/// The identity `foxglove.Pose`.
fn identity() -> Value {
    pose(&[0.0; 3], &[1.0, 0.0, 0.0, 0.0])
}

/// `foxglove.LinePrimitive` of type LINE_STRIP (0) through `points`, in the entity's frame.
pub fn line_strip(points: &[[f64; 3]], thickness_m: f64, rgba: [f64; 4]) -> Value {
    json!({
        "type": 0,
        "pose": identity(),
        "thickness": thickness_m,
        "scale_invariant": false,
        "points": points.iter().map(vector3).collect::<Vec<_>>(),
        "color": color(rgba),
        "colors": [],
        "indices": [],
    })
}

/// `foxglove.SpherePrimitive` of diameter `size_m`.
pub fn sphere(position: &[f64; 3], size_m: f64, rgba: [f64; 4]) -> Value {
    json!({
        "pose": pose(position, &[1.0, 0.0, 0.0, 0.0]),
        "size": vector3(&[size_m; 3]),
        "color": color(rgba),
    })
}

/// `foxglove.SceneEntity` with lines and spheres, shown until replaced (lifetime 0).
pub fn scene_entity(
    ns: u64,
    frame_id: &str,
    id: &str,
    lines: Vec<Value>,
    spheres: Vec<Value>,
    metadata: &[(&str, String)],
) -> Value {
    json!({
        "timestamp": time(ns),
        "frame_id": frame_id,
        "id": id,
        "lifetime": time(0),
        "frame_locked": false,
        "metadata": metadata
            .iter()
            .map(|(k, v)| json!({ "key": k, "value": v }))
            .collect::<Vec<_>>(),
        "arrows": [], "cubes": [], "spheres": spheres, "cylinders": [], "lines": lines,
        "triangles": [], "texts": [], "models": [],
    })
}

/// `foxglove.SceneUpdate` adding (or replacing) `entities`.
pub fn scene_update(entities: Vec<Value>) -> Value {
    json!({ "deletions": [], "entities": entities })
}

/// `foxglove.PosesInFrame`.
pub fn poses_in_frame(ns: u64, frame_id: &str, poses: Vec<Value>) -> Value {
    json!({ "timestamp": time(ns), "frame_id": frame_id, "poses": poses })
}

/// JSON Schemas (draft 2020-12) for the Foxglove messages above, by schema name.
pub fn schema(name: &str) -> Option<Value> {
    let num = json!({ "type": "number" });
    let time = json!({ "type": "object", "properties": {
        "sec": { "type": "integer", "minimum": 0 },
        "nsec": { "type": "integer", "minimum": 0, "maximum": 999_999_999 } },
        "required": ["sec", "nsec"] });
    let xyz = json!({ "type": "object",
        "properties": { "x": num, "y": num, "z": num }, "required": ["x", "y", "z"] });
    let quat = json!({ "type": "object",
        "properties": { "x": num, "y": num, "z": num, "w": num },
        "required": ["x", "y", "z", "w"] });
    let pose = json!({ "type": "object",
        "properties": { "position": xyz, "orientation": quat },
        "required": ["position", "orientation"] });
    let color = json!({ "type": "object",
        "properties": { "r": num, "g": num, "b": num, "a": num },
        "required": ["r", "g", "b", "a"] });
    let array = |items: &Value| json!({ "type": "array", "items": items });
    let line = json!({ "type": "object", "properties": {
        "type": { "type": "integer", "enum": [0, 1, 2] }, "pose": pose, "thickness": num,
        "scale_invariant": { "type": "boolean" }, "points": array(&xyz), "color": color,
        "colors": array(&color), "indices": array(&json!({ "type": "integer", "minimum": 0 })) },
        "required": ["type", "pose", "thickness", "scale_invariant", "points", "color", "colors",
                     "indices"] });
    let sphere = json!({ "type": "object",
        "properties": { "pose": pose, "size": xyz, "color": color },
        "required": ["pose", "size", "color"] });
    let kv = json!({ "type": "object",
        "properties": { "key": { "type": "string" }, "value": { "type": "string" } },
        "required": ["key", "value"] });
    let entity = json!({ "type": "object", "properties": {
        "timestamp": time, "frame_id": { "type": "string" }, "id": { "type": "string" },
        "lifetime": time, "frame_locked": { "type": "boolean" }, "metadata": array(&kv),
        "spheres": array(&sphere), "lines": array(&line) },
        "required": ["timestamp", "frame_id", "id", "lifetime", "frame_locked", "metadata"] });
    let doc = match name {
        "foxglove.SceneUpdate" => json!({ "type": "object", "properties": {
            "deletions": { "type": "array" }, "entities": array(&entity) },
            "required": ["deletions", "entities"] }),
        "foxglove.PosesInFrame" => json!({ "type": "object", "properties": {
            "timestamp": time, "frame_id": { "type": "string" }, "poses": array(&pose) },
            "required": ["timestamp", "frame_id", "poses"] }),
        _ => return None,
    };
    let mut doc = doc;
    doc["title"] = json!(name);
    doc["$schema"] = json!("https://json-schema.org/draft/2020-12/schema");
    Some(doc)
}
