//! What a session recording writes per snapshot and per event (docs/recordings.md,
//! "Channels"): the JSON messages and the JSON Schemas of vguide's own channels. Foxglove's
//! messages come from [`crate::foxglove`].

use crate::foxglove;
use crate::rt::Snapshot;
use serde_json::{Value, json};
use vguide_shared::XSpline;
use vguide_shared::protocol::{GuideVersion, SessionState};
use vguide_shared::quat;

/// Topic, schema name and schema encoding of every channel, in the order they are added.
pub const CHANNELS: [(&str, &str); 5] = [
    ("/tf", "foxglove.FrameTransforms"),
    ("/guide", "foxglove.SceneUpdate"),
    ("/state", "vguide.SessionState"),
    ("/joint_states", "sensor_msgs/JointState"),
    ("/events", "vguide.Event"),
];

/// The fixed frame every transform hangs from.
pub const WORLD_FRAME: &str = "world";

/// `foxglove.FrameTransform` from `world`.
fn transform(ns: u64, child: &str, p: &[f64; 3], q_wxyz: &[f64; 4]) -> Value {
    json!({
        "timestamp": foxglove::time(ns),
        "parent_frame_id": WORLD_FRAME,
        "child_frame_id": child,
        "translation": foxglove::vector3(p),
        "rotation": foxglove::quaternion(q_wxyz),
    })
}

/// `/tf`: `link_1` ‥ `link_n` (the moving frame of joint i), `tool` (the TCP), `vm` (the
/// virtual mechanism's pose, while guided) and `hand` (the operator's hand, while held).
pub fn frame_transforms(ns: u64, snap: &Snapshot, dof: usize) -> Value {
    let mut tfs: Vec<Value> = snap.world_from_link[..dof]
        .iter()
        .enumerate()
        .map(|(i, t)| {
            let q = quat::to_wxyz(t.rotation.quaternion());
            transform(
                ns,
                &format!("link_{}", i + 1),
                &t.translation.vector.into(),
                &q,
            )
        })
        .collect();
    let tcp = &snap.world_from_tcp;
    tfs.push(transform(
        ns,
        "tool",
        &tcp.translation.vector.into(),
        &quat::to_wxyz(tcp.rotation.quaternion()),
    ));
    if let Some(vm) = &snap.vm {
        tfs.push(transform(
            ns,
            "vm",
            &vm.position.into(),
            &quat::to_wxyz(&vm.orientation),
        ));
    }
    if let Some(h) = &snap.hand {
        let q = h
            .orientation
            .unwrap_or(quat::to_wxyz(tcp.rotation.quaternion()));
        tfs.push(transform(ns, "hand", &h.position, &q));
    }
    json!({ "transforms": tfs })
}

/// `/joint_states`, shaped like ROS 2's `sensor_msgs/msg/JointState` (stamp `{sec, nanosec}`).
pub fn joint_state(ns: u64, names: &[String], state: &SessionState) -> Value {
    json!({
        "header": {
            "stamp": { "sec": ns / 1_000_000_000, "nanosec": ns % 1_000_000_000 },
            "frame_id": WORLD_FRAME,
        },
        "name": names,
        "position": state.q,
        "velocity": state.dq,
        "effort": [],
    })
}

/// `/guide`: the followed guide version as a scene entity `guide` (replacing the previous
/// one), or a deletion of it when the session detaches its guide.
pub fn guide_scene(ns: u64, guide: Option<&GuideVersion>) -> Value {
    let Some(g) = guide else {
        return json!({
            "deletions": [{ "timestamp": foxglove::time(ns), "type": 0, "id": "guide" }],
            "entities": [],
        });
    };
    // The path every 5 mm of s (or the key points, should the version not build).
    let path: Vec<[f64; 3]> = match XSpline::new(&g.spec()) {
        Ok(sp) => {
            let n = ((sp.s_max() / 0.005).ceil() as usize).clamp(2, 20_000);
            (0..=n)
                .map(|k| sp.pose(sp.s_max() * k as f64 / n as f64).0.into())
                .collect()
        }
        Err(_) => g.key_points.iter().map(|k| k.position).collect(),
    };
    let entity = foxglove::scene_entity(
        ns,
        WORLD_FRAME,
        "guide",
        vec![foxglove::line_strip(&path, 0.004, [0.2, 0.6, 1.0, 1.0])],
        g.key_points
            .iter()
            .map(|k| foxglove::sphere(&k.position, 0.012, [1.0, 0.6, 0.1, 1.0]))
            .collect(),
        &[
            ("guide_id", g.id.to_string()),
            ("version", g.version.to_string()),
            ("name", g.name.clone()),
        ],
    );
    foxglove::scene_update(vec![entity])
}

