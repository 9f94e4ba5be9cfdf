"""Where a lock-step mission's step time goes: CPU per process and per area of code, per step.

    scripts/ros_env.sh .venv/bin/python scripts/profile_mission.py [--scene fig4] [--out out/profile]

Runs scripts/run_mission.py once with every node process (simulator, planner, tracker, recorder)
profiled (``auv_msgs_py.node_runtime.ThreadProfiles``: cProfile in every thread, timed in thread CPU
time, so idle waits do not count), then prints per process its CPU over the whole run and per
stepping step, split by area (the file a function lives in: rclpy's executor, publish/take, the
Inbox, conversions, diagnostics, the core's maths, CasADi, ...), and its heaviest functions by own
time. Profiling slows every Python call (~2x): the areas' *shares* are what it measures, the speed is
``scripts/bench_mission.py``'s. The .pstats files stay in ``OUT/profile`` for ``python -m pstats``.
Per step means the stepping alone: two profiled runs, a ``--full-duration`` one (40 s of sim time,
200 steps, not stopping at the goal: the vehicle then keeps station, the lock-step overhead is the same)
and a ``--short-duration`` one (1 s: 5 steps), and their difference divided by the difference of their
steps, so start-up (solver builds, configuration), the drain and shutdown cancel out (their variation
between runs, ~0.1-0.3 s of CPU on a loaded machine, is what is left: ~1 ms per step).

``--trace``: one run unprofiled with step traces instead (``AUV_STEP_TRACE_DIR``: every Inbox take,
control-thread call and publish timestamped in CLOCK_MONOTONIC, one clock for all processes), printed
as the timeline of a median step: which process does what, how many ms after the simulator's odometry;
then, over the solve steps, the planner's step and the plan's way to the tracker (``solve_step_spans``).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import pstats
import shlex
import statistics
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

#: (area, substrings of a function's file name or name), first match wins.
AREAS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("start-up: imports", ("<frozen importlib", "importlib/")),
    ("diagnostics", ("auv_msgs_py/diagnostics.py", "diagnostic_msgs/")),
    ("inbox (take, checks)", ("auv_msgs_py/inbox.py",)),
    ("conversions", ("auv_msgs_py/conversions.py",)),
    ("node logic", ("auv_sim/", "auv_planner/", "auv_tracker/", "auv_msgs_py/node_runtime.py",
                    "auv_msgs_py/live_params.py")),
    ("core maths (auv_core)", ("auv_core/",)),
    ("casadi", ("casadi",)),
    ("numpy", ("numpy",)),
    ("messages (construct, (de)serialise)", ("_msg.py", "rosidl", "serialization",
                                             "builtin_interfaces/", "geometry_msgs/", "nav_msgs/",
                                             "std_msgs/",
                                             "visualization_msgs/", "rosgraph_msgs/", "tf2_msgs/")),
    ("rclpy publish", ("rclpy/publisher.py", "'publish' of")),
    ("rclpy executor (wait, dispatch)", ("rclpy/executors.py", "rclpy/task.py",
                                         "rclpy/waitable.py", "rclpy/guard_condition.py", "rclpy/timer.py",
                                         "rclpy/subscription.py",
                                         "wait_for_ready_callbacks", "rclpy/callback_groups.py",
                                         "concurrent/futures", "threading.py", "queue.py")),
    ("rclpy other", ("rclpy/",)),
    ("recorder (bag writing)", ("bag_recorder.py", "rosbag2", "mcap")),
    ("json / files", ("json/", "'open'", "'replace'", "'write'", "'dumps'")),
)


#: Functions that belong to whoever calls them (builtins, generic standard library): their time is split
#: over their callers' areas, in proportion to the time each caller spent in them.
GENERIC = ("~", "contextlib.py", "functools.py", "typing.py", "dataclasses.py", "enum.py", "abc.py",
           "copy.py", "collections/", "weakref.py", "_weakrefset.py", "inspect.py", "re/", "sre_")


def area_of(func: tuple[str, int, str]) -> str:
    """The area a function's own time counts for, by its file (None-like "": generic, see GENERIC)."""
    filename, _line, name = func
    text = f"{filename}:{name}"
    for area, keys in AREAS:
        if any(k in text for k in keys):
            return area
    if any(g == filename or g in filename for g in GENERIC):
        return ""
    return "other"


