#!/usr/bin/env python3
"""Benchmark the constrained thruster allocation (auv_core.allocation) against pinv + clip, in one run.

Wrenches are drawn once (seeded): ``--steps`` per case, a *deliverable* case (uniform in ±40 % of each
axis capacity, what a tracker asks while cruising) and a *saturated* case (±150 %). Each wrench is
allocated by the three methods one after the other (interleaved, so a load change on the machine hits
all of them alike), each call timed with ``perf_counter_ns``:

- ``qp``: ``ThrustAllocator.allocate`` (daqp, exact QP; error QP + effort QP when saturated);
- ``pinv+clip`` (cached): f = B⁺τ clipped, B⁺ computed once;
- ``models.allocate_thrust``: the simulator's pinv + clip today (B⁺ recomputed per call; symmetric
  bounds only, so not with ``--reverse``).

Printed per case and method: median and p99 time per allocation [µs], the ratio of the medians to the
cached pinv + clip, the mean wrench error |B f − τ| / capacity (per axis, normalised), the mean weighted
error Σ w_i ((B f − τ)_i / c_i)² with the default weights (1, 1, 100) — what ``priority=weighted``
minimises — and the mean direction error [deg] of the delivered wrench (what ``direction`` keeps at 0).

    scripts/ros_env.sh nice -n 10 .venv/bin/python scripts/bench_allocation.py [--steps 2000] [--seed 0]
        [--priority weighted|direction] [--matrix falcon|six] [--reverse FRACTION]

``--reverse`` sets the reverse thrust limits to FRACTION of the forward ones (default 1: symmetric).
"""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from auv_core.allocation import PRIORITIES, AllocationParams, ThrustAllocator, thrust_matrix, wrench_angle
from auv_core.models import DEFAULT_FALCON, FalconParams, allocate_thrust

#: docs/INTEGRATION.md's worked example: four vectored corner thrusters and two tunnel thrusters [m, rad].
SIX_POSITIONS = ((0.6, 0.3), (0.6, -0.3), (-0.6, 0.3), (-0.6, -0.3), (0.3, 0.0), (-0.3, 0.0))
SIX_HEADINGS = tuple(math.radians(a) for a in (-45.0, 45.0, 45.0, -45.0, 90.0, 90.0))


def vehicle(name: str) -> FalconParams:
    if name == "falcon":
        return DEFAULT_FALCON
    return FalconParams(thrust_matrix=thrust_matrix(SIX_POSITIONS, SIX_HEADINGS), thrust_max=300.0)


def run(steps: int, seed: int, priority: str, matrix: str, reverse: float = 1.0) -> None:
    falcon = vehicle(matrix)
    params = AllocationParams(priority=priority, reverse_thrust_limits=(reverse * falcon.thrust_max,))
    allocator = ThrustAllocator(falcon, params)
    b = allocator.matrix
    statuses: list[str] = []

    def qp(tau: Any) -> np.ndarray:
        result = allocator.allocate(tau)
        statuses.append(result.status)
        return result.forces

    methods: dict[str, Callable[[Any], np.ndarray]] = {"qp": qp, "pinv+clip (cached)": allocator.pinv_clip}
    if reverse == 1.0:  # models.allocate_thrust knows only the symmetric ±thrust_max
        methods["models.allocate_thrust"] = lambda tau: allocate_thrust(tau, falcon)
    weights = np.asarray(AllocationParams().error_weights)
    rng = np.random.default_rng(seed)
    print(f"matrix {matrix} (3 x {allocator.n_thrusters}), priority {priority}, reverse limits "
          f"{reverse:g} x forward, {steps} wrenches per case, "
          f"capacity {np.round(allocator.capacity, 1).tolist()}")
    print(f"{'case':<12}{'method':<24}{'median us':>10}{'p99 us':>9}{'ratio':>8}{'|err|/cap':>11}"
          f"{'weighted':>10}{'dir err deg':>12}{'exact':>7}")
    for case, span in (("deliverable", 0.4), ("saturated", 1.5)):
        wrenches = rng.uniform(-span, span, (steps, 3)) * allocator.capacity
        times: dict[str, list[int]] = {m: [] for m in methods}
        errors: dict[str, list[float]] = {m: [] for m in methods}
        weighted: dict[str, list[float]] = {m: [] for m in methods}
        angles: dict[str, list[float]] = {m: [] for m in methods}
        statuses.clear()
        for tau in wrenches:
            for name, method in methods.items():
                started = time.perf_counter_ns()
                forces = method(tau)
                times[name].append(time.perf_counter_ns() - started)
                delivered = b @ forces
                normalised = (delivered - tau) / allocator.capacity
                errors[name].append(float(np.mean(np.abs(normalised))))
                weighted[name].append(float(weights @ normalised**2))
                angles[name].append(math.degrees(wrench_angle(tau, delivered, allocator.capacity)))
        baseline = float(np.median(times["pinv+clip (cached)"]))
        for name in methods:
            t = np.asarray(times[name], dtype=float)
            median, p99 = float(np.median(t)), float(np.percentile(t, 99))
            shown = f"{statuses.count('exact') / steps:.0%}" if name == "qp" else ""
            print(f"{case:<12}{name:<24}{median / 1e3:>10.1f}{p99 / 1e3:>9.1f}{median / baseline:>7.1f}x"
                  f"{np.mean(errors[name]):>11.4f}{np.mean(weighted[name]):>10.3f}"
                  f"{np.mean(angles[name]):>12.2f}{shown:>7}")
    print(f"qp fallbacks (a QP failed, pinv + clip used): {allocator.fallbacks}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=2000, help="wrenches per case (default 2000)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--priority", choices=PRIORITIES, default="weighted")
    parser.add_argument("--matrix", choices=("falcon", "six"), default="falcon")
    parser.add_argument("--reverse", type=float, default=1.0, help="reverse / forward thrust limit (0, 1]")
    args = parser.parse_args()
    if not 1 <= args.steps <= 1_000_000:
        parser.error(f"--steps must be in [1, 1000000], got {args.steps}")
    if not 0.0 < args.reverse <= 1.0:
        parser.error(f"--reverse must be in (0, 1], got {args.reverse}")
    run(args.steps, args.seed, args.priority, args.matrix, args.reverse)


if __name__ == "__main__":
    main()
