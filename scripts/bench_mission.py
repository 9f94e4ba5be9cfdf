"""Mission speed: the Fig. 4 mission in lock-step over DDS, sim time per wall second.

    scripts/ros_env.sh .venv/bin/python scripts/bench_mission.py [--runs 3] [--make]

Runs scripts/run_mission.py ``--runs`` times and prints, per run, sim time, wall time of the
stepping (process start-up excluded: from the first odometry to the stop) and their ratio
against the target of 20x real time; with ``--make`` it also times the README's main command
(`make mission`) end to end, against the target of 30 s on a warm venv.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
TARGET_FACTOR = 20.0
TARGET_MAKE_S = 30.0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--scene", default="fig4")
    ap.add_argument("--make", action="store_true", help="also time `make mission` end to end")
    args = ap.parse_args(argv)
    factors = []
    print(f"{'run':>3} {'sim [s]':>8} {'stepping wall [s]':>18} {'start-up [s]':>13} {'x real time':>12} "
          f"{'solves':>7} {'steps':>6}")
    for i in range(args.runs):
        with tempfile.TemporaryDirectory() as tmp:
            proc = subprocess.run([sys.executable, REPO / "scripts" / "run_mission.py", "--scene", args.scene,
                                   "--out", tmp, "--quiet", "--no-plots"],
                                  capture_output=True, text=True, check=False)
            summary = json.loads((Path(tmp) / "summary.json").read_text())
        if proc.returncode != 0:
            print(f"run {i}: mission failed ({summary.get('reason')})\n{proc.stderr[-2000:]}")
            return 1
        factor = summary["sim_time_s"] / summary["wall_time_s"]
        factors.append(factor)
        print(f"{i:>3} {summary['sim_time_s']:>8.1f} {summary['wall_time_s']:>18.3f} "
              f"{summary['startup_s']:>13.2f} {factor:>12.1f} {summary['planner_solves']:>7} "
              f"{summary['steps']:>6}")
    median = statistics.median(factors)
    print(f"\nlock-step speed: median {median:.1f}x real time (target >= {TARGET_FACTOR:.0f}x: "
          f"{'met' if median >= TARGET_FACTOR else 'NOT met'}; ratio to target {median / TARGET_FACTOR:.2f})")
    if args.make:
        started = time.perf_counter()
        proc = subprocess.run(["make", "mission"], cwd=REPO, capture_output=True, text=True, check=False)
        elapsed = time.perf_counter() - started
        verdict = "met" if elapsed < TARGET_MAKE_S and proc.returncode == 0 else "NOT met"
        print(f"`make mission` end to end: {elapsed:.1f} s, exit {proc.returncode} "
              f"(target < {TARGET_MAKE_S:.0f} s: {verdict})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