def breakdown(path: Path) -> tuple[float, dict[str, float], list[tuple[float, int, str]]]:
    """(total CPU s, CPU s per area, heaviest functions (own s, calls, name)) of one .pstats file; a
    generic function's own time goes to its callers' areas (recursively, up to a few levels)."""
    stats = pstats.Stats(str(path)).stats  # type: ignore[attr-defined]
    areas: dict[str, float] = defaultdict(float)
    funcs = []
    total = 0.0

    def attribute(func, seconds: float, depth: int) -> None:
        area = area_of(func)
        if area or depth > 6:
            areas[area or "other"] += seconds
            return
        callers = stats.get(func, (0, 0, 0.0, 0.0, {}))[4]
        weights = {c: v[2] for c, v in callers.items() if v[2] > 0}  # own time when called from c
        whole = sum(weights.values())
        if whole <= 0:
            areas["other"] += seconds
            return
        for caller, w in weights.items():
            attribute(caller, seconds * w / whole, depth + 1)

    for func, (_cc, calls, tottime, _ct, _callers) in stats.items():
        total += tottime
        attribute(func, tottime, 0)
        funcs.append((tottime, calls, f"{Path(func[0]).name}:{func[1]}({func[2]})"))
    funcs.sort(reverse=True)
    return total, dict(areas), funcs


def _mission(args, out: Path, extra: list[str], env: dict[str, str] | None = None) -> dict | None:
    """One run_mission.py run into ``out``; its summary, None (said) unless it reached the goal or the
    duration (a run that ends at the duration exits 1, so the exit status does not tell)."""
    proc = subprocess.run([sys.executable, REPO / "scripts" / "run_mission.py", "--scene", args.scene,
                           "--out", out, "--quiet", "--no-plots", *extra, *shlex.split(args.mission_args)],
                          env=env, capture_output=True, text=True, check=False)
    path = out / "summary.json"
    summary = json.loads(path.read_text()) if path.exists() else {}
    if summary.get("outcome") not in ("reached", "duration"):
        print(f"mission failed: {summary.get('reason')}\n{proc.stderr[-2000:]}", file=sys.stderr)
        return None
    return summary


def profiled_mission(args, out: Path, extra: list[str]) -> tuple[dict, dict] | None:
    """One profiled mission into ``out``: (summary, {process: breakdown}), None (said) if it failed."""
    prof = (out / "profile").resolve()
    prof.mkdir(parents=True, exist_ok=True)
    for old in prof.glob("*.pstats"):
        old.unlink()
    summary = _mission(args, out, extra, dict(os.environ, AUV_PROFILE_DIR=str(prof)))
    if summary is None:
        return None
    return summary, {p.stem.rsplit("-", 1)[0]: breakdown(p) for p in sorted(prof.glob("*.pstats"))}


def step_timeline(directory: Path, skip: int = 5) -> tuple[float, list[tuple[float, str, str, int]]]:
    """From the nodes' step traces (``auv_msgs_py.node_runtime.StepTrace``): the median step [ms]
    (simulator odometry to odometry) and, per (process, event), the median time of its first
    occurrence after the step's odometry [ms], with how many steps had it; start-up steps skipped."""
    events = _trace_events(directory)
    odom = [t for t, who, e in events if who == "auv_sim" and e == "pub /odom"]
    steps = list(zip(odom[skip:-2], odom[skip + 1:-1], strict=True))
    if not steps:
        return math.nan, []
    offsets: dict[tuple[str, str], list[float]] = defaultdict(list)
    i = 0
    for a, b in steps:
        while i < len(events) and events[i][0] < a:
            i += 1
        seen: dict[tuple[str, str], float] = {}
        j = i
        while j < len(events) and events[j][0] < b:
            seen.setdefault((events[j][1], events[j][2]), events[j][0] - a)
            j += 1
        for key, dt in seen.items():
            offsets[key].append(1000.0 * dt)
    rows = sorted((statistics.median(v), who, e, len(v)) for (who, e), v in offsets.items())
    return 1000.0 * statistics.median(b - a for a, b in steps), rows


def _trace_events(directory: Path) -> list[tuple[float, str, str]]:
    """Every (t [s], process, event) of the step traces in ``directory``, in time order."""
    events: list[tuple[float, str, str]] = []
    for path in directory.glob("*.trace.json"):
        who = path.name.rsplit("-", 1)[0]
        events += [(t, who, e) for t, e in json.loads(path.read_text())]
    events.sort()
    return events


