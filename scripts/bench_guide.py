#!/usr/bin/env python3
"""Benchmark the global guide's search, ``guidance.search_guide`` (docs/PERFORMANCE.md "Guide search").

Each picture (``--scenes``: a shipped scene's obstacles at t = 0 with its mission's planner parameters,
or ``KIND-SEED`` a hard scene of ``auv_core.hard_scenes`` with the default ones; ``+stalls`` appended:
with three stall penalties on the start-target line) is searched ``--repeats`` times; prints the median
[ms] and the min-max per picture. ``--against DIR`` also runs another tree's ``auv_core`` (DIR the package
directory, e.g. an older commit's ``src/auv_core`` from ``git archive``), imported under another name,
*interleaved* with this one search by search (alternating which goes first), so load on the machine hits
both alike; every search's result must be the same bit for bit in both (every field of the GuidePath but
its wall time), and the ratio of the medians is printed. ``--fresh N``: the first and the second search
on fig4 in each of N fresh processes (alternating the trees), after the planner's bring-up (a
``GlobalGuide`` built, ``wait_search_ready``), in a thread of their own as in the planner node: what the
first search in a process costs more than the next; ``--cold`` adds this tree without its warm-up
search (``guidance.warm_up_search``), the import alone in the background. ``--breakdown N``: N fig4
searches of this tree split into scipy's Dijkstra, the graph's build and the rest (thread CPU time).

    scripts/ros_env.sh .venv/bin/python scripts/bench_guide.py [--scenes fig4 wall dense-1 fig4+stalls]
        [--repeats 30] [--fresh 10 [--cold]] [--breakdown 300] [--against DIR]
"""

from __future__ import annotations

import argparse
import importlib
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

FIELDS = ("points", "arc", "cost_to_go", "field")
OTHER = "auv_core_other"


def _picture(package: str, name: str) -> tuple[Any, ...]:
    """(start, target, obstacles, params, penalties) of picture ``name`` built with ``package``."""
    scene_mod = importlib.import_module(f"{package}.scene")
    geometry = importlib.import_module(f"{package}.geometry")
    base, _, extra = name.partition("+")
    kind, _, seed = base.rpartition("-")
    hard = importlib.import_module(f"{package}.hard_scenes")
    if kind in hard.KINDS and seed.isdigit():
        scene = hard.hard_scene(kind, int(seed))
        params = importlib.import_module(f"{package}.planner_params").PlannerParams()
    else:
        scene = scene_mod.load_scene(base)
        params = importlib.import_module(f"{package}.mission").Mission(scene).planner_params
    start, target = np.array(scene.start[:2]), np.array(scene.target[:2])
    penalties = [tuple(start + s * (target - start)) for s in (0.3, 0.5, 0.7)] if extra == "stalls" else []
    return start, target, geometry.obstacle_array(scene_mod.obstacles_at(scene, 0.0)), params, penalties


def _same(a: Any, b: Any) -> bool:
    if a is None or b is None:
        return a is None and b is None
    return (all(np.array_equal(getattr(a, f), getattr(b, f)) for f in FIELDS)
            and (a.origin, a.cell, a.swept, a.cells) == (b.origin, b.cell, b.swept, b.cells))


def _import_renamed(directory: Path, tmp: Path) -> ModuleType:
    """The auv_core package in ``directory`` as package ``auv_core_other`` (its imports are relative)."""
    shutil.copytree(directory, tmp / OTHER)
    sys.path.insert(0, str(tmp))
    return importlib.import_module(OTHER)


def _spread(times: list[float]) -> str:
    ms = 1e3 * np.asarray(times)
    return f"{float(np.median(ms)):.2f} ms [{float(ms.min()):.2f}-{float(ms.max()):.2f}]"


def _child(package: str) -> int:
    """One fresh process: the planner's bring-up, then fig4's first and second search [ms] printed,
    in a thread of their own (as the planner node's step runs in its callback group's thread)."""
    package, _, cold = package.partition(":")
    guidance = importlib.import_module(f"{package}.guidance")
    if cold:  # the import alone in the background, as before the warm-up search
        setattr(guidance, "warm_up_search", lambda params: None)  # noqa: B010 - a module attribute
    start, target, o, params, _ = _picture(package, "fig4")
    guidance.GlobalGuide(params)
    guidance.wait_search_ready()
    out: list[float] = []

    def search_twice() -> None:
        for _ in range(2):
            t0 = time.perf_counter()
            guidance.search_guide(start, target, o, params)
            out.append(1e3 * (time.perf_counter() - t0))

    step = threading.Thread(target=search_twice)
    step.start()
    step.join()
    print(f"{out[0]:.3f} {out[1]:.3f}")
    return 0


