#!/usr/bin/env python3
"""MuJoCo as vguide's external robot: steps a URDF arm in MuJoCo and exchanges its state for
vguide's command each step over the bridge (docs/bridge.md, vguide_bridge.py).

    python mujoco_plant.py --endpoint udp://127.0.0.1:P --token HEX --server http://127.0.0.1:PORT \\
        --robot NAME --urdf PATH [--tip LINK] [--q0 Q1 ... Qn] [--clock lockstep|realtime] \\
        [--max-steps N] [--exit-after-idle-s 5] [--steps-from-stdin]
    python mujoco_plant.py --selftest --urdf PATH [--tip LINK] [--q0 ...]     # no network

The model is vguide's own: the URDF is prepared by server/benches/mujoco_step.py's `prepare`
(the chain rules of docs/robots.md, locked joints baked in), dt = 1 ms, gravity -z 9.81 m/s²,
no contacts, and each joint's armature, damping and Coulomb friction are the ones the server
reports for the robot (`GET /api/v1/robots/{NAME}`), so both engines simulate the same arm
(the friction constraint made as hard as the step allows, as Rapier's is).
It starts at --q0, else the robot's home_q, at rest.

Each step applies the newest command: a joint-torque command as joint forces; a wrench
command as the plant's own gravity/Coriolis compensation (qfrc_bias) plus the guide's wrench
at tool_point_m on the tool body (as a robot's wrench mode would); in both, the virtual
hand's wrench at tool_point_m too (a simulated plant applies the hand: that is how a browser
drag moves this arm). The arm does not move before its first command (brakes on).

--clock lockstep (default): send the state, wait up to 0.5 s for the command computed from it
(on a timeout resend the state under a new seq), apply, step: the simulation runs at the
speed vguide answers. --clock realtime: 1 kHz absolute deadlines; each step sends the state,
applies the newest command received so far and steps (a step without a new command counts as
a timeout). --steps-from-stdin: lockstep on request, "N" per line on stdin runs N steps and
answers {"steps": N, "tick": T} on stdout (tests step it as they step a manual clock).

Ends on SIGTERM/SIGINT, after --max-steps, or when no command came for --exit-after-idle-s
(the session ended), printing one JSON line to stdout:
{"steps", "commands", "timeouts", "holds", "steps_per_s", "tool_body", "q"} (steps_per_s
between the first and the last command).
Requires mujoco and numpy (cargo xtask test installs them into target/venv-mujoco)."""

import argparse
import json
import os
import signal
import sys
import time
import urllib.request

import mujoco
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
sys.path[:0] = [HERE, os.path.join(ROOT, "server", "benches"), os.path.join(ROOT, "server", "tests", "fixtures")]
import urdf_chain  # noqa: E402
from mujoco_step import prepare  # noqa: E402
from vguide_bridge import CMD_WRENCH, BridgeClient, Command  # noqa: E402

DT_S = 1e-3
LOCKSTEP_TIMEOUT_S = 0.5
PROGRESS_EVERY_S = 10.0
SELFTEST_STEPS = 1000