/// `/events`: `{type, tick, time_s, …}` — a WebSocket event of the session (`mode_changed`,
/// `guide_changed`, `recording_changed`, `fault`) or the recording's own `recording_started`
/// / `recording_stopped`.
pub fn event(tick: u64, time_s: f64, body: Value) -> Value {
    let mut e = body;
    if let Some(o) = e.as_object_mut() {
        o.insert("tick".into(), json!(tick));
        o.insert("time_s".into(), json!(time_s));
    }
    e
}

/// JSON Schemas of the channels that are not Foxglove's.
pub fn schema(name: &str) -> Option<Value> {
    let num = json!({ "type": "number" });
    let nums = json!({ "type": "array", "items": num });
    let doc = match name {
        "vguide.SessionState" => json!({
            "description": "A vguide session state: the REST `GET /api/v1/sessions/{id}` body \
                            (docs/architecture.md §6). Quaternions [w, x, y, z].",
            "type": "object",
            "properties": {
                "tick": { "type": "integer" }, "time_s": num, "mode": { "type": "string" },
                "q": nums, "dq": nums, "force": nums, "beta": num, "tool_twist": nums,
                "tool": { "type": "object" }, "vm": { "type": ["object", "null"] },
            },
            "required": ["tick", "time_s", "mode", "q", "dq", "tool", "force", "beta"],
        }),
        "sensor_msgs/JointState" => json!({
            "description": "ROS 2 sensor_msgs/msg/JointState as JSON: rad, rad/s.",
            "type": "object",
            "properties": {
                "header": { "type": "object", "properties": {
                    "stamp": { "type": "object", "properties": {
                        "sec": { "type": "integer" }, "nanosec": { "type": "integer" } },
                        "required": ["sec", "nanosec"] },
                    "frame_id": { "type": "string" } }, "required": ["stamp", "frame_id"] },
                "name": { "type": "array", "items": { "type": "string" } },
                "position": nums, "velocity": nums, "effort": nums,
            },
            "required": ["header", "name", "position", "velocity", "effort"],
        }),
        "vguide.Event" => json!({
            "description": "A session event: the WebSocket event (type-tagged) with the tick \
                            and session time it was recorded at.",
            "type": "object",
            "properties": { "type": { "type": "string" }, "tick": { "type": "integer" },
                            "time_s": num },
            "required": ["type", "tick", "time_s"],
        }),
        "foxglove.FrameTransforms" => {
            let xyz = json!({ "type": "object", "required": ["x", "y", "z"] });
            let q = json!({ "type": "object", "required": ["x", "y", "z", "w"] });
            json!({
                "type": "object",
                "properties": { "transforms": { "type": "array", "items": {
                    "type": "object",
                    "properties": { "timestamp": { "type": "object" },
                        "parent_frame_id": { "type": "string" },
                        "child_frame_id": { "type": "string" },
                        "translation": xyz, "rotation": q },
                    "required": ["timestamp", "parent_frame_id", "child_frame_id",
                                 "translation", "rotation"] } } },
                "required": ["transforms"],
            })
        }
        other => return foxglove::schema(other),
    };
    let mut doc = doc;
    doc["title"] = json!(name);
    doc["$schema"] = json!("https://json-schema.org/draft/2020-12/schema");
    Some(doc)
}