def _breakdown(searches: int) -> None:
    """This tree's fig4 search split: scipy's Dijkstra, the graph's build, the rest (thread CPU time,
    so other jobs' load counts less), by wrapping the two functions the search calls."""
    import scipy.sparse.csgraph as csgraph  # type: ignore[import-untyped]

    guidance = importlib.import_module("auv_core.guidance")
    start, target, o, params, _ = _picture("auv_core", "fig4")
    spent: dict[str, list[float]] = {"search": [], "dijkstra": [], "graph": []}

    def timed(name: str, f: Any) -> Any:
        def call(*a: Any, **k: Any) -> Any:
            t0 = time.thread_time()
            try:
                return f(*a, **k)
            finally:
                spent[name].append(time.thread_time() - t0)
        return call

    real = csgraph.dijkstra, getattr(guidance, "_graph")  # noqa: B009 - a private function, wrapped
    csgraph.dijkstra = timed("dijkstra", real[0])
    setattr(guidance, "_graph", timed("graph", real[1]))  # noqa: B010
    try:
        search = timed("search", guidance.search_guide)
        for _ in range(searches):
            search(start, target, o, params)
    finally:
        csgraph.dijkstra = real[0]
        setattr(guidance, "_graph", real[1])  # noqa: B010
    ms = {k: 1e3 * float(np.median(v)) for k, v in spent.items()}
    print(f"fig4, this tree, thread CPU, median of {searches}: search {ms['search']:.2f} ms, of which "
          f"scipy's Dijkstra {ms['dijkstra']:.2f}, the graph's build {ms['graph']:.2f}")


def _fresh(packages: list[str], runs: int, tmp: str) -> None:
    samples: dict[str, list[tuple[float, float]]] = {p: [] for p in packages}
    for k in range(runs):
        for p in packages if k % 2 == 0 else packages[::-1]:
            env = dict(os.environ)
            if p.startswith(OTHER):
                env["PYTHONPATH"] = os.pathsep.join([tmp, env.get("PYTHONPATH", "")])
            done = subprocess.run([sys.executable, __file__, "--child", p], env=env, capture_output=True,
                                  text=True, check=True)
            first, second = (float(v) for v in done.stdout.split())
            samples[p].append((first, second))
    for p, s in samples.items():
        firsts = [a / 1e3 for a, _ in s]
        seconds = [b / 1e3 for _, b in s]
        print(f"fresh processes ({runs}), fig4: {p}: first search {_spread(firsts)}, "
              f"second {_spread(seconds)}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenes", nargs="+", default=["fig4", "wall", "dense-1", "fig4+stalls"])
    ap.add_argument("--repeats", type=int, default=30, help="searches per picture and tree")
    ap.add_argument("--fresh", type=int, default=0, help="fresh processes per tree for the first search")
    ap.add_argument("--against", type=Path, help="another tree's auv_core package directory")
    ap.add_argument("--cold", action="store_true",
                    help="--fresh also without this tree's warm-up search (the import alone)")
    ap.add_argument("--breakdown", type=int, default=0, metavar="N",
                    help="N fig4 searches of this tree split into Dijkstra, graph build and the rest")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        return _child(args.child)
    with tempfile.TemporaryDirectory() as tmp:
        try:
            return _bench(args, tmp)
        finally:
            if tmp in sys.path:
                sys.path.remove(tmp)


def _bench(args: argparse.Namespace, tmp: str) -> int:
    packages = ["auv_core"]
    if args.against is not None:
        _import_renamed(args.against, Path(tmp))
        packages.append(OTHER)
    search = {p: importlib.import_module(f"{p}.guidance").search_guide for p in packages}
    for name in args.scenes:
        pictures = {p: _picture(p, name) for p in packages}
        for p in packages:  # untimed: the first search of a process imports scipy (--fresh measures it)
            search[p](*pictures[p])
        times: dict[str, list[float]] = {p: [] for p in packages}
        for k in range(args.repeats):
            results = {}
            for p in packages if k % 2 == 0 else packages[::-1]:
                t0 = time.perf_counter()
                results[p] = search[p](*pictures[p])
                times[p].append(time.perf_counter() - t0)
            if len(packages) == 2 and not _same(results["auv_core"], results[OTHER]):
                print(f"{name}, search {k}: the two trees' results differ", file=sys.stderr)
                return 1
        found = results["auv_core"]
        what = "no way" if found is None else f"{found.cells} cells, {found.points.shape[0]} points"
        line = ", ".join(f"{p} {_spread(times[p])}" for p in packages)
        ratio = ""
        if len(packages) == 2:
            ratio = f"; this / other {np.median(times['auv_core']) / np.median(times[OTHER]):.2f}"
        print(f"{name} ({what}): {line}{ratio}")
    if len(packages) == 2:
        print(f"all {len(args.scenes)} pictures x {args.repeats} searches: the results identical in "
              "both trees")
    if args.breakdown:
        _breakdown(args.breakdown)
    if args.fresh:
        _fresh(packages + (["auv_core:cold"] if args.cold else []), args.fresh, tmp)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
