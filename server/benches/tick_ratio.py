#!/usr/bin/env python3
"""The tick against MuJoCo's mj_step, every robot, both sides at their best, in one run.

    target/venv-mujoco/bin/python server/benches/tick_ratio.py [--reps 5]

Each repetition runs vguide's criterion tick bench (tick/full and tick/rapier_step for every
robot it knows, `cargo bench -p vguide-server --bench tick`) and then mujoco_step.py for each
robot on the same model (target/robot-data/bench-NAME.json, written by the tick bench). The
machine is noisy from minute to minute, so the two sides alternate and each keeps its best
median over the repetitions. Prints one table (markdown) for the README.
Requires: the mujoco venv (`cargo xtask test` makes target/venv-mujoco), example-robot-data
(`cargo xtask robot-data`) for panda and ur10."""
import argparse
import os
import re
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
ROBOTS = ["ur5e", "panda", "ur10"]
UNIT_US = {"ns": 1e-3, "µs": 1.0, "us": 1.0, "ms": 1e3}


def run_tick_bench():
    """Criterion medians (µs) by id, e.g. {'tick/full': 10.4, 'tick/full/panda': 13.1}."""
    out = subprocess.run(
        ["cargo", "bench", "-q", "-p", "vguide-server", "--bench", "tick", "--",
         "--noplot", "full|rapier_step"],
        cwd=ROOT, check=True, capture_output=True, text=True).stdout
    medians = {}
    for m in re.finditer(r"^(tick/\S+)\s+time:\s+\[\S+ \S+ (\S+) (\S+) \S+ \S+\]", out, re.M):
        medians[m.group(1)] = float(m.group(2)) * UNIT_US[m.group(3)]
    return medians


def run_mujoco(robot):
    """mj_step median (µs, the C loop) on the same model as the tick bench."""
    bench_json = os.path.join(ROOT, "target", "robot-data", f"bench-{robot}.json")
    out = subprocess.run(
        [sys.executable, os.path.join(ROOT, "server", "benches", "mujoco_step.py"),
         "--robot", robot, "--bench-json", bench_json],
        cwd=ROOT, check=True, capture_output=True, text=True).stdout
    return float(re.search(r"mj_step median (\S+) us", out).group(1))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=5)
    args = ap.parse_args()
    runs = {}

    def keep(key, value):
        runs.setdefault(key, []).append(value)

    for rep in range(args.reps):
        ticks = run_tick_bench()
        for robot in ROBOTS:
            suffix = "" if robot == "ur5e" else f"/{robot}"
            if f"tick/full{suffix}" not in ticks:
                continue
            keep((robot, "full"), ticks[f"tick/full{suffix}"])
            keep((robot, "rapier"), ticks[f"tick/rapier_step{suffix}"])
            keep((robot, "mujoco"), run_mujoco(robot))
        print(f"repetition {rep + 1}/{args.reps}: " + ", ".join(
            f"{r} {runs[(r, 'full')][-1]:.2f}/{runs[(r, 'mujoco')][-1]:.2f} µs"
            for r in ROBOTS if (r, "full") in runs), file=sys.stderr)

    robots = [r for r in ROBOTS if (r, "full") in runs]
    print("| | " + " | ".join(robots) + " |")
    print("|---|" + "---|" * len(robots))
    rows = [("full tick, best median", "full"), ("Rapier step alone, best median", "rapier"),
            ("MuJoCo `mj_step`, best median", "mujoco")]
    for label, key in rows:
        print(f"| {label} | " + " | ".join(f"{min(runs[(r, key)]):.2f} µs" for r in robots) + " |")
    print("| tick / `mj_step` | " + " | ".join(
        f"{min(runs[(r, 'full')]) / min(runs[(r, 'mujoco')]):.2f}×" for r in robots) + " |")
    print("| Rapier step / `mj_step` | " + " | ".join(
        f"{min(runs[(r, 'rapier')]) / min(runs[(r, 'mujoco')]):.2f}×" for r in robots) + " |")
    print("| spread over the repetitions (tick; MuJoCo) | " + " | ".join(
        f"{min(runs[(r, 'full')]):.1f}–{max(runs[(r, 'full')]):.1f}; "
        f"{min(runs[(r, 'mujoco')]):.1f}–{max(runs[(r, 'mujoco')]):.1f} µs" for r in robots) + " |")


if __name__ == "__main__":
    main()
