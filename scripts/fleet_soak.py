"""The fleet soak (``scripts/soak.py --fleet N``): random fleet scenes through the ROS-free fleet loop.

    scripts/ros_env.sh .venv/bin/python scripts/soak.py --fleet 6 --scenes 200 [--seed 0]
        [--plan-sharing both|on|off] [--json FILE] [--workers N | --cluster ADDRESS]

Scene i (seed + i) has 2 + i mod (N − 1) vehicles (2..N, evenly) from ``fleet.random_fleet_scene``:
starts on a ring, targets across it, obstacles between. With ``--plan-sharing both`` (default) every
scene runs twice, the others predicted at constant velocity and along their plans, side by side:
vehicles reached, collisions (obstacle, inter-vehicle), the least inter-vehicle distance, and per
vehicle path length and planner solves (means over the vehicles that reached in both modes).
Exit status 1 on any collision or non-finite output. Each (scene, mode) is one
``auv_core.campaign.run_fleet_scene(FleetJob)`` through ``campaign_exec``, so ``--workers N`` and
``--cluster ADDRESS`` give the serial run's rows.
"""

from __future__ import annotations

import json
import math
import time
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from statistics import mean, median
from typing import Any

import campaign_exec

from auv_core.campaign import FleetJob, run_fleet_scene
from auv_core.fleet import PREDICTIONS


def run(scenes: int, seed: int, max_vehicles: int, modes: list[str], tracking_margin: float,
        json_path: str | None = None, workers: int = 1, cluster: str | None = None) -> int:
    """Run the soak and print its table; 1 if any collision or non-finite output, else 0. ``workers``,
    ``cluster``: as ``campaign_exec.run_jobs`` (the rows do not depend on them)."""
    if max_vehicles < 2:
        raise SystemExit(f"--fleet must be at least 2 (vehicles per scene 2..N), got {max_vehicles}")
    jobs = [FleetJob(seed + i, 2 + i % (max_vehicles - 1), mode, tracking_margin)
            for i in range(scenes) for mode in modes]
    rows: list[dict[str, Any]] = []
    started = time.perf_counter()
    results = campaign_exec.run_jobs(run_fleet_scene, jobs, workers=workers, cluster=cluster,
                                     preload=("auv_core.campaign",))
    for job, vehicle_rows in zip(jobs, results, strict=True):
        rows.extend(vehicle_rows)
        for v in vehicle_rows:
            if v["outcome"] != "reached":
                print(f"  seed {job.seed} ({job.vehicles} vehicles, sharing {job.sharing}) {v['vehicle']}: "
                      f"{v['outcome']} ({v['reason']})", flush=True)
    wall = time.perf_counter() - started
    print(f"\nfleet soak: {scenes} scenes of 2..{max_vehicles} vehicles (seeds {seed}..{seed + scenes - 1}) "
          f"in {wall:.0f} s ({campaign_exec.describe(workers, cluster)}), tracking margin "
          f"{tracking_margin} m")
    print(f"  {'plan sharing':28}" + "".join(f"{m:>14}" for m in modes))
    both = _reached_in_all(rows, modes)
    def paired(rs: list[dict[str, Any]], key: str) -> float:
        values = [r[key] for r in rs if _key(r) in both]
        return mean(values) if values else math.nan

    def per_scene(rs: list[dict[str, Any]], key: str) -> list[Any]:
        return list({r["seed"]: r[key] for r in rs}.values())

    def reached(rs: list[dict[str, Any]]) -> str:
        n = sum(r["outcome"] == "reached" for r in rs)
        return f"{n} ({100 * n / max(len(rs), 1):.1f} %)"

    lines: dict[str, Callable[[list[dict[str, Any]]], str]] = {
        "vehicles": lambda rs: str(len(rs)),
        "reached": reached,
        "obstacle collisions": lambda rs: str(sum(r["outcome"] == "collision" and
                                                  not r["reason"].startswith("touched") for r in rs)),
        "inter-vehicle collisions": lambda rs: str(sum(per_scene(rs, "inter_vehicle_collisions"))),
        "min inter-vehicle [m]": lambda rs: f"{min(per_scene(rs, 'min_inter_vehicle_m')):.3f}",
        "median scene min inter [m]": lambda rs: f"{median(per_scene(rs, 'min_inter_vehicle_m')):.3f}",
        "min obstacle clearance [m]": lambda rs: f"{min(r['min_clearance_m'] for r in rs):.3f}",
        "path length, mean [m] *": lambda rs: f"{paired(rs, 'path_length_m'):.3f}",
        "solves per vehicle, mean *": lambda rs: f"{paired(rs, 'solves'):.1f}",
        "time to goal, mean [s] *": lambda rs: f"{paired(rs, 'reached_at_s'):.2f}",
        "non-finite outputs": lambda rs: str(sum(r["non_finite"] for r in rs)),
    }
    by_mode = {m: [r for r in rows if r["sharing"] == m] for m in modes}
    for label, fn in lines.items():
        print(f"  {label:28}" + "".join(f"{fn(by_mode[m]) if by_mode[m] else '-':>14}" for m in modes))
    print(f"  (* over the {len(both)} vehicles that reached in every mode)")
    if "on" in modes:
        used: Counter[str] = Counter()
        for row in by_mode["on"]:
            used.update(row["predictions"])
        total = sum(used.values()) or 1
        print("  with sharing, the others were predicted: " +
              ", ".join(f"{k} {100 * used[k] / total:.1f} %" for k in PREDICTIONS if used[k]))
    if json_path:
        Path(json_path).parent.mkdir(parents=True, exist_ok=True)
        Path(json_path).write_text(json.dumps(rows, indent=1, default=_finite))
    bad = any(r["outcome"] == "collision" or r["non_finite"] for r in rows)
    return 1 if bad else 0


def _key(row: dict[str, Any]) -> tuple[int, str]:
    return (row["seed"], row["vehicle"])


def _reached_in_all(rows: list[dict[str, Any]], modes: list[str]) -> set[tuple[int, str]]:
    sets = [{_key(r) for r in rows if r["sharing"] == m and r["outcome"] == "reached"} for m in modes]
    return set.intersection(*sets) if sets else set()


def _finite(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return str(value)
