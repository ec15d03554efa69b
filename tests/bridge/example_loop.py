#!/usr/bin/env python3
"""The tiny example loop of vguide's external-plant bridge (standard library only).

    python3 tests/bridge/example_loop.py --endpoint udp://127.0.0.1:P --token HEX \\
        --joints 6 --steps 200 [--q0 Q1 ... Qn] [--timeout-s 0.02]

The plant is trivial: per joint a unit-inertia double integrator with viscous damping,
q'' = tau - 10 q' clipped to +-50 rad/s^2, dt = 1 ms. Each step sends the state and applies
the command computed from it (a wrench command, or no command within --timeout-s, applies
zero torque: this plant has no kinematics to map a wrench). Steps are not paced to the wall
clock: the loop runs as fast as vguide answers. At the end one JSON line goes to stdout:
{"steps", "commands", "timeouts", "last_tick", "hold", "q"}.
"""

import argparse
import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from vguide_bridge import MAX_JOINTS, BridgeClient  # noqa: E402

DT_S = 1e-3
DAMPING_PER_S = 10.0
MAX_ACCEL_RAD_PER_S2 = 50.0


def step(q_rad: list, dq_rad_per_s: list, tau_n_m: list) -> None:
    """One semi-implicit Euler step of the plant, in place."""
    for i, tau in enumerate(tau_n_m):
        accel = tau - DAMPING_PER_S * dq_rad_per_s[i]
        accel = max(-MAX_ACCEL_RAD_PER_S2, min(MAX_ACCEL_RAD_PER_S2, accel))
        dq_rad_per_s[i] += accel * DT_S
        q_rad[i] += dq_rad_per_s[i] * DT_S


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--endpoint", required=True, help="udp://HOST:PORT of the session's bridge")
    ap.add_argument("--token", required=True, help="the session's bridge token, 64 hex digits")
    ap.add_argument("--joints", type=int, default=6, choices=range(1, MAX_JOINTS + 1))
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--q0", type=float, nargs="+", help="initial joint angles, rad (default 0)")
    ap.add_argument("--timeout-s", type=float, default=0.02, help="wait per command")
    args = ap.parse_args()
    q_rad = list(args.q0) if args.q0 else [0.0] * args.joints
    if len(q_rad) != args.joints:
        sys.exit(f"--q0 needs {args.joints} values")
    dq_rad_per_s = [0.0] * args.joints

    commands = timeouts = 0
    last = None
    with BridgeClient(args.endpoint, args.token) as client:
        for _ in range(args.steps):
            try:
                last = client.exchange(q_rad, dq_rad_per_s, timeout_s=args.timeout_s)
                commands += 1
                tau_n_m = last.tau  # zeros in a wrench command
            except TimeoutError:
                timeouts += 1
                tau_n_m = [0.0] * args.joints
            step(q_rad, dq_rad_per_s, tau_n_m)

    print(json.dumps({
        "steps": args.steps,
        "commands": commands,
        "timeouts": timeouts,
        "last_tick": last.tick if last else None,
        "hold": last.hold if last else False,
        "q": q_rad,
    }))


if __name__ == "__main__":
    main()