class Plant:
    """The MuJoCo model and data of one arm, with its tool body."""

    def __init__(self, urdf_path: str, tip: str | None, joints: list):
        """`joints`: the server's joint objects in chain order (name, armature_kg_m2,
        damping_n_m_s_per_rad, friction_n_m); the tip defaults to the URDF chain rule."""
        xml, self.chain, _ = prepare(urdf_path, tip)
        self.urdf = urdf_chain.parse(urdf_path)
        model = mujoco.MjModel.from_xml_string(xml)
        model.opt.timestep = DT_S
        model.opt.gravity[:] = [0, 0, -9.81]
        model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
        mj_names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, i) for i in range(model.njnt)]
        names = [j["name"] for j in joints]
        if mj_names != names or model.nv != len(names):
            raise SystemExit(f"MuJoCo's joints {mj_names} are not the server's {names}")
        for i, j in enumerate(joints):
            dof = model.jnt_dofadr[i]
            model.dof_armature[dof] = j["armature_kg_m2"]
            model.dof_damping[dof] = j["damping_n_m_s_per_rad"]
            model.dof_frictionloss[dof] = j["friction_n_m"]
            # Dry friction as hard as the step allows (time constant 2·dt, MuJoCo's floor;
            # impedance near 1), like vguide's Rapier friction row. With MuJoCo's defaults
            # (20 ms, 0.9–0.95) the constraint is soft: a joint at rest creeps under torques
            # below the bound and a slowly moving one feels less than τ_c, so vguide's
            # friction compensation over-drives it (docs/bridge.md "Rapier and MuJoCo").
            model.dof_solref[dof] = [2 * DT_S, 1.0]
            model.dof_solimp[dof][:2] = [0.99, 0.999]
        self.model = model
        self.data = mujoco.MjData(model)
        self.n = model.nv
        self.tool_body, self.tool_body_id = self._tool_body()

    def _tool_body(self) -> tuple:
        """The body of the tip link, else (the URDF compiler merged it) its nearest ancestor
        that is a body; says on stderr which it took."""
        path = urdf_chain.path_joints(self.urdf, self.chain.tip)
        for link in [self.chain.tip] + [j.parent for j in reversed(path)]:
            body_id = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, link)
            if body_id >= 0:
                merged = "" if link == self.chain.tip else f" (tip link `{self.chain.tip}` was merged into it)"
                print(f"mujoco_plant: tool body `{link}`{merged}", file=sys.stderr)
                return link, body_id
        raise SystemExit(f"no MuJoCo body for `{self.chain.tip}` or its ancestors")

    def reset(self, q0_rad) -> None:
        """Puts the arm at `q0_rad`, at rest, its kinematics computed (the tool's position)."""
        if len(q0_rad) != self.n:
            raise SystemExit(f"--q0 needs {self.n} values")
        self.data.qpos[:] = q0_rad
        self.data.qvel[:] = 0
        mujoco.mj_forward(self.model, self.data)

    def step(self, cmd: Command) -> None:
        """One mj_step under `cmd` (see the module doc), split in two so that qfrc_bias is
        the current state's (mj_step1 computes it), not the one of the step before."""
        mujoco.mj_step1(self.model, self.data)
        self._apply(cmd)
        mujoco.mj_step2(self.model, self.data)

    def _apply(self, cmd: Command) -> None:
        """Sets qfrc_applied for one command."""
        data = self.data
        point_m = np.asarray(cmd.tool_point_m, float)
        if cmd.is_wrench:
            data.qfrc_applied[:] = data.qfrc_bias
            wrench = np.asarray(cmd.wrench, float)
            mujoco.mj_applyFT(self.model, data, wrench[:3], wrench[3:], point_m, self.tool_body_id,
                              data.qfrc_applied)
        else:
            data.qfrc_applied[:] = cmd.tau
        hand = np.asarray(cmd.hand_wrench, float)
        mujoco.mj_applyFT(self.model, data, hand[:3], hand[3:], point_m, self.tool_body_id, data.qfrc_applied)

    def q(self) -> list:
        return self.data.qpos.tolist()

    def dq(self) -> list:
        return self.data.qvel.tolist()


def fetch_robot(server_url: str, name: str) -> dict:
    """`GET {server}/api/v1/robots/{name}`."""
    url = f"{server_url.rstrip('/')}/api/v1/robots/{name}"
    with urllib.request.urlopen(url, timeout=10) as response:
        return json.load(response)


def warn_on_lock_mismatch(plant: Plant, locked_joints: list) -> None:
    """Says on stderr when the server holds an off-chain joint at another value than the
    chain rules gave mujoco_step.prepare (the two arms would differ there)."""
    ours = {j.name: v for j, v in plant.chain.locked}
    for name, value in locked_joints:
        if name not in ours or abs(ours[name] - value) > 1e-12:
            print(f"mujoco_plant: warning: the server locks `{name}` at {value}, "
                  f"MuJoCo at {ours.get(name)}", file=sys.stderr)


