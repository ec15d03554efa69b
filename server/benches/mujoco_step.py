#!/usr/bin/env python3
"""Times MuJoCo's mj_step on a URDF arm, for the README's ratio against
`cargo bench -p vguide-server --bench tick` (tick/full, tick/rapier_step).

    python3 server/benches/mujoco_step.py                      # vguide's ur5e.urdf, as before
    python3 server/benches/mujoco_step.py --robot panda        # example-robot-data, from target/robot-data/
    python3 server/benches/mujoco_step.py --urdf PATH [--tip LINK] [--armature-json FILE] [--q0 Q1 ... Qn]
    python3 server/benches/mujoco_step.py --robot ur10 --check server/tests/fixtures/pinocchio_ur10.json

Same model as vguide's: the arm is read with the rules of server/tests/fixtures/urdf_chain.py
(docs/robots.md): chain root -> tip, joints off the chain locked (turned into fixed joints at
their lock value before MuJoCo sees the file), fixed subtrees kept as welded bodies. Only
inertials are kept: <visual>/<collision> are stripped (MuJoCo cannot read DAE meshes, and there
are no contacts anyway), as are <mimic>, <transmission> and <gazebo>. Armature per joint from
<vguide_drive armature=.../> (ur5e: 0.1 kg·m²), or --armature-json (an object {joint: kg·m²} or a
list in chain order), else 0. No joint damping, gravity -z, dt = 1 ms, contacts disabled.
--check FILE compares MuJoCo's mass matrix and gravity torques with a gen_robots.py /
gen_pinocchio.py fixture (armature subtracted) before timing.
Requires: pip install mujoco (and numpy)."""
import argparse
import json
import math
import os
import sys
import time
import xml.etree.ElementTree as ET

import mujoco
import numpy as np

root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(root, "server", "tests", "fixtures"))
import urdf_chain  # noqa: E402

DEFAULT_URDF = os.path.join(root, "server", "robots", "ur5e.urdf")
UR5E_HOME_Q = [0, -np.pi / 2, np.pi / 2, -np.pi / 2, -np.pi / 2, 0]
# Where `cargo xtask test` / gen_robots.py unpack example-robot-data 6.0.0.
ERD = os.path.join(root, "target", "robot-data", "example-robot-data-6.0.0",
                   "cmeel.prefix", "share", "example-robot-data", "robots")
ROBOTS = {
    "ur5e": (DEFAULT_URDF, "tool0"),
    "panda": (os.path.join(ERD, "panda_description", "urdf", "panda.urdf"), "panda_hand_tcp"),
    "ur10": (os.path.join(ERD, "ur_description", "urdf", "ur10_robot.urdf"), "tool0"),
}


def rot(axis, angle):
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k


def rpy_matrix(rpy):
    r, p, y = rpy
    return rot((0, 0, 1), y) @ rot((0, 1, 0), p) @ rot((1, 0, 0), r)


def matrix_rpy(m):
    """URDF rpy (R = Rz(y)·Ry(p)·Rx(r)) of a rotation matrix."""
    p = math.asin(max(-1.0, min(1.0, -m[2, 0])))
    if abs(m[2, 0]) < 1 - 1e-12:
        return math.atan2(m[2, 1], m[2, 2]), p, math.atan2(m[1, 0], m[0, 0])
    return 0.0, p, math.atan2(-m[0, 1], m[1, 1])


def prepare(urdf_path, tip):
    """The URDF text MuJoCo loads, the chain, and the armature from <vguide_drive>."""
    tree = ET.parse(urdf_path)
    robot = tree.getroot()
    u = urdf_chain.parse(urdf_path)
    ch = urdf_chain.chain(u, tip)
    for tag in ("transmission", "gazebo"):
        for e in robot.findall(tag):
            robot.remove(e)
    for link in robot.findall("link"):
        for tag in ("visual", "collision"):
            for e in link.findall(tag):
                link.remove(e)
    armature = {}
    locked = {j.name: (j, v) for j, v in ch.locked}
    for j in robot.findall("joint"):
        drive = j.find("vguide_drive")
        if drive is not None and drive.get("armature") is not None:
            armature[j.get("name")] = float(drive.get("armature"))
        for tag in ("vguide_drive", "mimic", "safety_controller"):
            for e in j.findall(tag):
                j.remove(e)
        if j.get("name") in locked:
            uj, v = locked[j.get("name")]
            # Bake the lock value into the origin: origin · motion(v), then make it fixed.
            r = rpy_matrix(uj.rpy)
            t = np.asarray(uj.xyz, float)
            axis = np.asarray(uj.axis, float) / np.linalg.norm(uj.axis)
            if uj.type == "prismatic":
                t = t + r @ (axis * v)
            else:
                r = r @ rot(axis, v)
            o = j.find("origin")
            if o is None:
                o = ET.SubElement(j, "origin")
            o.set("xyz", " ".join(repr(float(x)) for x in t))
            o.set("rpy", " ".join(repr(float(x)) for x in matrix_rpy(r)))
            j.set("type", "fixed")
            for tag in ("axis", "limit", "dynamics", "calibration"):
                for e in j.findall(tag):
                    j.remove(e)
    mj = ET.SubElement(robot, "mujoco")
    ET.SubElement(mj, "compiler", {"discardvisual": "true", "fusestatic": "false", "balanceinertia": "false"})
    return ET.tostring(robot, encoding="unicode"), ch, armature