def solve_step_spans(directory: Path, skip: int = 5) -> dict[str, list[float]]:
    """Per solve step (a step in which the planner publishes /plan; the first ``skip`` steps skipped,
    as :func:`step_timeline`), [ms]: ``planner`` = the planner's ``pub /planner_step`` − its ``run
    _deliver /obstacles`` (its whole step: solve, the plan's message, the note), ``plan_to_tracker`` =
    the tracker's ``run _deliver /planner_step`` − the planner's ``pub /plan`` (the plan published,
    carried, taken and checked, then the note behind it), ``tracker_plan_check`` = the tracker's ``post
    /plan`` − its ``take /plan`` (its input thread reading and checking the plan)."""
    events = _trace_events(directory)
    odom = [t for t, who, e in events if who == "auv_sim" and e == "pub /odom"]

    def first(who: str, event: str, after: float, before: float = math.inf) -> float | None:
        return next((t for t, w, e in events if after <= t < before and w == who and e == event), None)

    spans: dict[str, list[float]] = {"planner": [], "plan_to_tracker": [], "tracker_plan_check": []}
    for a, b in zip(odom[skip:-2], odom[skip + 1:-1], strict=True):
        plan = first("empc_planner", "pub /plan", a, b)
        start = first("empc_planner", "run _deliver /obstacles", a, b)
        if plan is None or start is None:
            continue
        note = first("empc_planner", "pub /planner_step", start, b)
        delivered = first("lmpc_tracker", "run _deliver /planner_step", plan)
        if note is not None:
            spans["planner"].append(1000.0 * (note - start))
        if delivered is not None:
            spans["plan_to_tracker"].append(1000.0 * (delivered - plan))
        taken = first("lmpc_tracker", "take /plan", plan)
        posted = None if taken is None else first("lmpc_tracker", "post /plan", taken)
        if posted is not None and taken is not None:
            spans["tracker_plan_check"].append(1000.0 * (posted - taken))
    return spans


def cpu_per_step(args) -> int:
    """``--cpu`` unprofiled runs of ``--full-duration``; per process the CPU time per step [ms] of the
    stepping (run_mission's ``process_cpu_ms_per_step``: /proc between its first sight of the stepping
    and the end), with the wall time per step beside it: how much of the two cores the processes use."""
    rows: dict[str, list[float]] = defaultdict(list)
    wall: list[float] = []
    for _ in range(args.cpu):
        summary = _mission(args, (args.out / "cpu").resolve(),
                           ["--duration", str(args.full_duration), "--no-stop-at-goal"])
        if summary is None:
            return 1
        for name, ms in summary["process_cpu_ms_per_step"].items():
            rows[name].append(ms)
        wall.append(1000.0 * summary["wall_time_s"] / max(1, summary["steps"]))
    if args.json:
        print(json.dumps({"cpu_ms_per_step": dict(rows), "wall_ms_per_step": wall}, indent=2))
        return 0
    print(f"mission {args.scene}, {args.cpu} unprofiled run(s) of {args.full_duration:g} sim s: CPU time per "
          f"step [ms] of each process (user + system, all threads), per run")
    for name, values in sorted(rows.items()):
        each = " ".join(f"{v:.2f}" for v in values)
        print(f"  {name:<9} median {statistics.median(values):6.2f}  ({each})")
    total = [sum(v[i] for v in rows.values()) for i in range(len(wall))]
    print(f"  {'all':<9} median {statistics.median(total):6.2f}  against {statistics.median(wall):.2f} ms of "
          f"wall time per step ({2 * statistics.median(wall):.2f} ms of two cores)")
    return 0