class Counters:
    """What the run reports, and when it last heard from vguide."""

    def __init__(self):
        self.steps = self.commands = self.timeouts = self.holds = 0
        self.last_command_s = self.last_progress_s = time.monotonic()
        self.first_command = self.last_command = None  # (time_s, steps) when one arrived

    def command(self, cmd: Command) -> None:
        self.commands += 1
        self.holds += cmd.hold
        self.last_command_s = time.monotonic()
        self.last_command = (self.last_command_s, self.steps)
        self.first_command = self.first_command or self.last_command

    def steps_per_s(self) -> float:
        """The simulation's rate between the first and the last command."""
        if self.first_command is None or self.last_command[0] <= self.first_command[0]:
            return 0.0
        (t0_s, steps0), (t1_s, steps1) = self.first_command, self.last_command
        return (steps1 - steps0) / (t1_s - t0_s)

    def idle_s(self) -> float:
        return time.monotonic() - self.last_command_s

    def progress(self) -> None:
        """A line on stderr every PROGRESS_EVERY_S."""
        now_s = time.monotonic()
        if now_s - self.last_progress_s >= PROGRESS_EVERY_S:
            self.last_progress_s = now_s
            print(f"mujoco_plant: {self.steps} steps, {self.commands} commands, "
                  f"{self.timeouts} timeouts, {self.holds} holds", file=sys.stderr)


def run_lockstep(plant: Plant, client: BridgeClient, args, counters: Counters, stop) -> None:
    """Send, wait for the command computed from that state, apply, step."""
    while not stop() and counters.steps < args.max_steps and counters.idle_s() < args.exit_after_idle_s:
        try:
            cmd = client.exchange(plant.q(), plant.dq(), timeout_s=LOCKSTEP_TIMEOUT_S)
        except TimeoutError:
            counters.timeouts += 1
            continue
        counters.command(cmd)
        plant.step(cmd)
        counters.steps += 1
        counters.progress()


def run_on_request(plant: Plant, client: BridgeClient, args, counters: Counters, stop) -> None:
    """Lockstep, but only when asked: each line "N" on stdin runs N lockstep steps, then
    one JSON line {"steps": N, "tick": the last command's tick} goes to stdout. A test drives
    the plant exactly as it steps a manual-clock session: deterministic, no wall-clock
    timing. Ends at EOF."""
    for line in sys.stdin:
        if stop():
            break
        n = int(line.strip() or 0)
        tick = None
        for _ in range(n):
            while True:
                try:
                    cmd = client.exchange(plant.q(), plant.dq(), timeout_s=LOCKSTEP_TIMEOUT_S)
                    break
                except TimeoutError:
                    counters.timeouts += 1
                    if stop():
                        return
            counters.command(cmd)
            plant.step(cmd)
            counters.steps += 1
            tick = cmd.tick
        print(json.dumps({"steps": n, "tick": tick}), flush=True)


def run_realtime(plant: Plant, client: BridgeClient, args, counters: Counters, stop) -> None:
    """Each 1 ms deadline: send the state, apply the newest command so far, step."""
    period_ns = round(DT_S * 1e9)
    deadline_ns = time.perf_counter_ns()
    cmd = None
    while not stop() and counters.steps < args.max_steps and counters.idle_s() < args.exit_after_idle_s:
        client.send_state(plant.q(), plant.dq())
        fresh = False
        while True:  # drain: keep the newest of what has arrived
            try:
                cmd = client.recv_command(0.0)
            except TimeoutError:
                break
            counters.command(cmd)
            fresh = True
        if not fresh:
            counters.timeouts += 1
        if cmd is not None:
            plant.step(cmd)
            counters.steps += 1
        counters.progress()
        deadline_ns += period_ns
        wait_ns = deadline_ns - time.perf_counter_ns()
        if wait_ns > 0:
            time.sleep(wait_ns / 1e9)


