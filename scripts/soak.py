"""Soak: many seeded random scenes through the ROS-free closed loop (planner + tracker + plant).

    scripts/ros_env.sh .venv/bin/python scripts/soak.py --scenes 500 [--seed 0] [--json FILE]
    scripts/ros_env.sh .venv/bin/python scripts/soak.py --generator hard --scenes 20 [--kinds wall trap]
    scripts/ros_env.sh .venv/bin/python scripts/soak.py --fleet 6 --scenes 200   # fleets (docs/FLEETS.md)
    scripts/ros_env.sh .venv/bin/python scripts/soak.py --obstacles sonar --scenes 500   (docs/SENSING.md)

Prints one line per failing scene and a summary: reached, no_feasible_plan reported, collisions,
non-finite outputs, tracker fallbacks, worst clearance. Exit status 1 if any collision or
non-finite output happened (the targets are 0 and 0). ``--generator hard``: ``--scenes`` scenes of each
kind of ``auv_core.hard_scenes`` (seeds seed..seed+scenes−1 per kind). Every row carries ``feasible``,
the independent check (``hard_scenes.way_exists`` on the final obstacle picture for the planner's
radius), so scenes without a way are counted apart.

    scripts/ros_env.sh .venv/bin/python scripts/soak.py --scenes 500 --workers 0      # every core
    scripts/ros_env.sh .venv/bin/python scripts/soak.py --scenes 500 --cluster tcp://HOST:8786

Each scene is ``auv_core.campaign.run_scene(SceneJob)`` → one row, so ``--workers N`` (local processes)
and ``--cluster ADDRESS`` (a Dask scheduler) give the same rows as the serial run; the summary line
prints scenes per second.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections import Counter
from pathlib import Path

import campaign_exec
import campaign_plots
import yaml

from auv_core.campaign import SHIPPED, SceneJob, run_scene
from auv_core.hard_scenes import KINDS
from auv_core.mission import Mission
from auv_core.plant_profile import load_profile


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenes", type=int, default=500)
    ap.add_argument("--seed", type=int, default=0, help="first seed; scene i uses seed + i")
    ap.add_argument("--tracking-margin", type=float, default=Mission.tracking_margin,
                    help="added to the vehicle radius the planner plans with [m]")
    ap.add_argument("--appearing", type=float, default=0.0, metavar="P",
                    help="also let obstacles appear mid-run with probability P each (beyond the issue's "
                         "generator: one may appear on or just ahead of the vehicle)")
    ap.add_argument("--generator", choices=("shipped", "hard"), default="shipped",
                    help="shipped: scene.random_scene; hard: hard_scenes.hard_scene, --scenes per kind")
    ap.add_argument("--guidance", choices=("on", "off"), default="on",
                    help="the planner's global guide (off: the paper's method alone)")
    ap.add_argument("--planner-set", nargs="*", default=[], metavar="KEY=VALUE",
                    help="PlannerParams overrides, values as YAML (e.g. event_rti_iterations=6)")
    ap.add_argument("--kinds", nargs="*", choices=KINDS, default=list(KINDS), help="hard generator kinds")
    ap.add_argument("--profile", metavar="NAME|PATH",
                    help="plant profile (auv_core/profiles, e.g. realistic: current, model mismatch, "
                         "thruster lag, sensor noise; docs/WATER.md); each scene's noise seeded by its "
                         "seed; none: the ideal plant")
    ap.add_argument("--obstacles", choices=("markers", "sonar"), default="markers",
                    help="what the planner sees: the simulator's obstacles (markers) or the tracks it "
                         "estimates from the simulated sonar, seeded by each scene's seed (docs/SENSING.md)")
    ap.add_argument("--json", help="write per-scene results here")
    ap.add_argument("--fleet", type=int, metavar="N",
                    help="fleet soak (scripts/fleet_soak.py, docs/FLEETS.md): scenes of 2..N vehicles")
    ap.add_argument("--plan-sharing", choices=("both", "on", "off"), default="both",
                    help="with --fleet: predict the other vehicles along their plans (on), at constant "
                         "velocity (off), or run each scene both ways side by side")
    campaign_exec.add_arguments(ap)
    args = ap.parse_args(argv)
    if args.fleet is not None:
        import fleet_soak  # a sibling script, like campaign_plots
        modes = ["off", "on"] if args.plan_sharing == "both" else [args.plan_sharing]
        return fleet_soak.run(args.scenes, args.seed, args.fleet, modes, args.tracking_margin, args.json,
                              workers=args.workers, cluster=args.cluster)
    profile = load_profile(args.profile) if args.profile else None  # refused here, before any worker
    overrides = {k: yaml.safe_load(v) for k, v in (item.split("=", 1) for item in args.planner_set)}
    if args.generator == "hard":
        specs = [(kind, args.seed + i) for kind in args.kinds for i in range(args.scenes)]
    else:
        specs = [(SHIPPED, args.seed + i) for i in range(args.scenes)]

    planner = {"guidance": args.guidance == "on", **overrides}
    jobs = [SceneJob(kind, seed, tracking_margin=args.tracking_margin, appearing=args.appearing,
                     profile=_portable(args.profile), planner=planner,
                     obstacles=args.obstacles) for kind, seed in specs]
    outcomes: Counter = Counter()
    rows = []
    worst = math.inf
    non_finite = fallbacks = no_plan_reported = 0
    by_kind: dict[str, Counter] = {}
    started = time.perf_counter()
    for r in campaign_exec.run_jobs(run_scene, jobs, workers=args.workers, cluster=args.cluster,
                                    preload=("auv_core.campaign",)):
        kind, seed, feasible = r["kind"], r["seed"], r["feasible"]
        outcomes[r["outcome"]] += 1
        by_kind.setdefault(kind, Counter())[(r["outcome"], feasible)] += 1
        if r["outcome"] != "appeared_on_vehicle":
            worst = min(worst, r["min_clearance_m"])
        non_finite += r["non_finite"]
        fallbacks += r["fallbacks"]
        no_plan_reported += int(r["no_plan_steps"] > 0)
        rows.append(r)
        if r["outcome"] != "reached":
            print(f"  {kind} seed {seed}: {r['outcome']} ({r['reason']}), min clearance "
                  f"{r['min_clearance_m']:.3f} m, {'feasible' if feasible else 'no way (independent check)'}",
                  flush=True)
    wall = time.perf_counter() - started
    print(f"\n{len(jobs)} scenes ({args.generator} generator) in {wall:.0f} s = "
          f"{len(jobs) / wall:.2f} scenes/s ({campaign_exec.describe(args.workers, args.cluster)}) "
          f"(seeds {args.seed}..{args.seed + args.scenes - 1}, "
          f"tracking margin {args.tracking_margin} m, appearing obstacles p = {args.appearing}, "
          f"plant {'profile ' + profile.name if profile else 'ideal (no profile)'})")
    print(f"  {'kind':11} {'feasible':>8} {'reached':>7}   {'no way':>6} {'ended':>5} (no_feasible_plan or "
          f"stalled; other outcomes of the no-way scenes listed)")
    for kind, counts in by_kind.items():
        feas = sum(v for (_, f), v in counts.items() if f)
        reached = counts[("reached", True)]
        ended = counts[("no_feasible_plan", False)] + counts[("stalled", False)]
        other = {o: v for (o, f), v in counts.items() if not f and o not in ("no_feasible_plan", "stalled")}
        no_way = sum(counts.values()) - feas
        print(f"  {kind:11} {feas:8d} {reached:7d}   {no_way:6d} {ended:5d} {other or ''}")
    print(f"  reached                 {outcomes['reached']}")
    print(f"  no_feasible_plan (end)  {outcomes['no_feasible_plan']}   "
          f"(scenes where it was reported at all: {no_plan_reported})")
    print(f"  stalled (reported)      {outcomes['stalled']}")
    print(f"  timeout                 {outcomes['timeout']}")
    print(f"  goal refused            {outcomes['goal_refused']}")
    print(f"  collisions              {outcomes['collision']}")
    print(f"  obstacle appeared on the vehicle (unavoidable, not a collision of the method) "
          f"{outcomes['appeared_on_vehicle']}")
    print(f"  non-finite outputs      {non_finite}")
    print(f"  tracker fallbacks       {fallbacks}")
    print(f"  worst clearance         {worst:.4f} m (excluding obstacles appeared on the vehicle)")
    solves = [row["solves"] for row in rows]
    print(f"  planner solves / scene  {sum(solves) / max(len(solves), 1):.2f} mean "
          f"(obstacles from {args.obstacles})")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)
        print(*campaign_plots.soak_plots(rows, Path(args.json).parent), sep="\n")
    return 1 if outcomes["collision"] or non_finite else 0


def _portable(profile: str | None) -> str | None:
    """A profile path made absolute (workers may run elsewhere); a shipped name unchanged."""
    return str(Path(profile).resolve()) if profile and Path(profile).exists() else profile


if __name__ == "__main__":
    sys.exit(main())
