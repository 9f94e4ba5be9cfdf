"""Soak: many seeded random scenes through the ROS-free closed loop (planner + tracker + plant).

    scripts/ros_env.sh .venv/bin/python scripts/soak.py --scenes 500 [--seed 0] [--json FILE]

Prints one line per failing scene and a summary: reached, no_feasible_plan reported, collisions,
non-finite outputs, tracker fallbacks, worst clearance. Exit status 1 if any collision or
non-finite output happened (the targets are 0 and 0).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections import Counter
from pathlib import Path

import campaign_plots

from auv_core.closed_loop import run_closed_loop
from auv_core.mission import Mission
from auv_core.scene import random_scene
from auv_core.tracker import LmpcTracker


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenes", type=int, default=500)
    ap.add_argument("--seed", type=int, default=0, help="first seed; scene i uses seed + i")
    ap.add_argument("--tracking-margin", type=float, default=Mission.tracking_margin,
                    help="added to the vehicle radius the planner plans with [m]")
    ap.add_argument("--appearing", type=float, default=0.0, metavar="P",
                    help="also let obstacles appear mid-run with probability P each (beyond the issue's "
                         "generator: one may appear on or just ahead of the vehicle)")
    ap.add_argument("--json", help="write per-scene results here")
    args = ap.parse_args(argv)

    tracker = None  # built for the first mission, then reused (its compiled solver)
    outcomes: Counter = Counter()
    rows = []
    worst = math.inf
    non_finite = fallbacks = no_plan_reported = 0
    started = time.perf_counter()
    for i in range(args.scenes):
        scene = random_scene(args.seed + i, appear_probability=args.appearing)
        mission = Mission(scene, tracking_margin=args.tracking_margin)
        tracker = tracker or LmpcTracker(mission.tracker_params, mission.vehicle.model, mission.gains)
        r = run_closed_loop(mission, tracker)
        outcomes[r.outcome] += 1
        if r.outcome != "appeared_on_vehicle":
            worst = min(worst, r.min_clearance)
        non_finite += r.non_finite_outputs
        fallbacks += r.tracker_fallbacks
        no_plan_reported += int(r.no_feasible_plan_steps > 0)
        rows.append({"seed": args.seed + i, "outcome": r.outcome, "reason": r.reason, "steps": r.steps,
                     "solves": r.planner_solves, "min_clearance_m": r.min_clearance,
                     "fallbacks": r.tracker_fallbacks, "non_finite": r.non_finite_outputs})
        if r.outcome != "reached":
            print(f"  seed {args.seed + i}: {r.outcome} ({r.reason}), min clearance {r.min_clearance:.3f} m",
                  flush=True)
    wall = time.perf_counter() - started
    print(f"\n{args.scenes} scenes in {wall:.0f} s (seeds {args.seed}..{args.seed + args.scenes - 1}, "
          f"tracking margin {args.tracking_margin} m, appearing obstacles p = {args.appearing})")
    print(f"  reached                 {outcomes['reached']}")
    print(f"  no_feasible_plan (end)  {outcomes['no_feasible_plan']}   "
          f"(scenes where it was reported at all: {no_plan_reported})")
    print(f"  timeout                 {outcomes['timeout']}")
    print(f"  goal refused            {outcomes['goal_refused']}")
    print(f"  collisions              {outcomes['collision']}")
    print(f"  obstacle appeared on the vehicle (unavoidable, not a collision of the method) "
          f"{outcomes['appeared_on_vehicle']}")
    print(f"  non-finite outputs      {non_finite}")
    print(f"  tracker fallbacks       {fallbacks}")
    print(f"  worst clearance         {worst:.4f} m (excluding obstacles appeared on the vehicle)")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)
        print(*campaign_plots.soak_plots(rows, Path(args.json).parent), sep="\n")
    return 1 if outcomes["collision"] or non_finite else 0


if __name__ == "__main__":
    sys.exit(main())
