#!/usr/bin/env python3
"""Benchmark the plant step, ``Simulator.step`` (docs/PERFORMANCE.md "Plant step").

The Fig. 4 mission's plant (``Mission(load_scene("fig4"))``: 10 RK4 substeps, no thruster lag, still
water) driven by a fixed state feedback for ``--steps`` steps, ``--rounds`` times; prints the median
[ms] per call of each round and of all rounds. ``--against DIR`` also runs another tree's ``auv_core``
(DIR the package directory, e.g. an older commit's ``src/auv_core`` from ``git archive``), imported
under another name, *interleaved* with this one step by step (alternating which goes first), so load on
the machine hits both alike; every step's state and clearance must be the same bit for bit in both.

    scripts/ros_env.sh .venv/bin/python scripts/bench_plant.py [--steps 400] [--rounds 5] [--against DIR]
"""

from __future__ import annotations

import argparse
import importlib
import math
import shutil
import sys
import tempfile
import time
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np


def _feedback(x: np.ndarray, k: int) -> np.ndarray:
    """A wrench [N, N, N m] from the state: surge towards 1.25 m/s, sway and yaw rate damped, a slow yaw
    oscillation (the vehicle turns, so the heading's sin and cos are exercised)."""
    return np.array([250.0 - 200.0 * x[3], -300.0 * x[4], 30.0 * math.sin(0.1 * k) - 50.0 * x[5]])


def _simulator(package: str) -> Any:
    mission = importlib.import_module(f"{package}.mission")
    scene = importlib.import_module(f"{package}.scene").load_scene("fig4")
    return importlib.import_module(f"{package}.simulator").Simulator(scene, mission.Mission(scene).sim_params)


def _import_renamed(directory: Path, tmp: Path) -> ModuleType:
    """The auv_core package in ``directory`` as package ``auv_core_other`` (its imports are relative)."""
    shutil.copytree(directory, tmp / "auv_core_other")
    sys.path.insert(0, str(tmp))
    return importlib.import_module("auv_core_other")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=400, help="steps per round")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--against", type=Path, help="another tree's auv_core package directory")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        packages = ["auv_core"]
        if args.against is not None:
            _import_renamed(args.against, Path(tmp))
            packages.append("auv_core_other")
        times: dict[str, list[float]] = {p: [] for p in packages}
        for r in range(args.rounds):
            sims = {p: _simulator(p) for p in packages}
            rounds: dict[str, list[float]] = {p: [] for p in packages}
            for k in range(args.steps):
                for p in packages if k % 2 == 0 else packages[::-1]:
                    tau = _feedback(sims[p].x, k)
                    t0 = time.perf_counter()
                    sims[p].step(tau)
                    rounds[p].append(time.perf_counter() - t0)
                if len(packages) == 2:
                    a, b = sims["auv_core"], sims["auv_core_other"]
                    if a.x.tobytes() != b.x.tobytes() or a.min_clearance != b.min_clearance:
                        print(f"round {r} step {k}: the two trees differ", file=sys.stderr)
                        return 1
            line = ", ".join(f"{p} {1e3 * float(np.median(rounds[p])):.4f} ms" for p in packages)
            print(f"round {r}: median per step: {line}")
            for p in packages:
                times[p].extend(rounds[p])
        medians = {p: 1e3 * float(np.median(times[p])) for p in packages}
        line = ", ".join(f"{p} {m:.4f} ms" for p, m in medians.items())
        print(f"all {args.rounds} x {args.steps} steps: median per step: {line}")
        if len(packages) == 2:
            print(f"this tree / the other: {medians['auv_core'] / medians['auv_core_other']:.3f}; "
                  "states and clearances identical at every step")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