def traced(args) -> int:
    """One mission with step traces; the timeline of a median step."""
    out = (args.out / "trace").resolve()
    trace = out / "traces"
    trace.mkdir(parents=True, exist_ok=True)
    for old in trace.glob("*.trace.json"):
        old.unlink()
    env = dict(os.environ, AUV_STEP_TRACE_DIR=str(trace))
    proc = subprocess.run([sys.executable, REPO / "scripts" / "run_mission.py", "--scene", args.scene,
                           "--out", out, "--quiet", "--no-plots", *shlex.split(args.mission_args)], env=env,
                          capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        print(f"mission failed:\n{proc.stderr[-2000:]}", file=sys.stderr)
        return 1
    step_ms, rows = step_timeline(trace)
    spans = solve_step_spans(trace)
    if args.json:
        print(json.dumps({"step_ms": step_ms, "timeline": [
            {"ms": ms, "process": who, "event": e, "steps": n} for ms, who, e, n in rows],
            "solve_steps": spans}, indent=2))
        return 0
    print(f"mission {args.scene}, traced: median step {step_ms:.2f} ms; a step's events, median ms after the "
          f"simulator's odometry (take: an Inbox starts checking; run/done: the control thread; pub: "
          f"handed to rclpy):")
    for ms, who, e, n in rows:
        print(f"  {ms:7.2f}  {who:<14} {e}  (in {n} steps)")
    for name, what in (("planner", "planner: run _deliver /obstacles -> pub /planner_step"),
                       ("plan_to_tracker", "planner pub /plan -> tracker run _deliver /planner_step"),
                       ("tracker_plan_check", "tracker take /plan -> post /plan")):
        values = spans[name]
        median = statistics.median(values) if values else math.nan
        print(f"solve steps, {what}: median {median:.2f} ms over {len(values)} ("
              + " ".join(f"{v:.2f}" for v in values) + ")")
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scene", default="fig4")
    ap.add_argument("--out", type=Path, default=REPO / "out" / "profile")
    ap.add_argument("--top", type=int, default=12, help="functions listed per process")
    ap.add_argument("--json", action="store_true", help="one JSON object instead of the tables")
    ap.add_argument("--short-duration", type=float, default=1.0,
                    help="sim s of the short run subtracted from the full one (start-up, shutdown)")
    ap.add_argument("--full-duration", type=float, default=40.0,
                    help="sim s of the full run (long, so start-up's variation is small per step)")
    ap.add_argument("--mission-args", default="",
                    help="more options for run_mission.py, one string (e.g. '--thread-priority 20')")
    ap.add_argument("--trace", action="store_true",
                    help="instead: one traced (not profiled) run and the timeline of a median step")
    ap.add_argument("--cpu", type=int, metavar="RUNS", default=0,
                    help="instead: RUNS unprofiled runs of --full-duration and each process's CPU time per "
                         "step (from /proc, so nothing slows the run)")
    args = ap.parse_args(argv)
    if args.trace:
        return traced(args)
    if args.cpu:
        return cpu_per_step(args)
    # Two runs, the same but for their length: their difference is the stepping alone (start-up,
    # configuration and shutdown cancel), per step.
    short = profiled_mission(args, args.out / "short", ["--duration", str(args.short_duration),
                                                        "--no-stop-at-goal"])
    full = profiled_mission(args, args.out / "full", ["--duration", str(args.full_duration),
                                                      "--no-stop-at-goal"])
    if short is None or full is None:
        return 1
    steps = int(full[0]["steps"]) - int(short[0]["steps"])
    if steps < 1:
        print("the full run is not longer than the short one", file=sys.stderr)
        return 1
    result: dict = {"steps": steps, "full_steps": full[0]["steps"], "short_steps": short[0]["steps"],
                    "full_step_wall_ms": 1000.0 * full[0]["wall_time_s"] / max(1, full[0]["steps"]),
                    "processes": {}}
    for name, (total, areas, funcs) in full[1].items():
        s_total, s_areas, _ = short[1].get(name, (0.0, {}, []))
        per_step = {a: 1000.0 * (v - s_areas.get(a, 0.0)) / steps for a, v in areas.items()}
        result["processes"][name] = {
            "cpu_ms_per_step": 1000.0 * (total - s_total) / steps, "areas_ms_per_step": per_step,
            "full_run_cpu_s": total,
            "top_full_run": [{"own_s": t, "calls": c, "function": f} for t, c, f in funcs[:args.top]]}
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    print(f"mission {args.scene} (profiled, ~2x slower than unprofiled): {result['full_steps']} steps, "
          f"{result['full_step_wall_ms']:.1f} ms wall per step; CPU per step of stepping [ms] = (full run - "
          f"{result['short_steps']}-step run) / {steps} steps, by process and area:")
    for name, p in result["processes"].items():
        print(f"\n{name}: {p['cpu_ms_per_step']:.2f} ms CPU per step")
        for area, ms in sorted(p["areas_ms_per_step"].items(), key=lambda a: -a[1]):
            if abs(ms) >= 0.005:
                print(f"  {area:<40} {ms:7.2f}")
        print(f"  heaviest functions of the full run (own time; start-up included; "
              f"{p['full_run_cpu_s']:.2f} s in all):")
        for f in p["top_full_run"]:
            print(f"    {f['own_s']:7.3f} s {f['calls']:>8} calls  {f['function']}")
    print(f"\n.pstats files: {args.out}/{{short,full}}/profile (python -m pstats FILE)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
