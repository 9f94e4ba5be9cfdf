"""Compile the solvers' C code into the cache before the first mission (run by `make build`).

    scripts/ros_env.sh .venv/bin/python scripts/precompile.py [--quiet]

The tracker's QP data and the planner's functions are compiled CasADi code cached on disk
(``auv_core.casadi_runtime``; ``<repo>/.cache/auv_core``), keyed by a hash of the serialised function
and the CasADi version: a mission whose planner and tracker have the same parameters loads them
instead of compiling (a fresh clone's first mission otherwise spent ~30 s in the C compiler before
step 0). This builds, for every shipped scene with the ideal plant and with every shipped plant profile,
the planner and tracker a mission builds (``auv_core.mission.Mission`` — the same derivation as
``run_mission.py`` and the soak), which fills the cache with exactly the keys they will look up; the
sets that give the same functions are compiled once. Prints each set's time (a warm cache: a few
hundred ms each, the symbolic build) and the files in the cache.
"""

from __future__ import annotations

import argparse
import sys
import time

from auv_core.casadi_runtime import default_cache_dir
from auv_core.mission import Mission
from auv_core.planner import EventTriggeredPlanner
from auv_core.plant_profile import load_profile, shipped_profiles
from auv_core.scene import load_scene, shipped_scenes
from auv_core.tracker import LmpcTracker


def missions() -> list[tuple[str, Mission]]:
    """(label, Mission) of every shipped scene on the ideal plant and on each shipped profile."""
    found = []
    for name in shipped_scenes():
        scene = load_scene(name)
        found.append((name, Mission(scene)))
        for profile in shipped_profiles():
            found.append((f"{name} --profile {profile}", load_profile(profile).mission(scene)))
    return found


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quiet", action="store_true", help="only the summary line")
    args = ap.parse_args(argv)
    started = time.perf_counter()
    cache = default_cache_dir()
    before = set(cache.glob("*.so")) if cache.is_dir() else set()
    trackers, planners = set(), set()
    for label, mission in missions():
        t0 = time.perf_counter()
        built = []
        key = repr(mission.tracker_params), repr(mission.vehicle.model), repr(mission.gains)
        if key not in trackers:
            trackers.add(key)
            LmpcTracker(mission.tracker_params, model=mission.vehicle.model, gains=mission.gains)
            built.append("tracker")
        if repr(mission.planner_params) not in planners:
            planners.add(repr(mission.planner_params))
            EventTriggeredPlanner(mission.planner_params, fixed_point=mission.fixed_point)
            built.append("planner")
        if built and not args.quiet:
            print(f"precompile: {label}: {' + '.join(built)} in {time.perf_counter() - t0:.1f} s", flush=True)
    after = set(cache.glob("*.so"))
    print(f"precompile: {len(trackers)} tracker and {len(planners)} planner parameter sets, "
          f"{len(after - before)} new compiled functions ({len(after)} in {cache}), "
          f"{time.perf_counter() - started:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
