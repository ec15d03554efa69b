#!/usr/bin/env python3
"""Writes the seed corpora fuzz/seeds/<target>/ from the repo's fixtures (docs/fuzzing.md).

Guides: the xspline golden cases (shared/tests/golden/golden.json), the issue-12 stationary
guide, the fuzz fixture's arc, edge cases. URDFs: the bundled arms (server/robots/) without
comments, and small variants. WebSocket: one message of each kind. REST: a route selector
byte, an index byte, then a body (docs/fuzzing.md "Input formats").
Run from the repo root: python3 fuzz/make_seeds.py
"""

import json
import math
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SEEDS = ROOT / "fuzz" / "seeds"
DOWN = [0, 1, 0, 0]


def write(target, name, data):
    d = SEEDS / target
    d.mkdir(parents=True, exist_ok=True)
    if isinstance(data, str):
        data = data.encode()
    (d / name).write_bytes(data)


def kp(p, q=DOWN):
    return {"position": p, "orientation": q}


def guides():
    golden = json.loads((ROOT / "shared/tests/golden/golden.json").read_text())
    out = {}
    for case in golden["xspline_chord"]:
        for param in ("chord", "arc_length"):
            out[f"golden_{case['name']}_{param}"] = {
                "key_points": case["key_points"],
                "lever_arm_m": case["lever_arm_m"],
                "parameterization": param,
            }
    # Issue 12 item 1: Akima's end rule gives dp/dt = 0 at t = 0.
    xs = [0, 0.03125, 0.125, 0.15625, 0.28125, 0.3125]
    for param in ("chord", "arc_length"):
        out[f"issue12_stationary_{param}"] = {
            "key_points": [kp([0.25 + x, 0.125, 0.5]) for x in xs],
            "parameterization": param,
        }
    arc = json.loads(
        '[{"position":[0.4,-0.2,0.3],"orientation":[0,1,0,0]},'
        '{"position":[0.45,-0.05,0.32],"orientation":[0,1,0,0]},'
        '{"position":[0.45,0.1,0.35],"orientation":[0,0.9238795325112867,0.3826834323650898,0]},'
        '{"position":[0.4,0.25,0.3],"orientation":[0,0.7071067811865476,0.7071067811865476,0]}]'
    )
    out["fixture_arc"] = {"key_points": arc}
    out["two_points"] = {"key_points": [kp([0, 0, 0]), kp([0.1, 0, 0])]}
    out["pure_rotation"] = {
        "key_points": [kp([0.3, 0, 0.3], [1, 0, 0, 0]), kp([0.3, 0, 0.3], DOWN)],
        "lever_arm_m": 0.05,
    }
    out["sign_flip"] = {
        "key_points": [kp([0, 0, 0], [1, 0, 0, 0]), kp([0.1, 0, 0], [-1, 0, 0, 0]),
                       kp([0.2, 0, 0], [0.7071067811865476, 0.7071067811865476, 0, 0])]
    }
    out["tiny_spacing"] = {"key_points": [kp([1e-8 * i, 0, 0]) for i in range(5)]}
    out["large_coordinates"] = {"key_points": [kp([1e6 + i, -1e6, 1e6]) for i in range(4)]}
    out["zigzag_chord"] = {
        "key_points": [kp([0.05 * i, 0.05 * (i % 2), 0.3]) for i in range(8)],
        "parameterization": "chord", "lever_arm_m": 1.0,
    }
    out["helix"] = {
        "key_points": [kp([0.3 * math.cos(a), 0.3 * math.sin(a), 0.02 * i],
                          [math.cos(a / 2), 0, 0, math.sin(a / 2)])
                       for i, a in enumerate(x * 0.4 for x in range(12))]
    }
    out["coincident"] = {"key_points": [kp([0, 0, 0]), kp([0, 0, 0])]}
    out["one_point"] = {"key_points": [kp([0, 0, 0])]}
    out["not_unit"] = {"key_points": [kp([0, 0, 0], [2, 0, 0, 0]), kp([1, 0, 0])]}
    out["bad_lever_arm"] = {"key_points": [kp([0, 0, 0]), kp([1, 0, 0])], "lever_arm_m": 0}
    for name, g in out.items():
        write("guide", f"{name}.json", json.dumps(g))
    # With control bytes after the JSON (see fuzz-targets/src/guide.rs).
    write("guide", "fixture_arc_ctl.bin", json.dumps(out["fixture_arc"]).encode()
          + bytes(range(7, 250, 3)))
    write("guide", "helix_ctl.bin", json.dumps(out["helix"]).encode() + bytes([255, 1] * 40))