def main():
    ap = argparse.ArgumentParser(description="Time MuJoCo's mj_step on a URDF arm.")
    ap.add_argument("--robot", choices=sorted(ROBOTS), help="a known URDF (ur5e = default)")
    ap.add_argument("--urdf", help="path of a URDF (overrides --robot)")
    ap.add_argument("--tip", help="tip link (default: the urdf_chain rule)")
    ap.add_argument("--armature-json", help="{joint: kg·m²} or a list in chain order")
    ap.add_argument("--q0", type=float, nargs="+", help="initial joint angles, rad (default: ur5e home, else 0 clipped into the limits)")
    ap.add_argument("--check", help="fixture JSON to compare M(q) and g(q) with")
    ap.add_argument("--bench-json", help="target/robot-data/bench-NAME.json written by the tick "
                    "bench: vguide's armature, joint friction and damping, and home q0")
    args = ap.parse_args()
    bench = None
    if args.bench_json:
        with open(args.bench_json, encoding="utf-8") as fh:
            bench = json.load(fh)

    urdf, tip = ROBOTS[args.robot or "ur5e"]
    if args.urdf:
        urdf, tip = args.urdf, None
    tip = args.tip or tip
    if not os.path.exists(urdf):
        sys.exit(f"{urdf} is missing: run `cargo xtask test` or server/tests/fixtures/gen_robots.py "
                 "to fetch example-robot-data into target/robot-data/")
    xml, ch, armature = prepare(urdf, tip)
    names = [j.name for j in ch.joints]
    n = len(names)
    if args.armature_json:
        with open(args.armature_json, encoding="utf-8") as fh:
            a = json.load(fh)
        armature = dict(zip(names, a)) if isinstance(a, list) else a

    model = mujoco.MjModel.from_xml_string(xml)
    model.opt.timestep = 1e-3
    model.opt.gravity[:] = [0, 0, -9.81]
    model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    mj_names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, i) for i in range(model.njnt)]
    assert mj_names == names and model.nv == n, (mj_names, names)
    if bench:
        armature = dict(zip(names, bench["armature"]))
    arm = np.array([armature.get(nm, 0.0) for nm in names])
    for i in range(model.njnt):
        model.dof_armature[model.jnt_dofadr[i]] = arm[i]
        model.dof_damping[model.jnt_dofadr[i]] = bench["damping"][i] if bench else 0.0
        # vguide's Coulomb friction is an implicit per-DoF row, as MuJoCo's frictionloss.
        model.dof_frictionloss[model.jnt_dofadr[i]] = bench["friction"][i] if bench else 0.0
    data = mujoco.MjData(model)

    if args.check:
        with open(args.check, encoding="utf-8") as fh:
            fx = json.load(fh)
        worst_m = worst_g = 0.0
        mfull = np.zeros((n, n))
        for s in fx["samples"]:
            q = s.get("q_rad", s.get("q"))
            data.qpos[:] = q
            data.qvel[:] = 0
            mujoco.mj_forward(model, data)
            mujoco.mj_fullM(model, data, mfull)
            m_ref = np.array(s.get("mass_matrix_kg_m2", s.get("mass_matrix"))).reshape(n, n)
            if "armature" in fx:  # gen_pinocchio.py fixtures include it; MuJoCo adds arm
                m_ref = m_ref - np.diag(fx["armature"])
            g_ref = np.array(s.get("gravity_torque_n_m", s.get("gravity_torque")))
            worst_m = max(worst_m, np.abs(mfull - np.diag(arm) - m_ref).max())
            worst_g = max(worst_g, np.abs(data.qfrc_bias - g_ref).max())
        print(f"check vs {os.path.basename(args.check)}: max |ΔM| {worst_m:.1e} kg·m², max |Δg| {worst_g:.1e} N·m")

    if args.q0:
        q0 = np.array(args.q0)
    elif bench:
        q0 = np.array(bench["q0"])
    elif os.path.abspath(urdf) == DEFAULT_URDF:
        q0 = np.array(UR5E_HOME_Q)
    else:
        q0 = np.clip(np.zeros(n), [j.lower for j in ch.joints], [j.upper for j in ch.joints])
    if len(q0) != n:
        sys.exit(f"--q0 needs {n} values")
    data.qpos[:] = q0
    data.qvel[:] = np.resize([0.05, -0.02, 0.03, 0.01, 0.0, 0.02, -0.01], n)
    for _ in range(1000):
        mujoco.mj_step(model, data)

    def timed(step):
        samples = []
        for _ in range(50):
            t0 = time.perf_counter_ns()
            step()
            samples.append((time.perf_counter_ns() - t0) / 1000)
        return np.median(samples) / 1000, np.percentile(samples, 10) / 1000, np.percentile(samples, 90) / 1000

    def python_loop():
        for _ in range(1000):
            mujoco.mj_step(model, data)

    # nstep=1000 runs the loop in C: no Python call per step.
    in_c = timed(lambda: mujoco.mj_step(model, data, nstep=1000))
    per_call = timed(python_loop)
    label = os.path.basename(urdf)
    print(f"mujoco {mujoco.__version__} {label}: {model.nv} dof, mj_step median {in_c[0]:.2f} us "
          f"(p10 {in_c[1]:.2f}, p90 {in_c[2]:.2f}); with a Python call per step {per_call[0]:.2f} us")


if __name__ == "__main__":
    main()