def selftest(args) -> None:
    """No network: armature 0.1 kg·m², no damping or friction; the arm held by its own
    gravity compensation (a wrench command with zero guide wrench and zero hand, through
    `Plant.step`) for SELFTEST_STEPS must not move; then a 10 N hand push along +x at the
    tool for 100 steps must move the tool along +x. Exits 1 when either fails."""
    names = [j.name for j in urdf_chain.chain(urdf_chain.parse(args.urdf), args.tip).joints]
    joints = [{"name": nm, "armature_kg_m2": 0.1, "damping_n_m_s_per_rad": 0.0, "friction_n_m": 0.0}
              for nm in names]
    plant = Plant(args.urdf, args.tip, joints)
    q0_rad = args.q0 or np.clip(np.zeros(plant.n), [j.lower for j in plant.chain.joints],
                                [j.upper for j in plant.chain.joints])
    plant.reset(q0_rad)
    tool_point_m = plant.data.xpos[plant.tool_body_id].tolist()
    gravity_only = Command(seq_echo=0, tick=0, n=plant.n, flags=CMD_WRENCH, tau=[0.0] * plant.n,
                   tool_point_m=tool_point_m)
    for _ in range(SELFTEST_STEPS):
        plant.step(gravity_only)
    max_delta_q_rad = float(np.abs(plant.data.qpos - q0_rad).max())
    push = Command(seq_echo=0, tick=0, n=plant.n, flags=CMD_WRENCH, tau=[0.0] * plant.n,
                   hand_wrench=[10.0, 0.0, 0.0, 0.0, 0.0, 0.0], tool_point_m=tool_point_m)
    for _ in range(100):
        push.tool_point_m = plant.data.xpos[plant.tool_body_id].tolist()
        plant.step(push)
    push_dx_m = plant.data.xpos[plant.tool_body_id][0] - tool_point_m[0]
    print(json.dumps({"selftest": os.path.basename(args.urdf), "tool_body": plant.tool_body,
                      "steps": SELFTEST_STEPS, "max_abs_delta_q_rad": max_delta_q_rad, "hand_push_dx_m": push_dx_m}))
    if max_delta_q_rad > 1e-9 or push_dx_m <= 0:
        sys.exit(1)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--endpoint", help="udp://HOST:PORT of the session's bridge")
    ap.add_argument("--token", help="the session's bridge token, 64 hex digits")
    ap.add_argument("--server", help="the server's base URL, http://HOST:PORT")
    ap.add_argument("--robot", help="the robot's name in the server's catalogue")
    ap.add_argument("--urdf", required=True, help="the robot's URDF (the one the server loaded)")
    ap.add_argument("--tip", help="tip link (default: the server's tip_link)")
    ap.add_argument("--q0", type=float, nargs="+", help="initial joint angles, rad (default: home_q)")
    ap.add_argument("--clock", choices=("lockstep", "realtime"), default="lockstep")
    ap.add_argument("--steps-from-stdin", action="store_true",
                    help="lockstep, N steps per line \"N\" read from stdin (answered with a JSON line)")
    ap.add_argument("--max-steps", type=int, default=sys.maxsize)
    ap.add_argument("--exit-after-idle-s", type=float, default=5.0,
                    help="end when no command came for this long")
    ap.add_argument("--robot-json", help="the robot's GET /api/v1/robots/{NAME} answer from a file "
                    "(instead of --server and --robot)")
    ap.add_argument("--selftest", action="store_true",
                    help="no network: check the model holds still under its own gravity compensation")
    args = ap.parse_args()
    if args.selftest:
        selftest(args)
        return
    needed = ("endpoint", "token") if args.robot_json else ("endpoint", "token", "server", "robot")
    missing = [f"--{a}" for a in needed if getattr(args, a) is None]
    if missing:
        ap.error(f"{', '.join(missing)} required (or --selftest)")

    if args.robot_json:
        with open(args.robot_json, encoding="utf-8") as fh:
            robot = json.load(fh)
    else:
        robot = fetch_robot(args.server, args.robot)
    plant = Plant(args.urdf, args.tip or robot["tip_link"], robot["joints"])
    warn_on_lock_mismatch(plant, robot["locked_joints"])
    plant.reset(args.q0 or robot["home_q"])

    stopping = []
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stopping.append(True))
    counters = Counters()
    run = run_realtime if args.clock == "realtime" else run_lockstep
    if args.steps_from_stdin:
        run = run_on_request
    with BridgeClient(args.endpoint, args.token) as client:
        run(plant, client, args, counters, stop=lambda: bool(stopping))
    print(json.dumps({
        "steps": counters.steps,
        "commands": counters.commands,
        "timeouts": counters.timeouts,
        "holds": counters.holds,
        "steps_per_s": counters.steps_per_s(),
        "tool_body": plant.tool_body,
        "q": plant.q(),
    }))


if __name__ == "__main__":
    main()