def strip_comments(xml):
    xml = re.sub(r"<!--.*?-->", "", xml, flags=re.S)
    return "\n".join(line for line in xml.splitlines() if line.strip()) + "\n"


def chain_urdf(n, joint_type="revolute", armature=False, tool=True, extra=""):
    links = ['<link name="base"/>']
    joints = []
    for i in range(n):
        links.append(
            f'<link name="l{i}"><inertial><origin xyz="0 0 0.05" rpy="0 0 0"/>'
            f'<mass value="{2.0 - 0.2 * i}"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" '
            f'iyz="0" izz="0.005"/></inertial></link>')
        parent = "base" if i == 0 else f"l{i - 1}"
        axis = ["0 0 1", "0 1 0", "1 0 0"][i % 3]
        limit = '<limit lower="-3" upper="3" effort="50" velocity="3"/>'
        drive = '<vguide_drive armature="0.1"/>' if armature else ""
        joints.append(
            f'<joint name="j{i}" type="{joint_type}"><parent link="{parent}"/>'
            f'<child link="l{i}"/><origin xyz="0 0 0.1" rpy="0 0 0"/><axis xyz="{axis}"/>'
            f'{limit}{drive}</joint>')
    if tool:
        links.append('<link name="tool0"/>')
        joints.append(f'<joint name="tool" type="fixed"><parent link="l{n - 1}"/>'
                      '<child link="tool0"/><origin xyz="0 0 0.05" rpy="0 0 0"/></joint>')
    return f'<robot name="chain{n}">' + "".join(links + joints) + extra + "</robot>\n"


def urdfs():
    for f in sorted((ROOT / "server/robots").glob("*.urdf")):
        write("urdf", f.name, strip_comments(f.read_text()))
    write("urdf", "chain6.urdf", chain_urdf(6))
    write("urdf", "chain7.urdf", chain_urdf(7))
    write("urdf", "chain6_continuous.urdf", chain_urdf(6, "continuous"))
    write("urdf", "chain6_armature.urdf", chain_urdf(6, armature=True))
    write("urdf", "chain6_no_tool.urdf", chain_urdf(6, tool=False))
    write("urdf", "chain5.urdf", chain_urdf(5))
    write("urdf", "chain8.urdf", chain_urdf(8))
    finger = ('<link name="finger"><inertial><mass value="0.1"/><inertia ixx="1e-4" ixy="0" '
              'ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial></link>'
              '<joint name="f" type="prismatic"><parent link="l5"/><child link="finger"/>'
              '<axis xyz="0 1 0"/><limit lower="0.01" upper="0.04" effort="20" velocity="0.2"/>'
              '</joint>')
    write("urdf", "chain6_locked_prismatic.urdf", chain_urdf(6, extra=finger))
    write("urdf", "not_xml.urdf", "<robot name='x'><link name='a'>")


def ws():
    msgs = {
        "auth": {"type": "auth", "token": "0123456789abcdef"},
        "rate": {"type": "rate", "rate_hz": 50},
        "rate_bad": {"type": "rate", "rate_hz": 1e9},
        "hand": {"type": "hand", "hand_pose": {"position": [0.4, 0.0, 0.3]}},
        "hand_oriented": {"type": "hand", "hand_pose": {"position": [0.45, -0.05, 0.32],
                                                         "orientation": DOWN}},
        "hand_far": {"type": "hand", "hand_pose": {"position": [5, 5, 5]}},
        "hand_bad_quat": {"type": "hand", "hand_pose": {"position": [0.4, 0, 0.3],
                                                         "orientation": [0, 0, 0, 0]}},
        "wrench": {"type": "wrench", "wrench": [10, 0, 0, 0, 0, 0.5]},
        "wrench_big": {"type": "wrench", "wrench": [1e6, 0, 0, 0, 0, 0]},
        "release": {"type": "release"},
        "record": {"type": "record"},
        "record_pose": {"type": "record", "request": {"kind": "pose"}},
        "record_sampling": {"type": "record", "request": {"sample_period_s": 0.01}},
        "finish": {"type": "finish"},
        "finish_new": {"type": "finish", "request": {"name": "g", "new_guide": True,
                                                     "parameterization": "chord",
                                                     "lever_arm_m": 0.2}},
        "finish_refine": {"type": "finish", "request": {"alpha": 2.5,
                                                        "insert_threshold_m": 0.02}},
        "cancel": {"type": "cancel"},
        "stop_sampling": {"type": "stop_sampling"},
        "mode_free": {"type": "mode", "mode": "free"},
        "mode_guided": {"type": "mode", "mode": "guided"},
        "mode_soft": {"type": "mode", "mode": "soft"},
        "unknown_type": {"type": "jump"},
        "extra_field": {"type": "release", "x": 1},
    }
    for name, m in msgs.items():
        write("ws_message", f"{name}.json", json.dumps(m))
    write("ws_message", "not_json.txt", "{\"type\":")


ROUTES = ["POST /guides", "PUT key_points/{k}", "POST key_points", "DELETE key_points/{k}",
          "POST refine", "POST refine_orientation", "POST revert", "GET samples", "GET metrics",
          "POST /sessions", "PUT operator", "POST step", "PUT mode", "PUT guide", "PUT gains",
          "POST reset", "POST record", "POST record/finish", "POST record/cancel",
          "GET versions/{k}"]


def rest():
    arc = json.loads((SEEDS / "guide" / "fixture_arc.json").read_text())["key_points"]
    k = kp([0.42, 0.0, 0.33])
    bodies = [
        (0, 0, {"name": "seed", "key_points": arc}),
        (0, 0, {"name": "seed", "key_points": arc, "lever_arm_m": 0.2,
                "parameterization": "chord"}),
        (0, 0, {"name": "bad", "key_points": arc[:1]}),
        (1, 1, k),
        (1, 250, k),
        (2, 0, {"index": 2, "key_point": k}),
        (3, 1, None),
        (4, 0, {"portion": [kp([0.44, -0.04, 0.34]), kp([0.46, 0.08, 0.36])], "alpha_1": 2}),
        (5, 0, {"s": 0.1, "orientation": DOWN, "insert_threshold_m": 0.01}),
        (6, 0, {"version": 1}),
        (7, 0, "count=20&s=0.05"),
        (7, 0, "count=2"),
        (8, 0, "scenario=contour"),
        (9, 0, {"clock": "manual"}),
        (9, 0, {"guide_id": 1, "clock": "manual", "mode": "soft"}),
        (10, 0, {"hand_pose": {"position": [0.4, 0.0, 0.3], "orientation": DOWN}}),
        (10, 0, {"wrench": [5, 0, 0, 0, 0, 0]}),
        (10, 0, {}),
        (11, 0, {"ticks": 20}),
        (12, 0, {"mode": "guided"}),
        (13, 0, {"guide_id": 1}),
        (13, 0, {"guide_id": None}),
        (14, 0, {}),
        (15, 0, {}),
        (15, 0, {"q": [0, -1.57, 1.57, -1.57, -1.57, 0]}),
        (16, 0, None),
        (16, 0, {"sample_period_s": 0.005}),
        (17, 0, {"alpha": 3}),
        (18, 0, None),
        (19, 1, None),
        (0x40 | 0, 0, {"name": "no content type", "key_points": arc}),
        (0x60 | 10, 0, {"wrench": [1, 2, 3, 4, 5, 6]}),
        (0, 0, "[null, null]"),
    ]
    for i, (sel, idx, body) in enumerate(bodies):
        if body is None:
            raw = b""
        elif isinstance(body, str):
            raw = body.encode()
        else:
            raw = json.dumps(body).encode()
        route = ROUTES[sel & 0x1F].replace(" ", "_").replace("/", "_").replace("{k}", "k")
        write("rest", f"{i:02}_{route.strip('_')}.bin", bytes([sel, idx]) + raw)



if __name__ == "__main__":
    guides()
    urdfs()
    ws()
    rest()
    for t in sorted(SEEDS.iterdir()):
        print(t.name, len(list(t.iterdir())))
