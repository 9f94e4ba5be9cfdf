"""Mission speed: the Fig. 4 mission in lock-step over DDS, sim time per wall second.

    scripts/ros_env.sh .venv/bin/python scripts/bench_mission.py [--runs 3] [--make]
    scripts/ros_env.sh .venv/bin/python scripts/bench_mission.py --long [--sim-duration 3600]

Runs scripts/run_mission.py ``--runs`` times, interleaved with as many runs of the bare two-process
lock-step (scripts/bare_lockstep.py: the suite's /clock and odometry writers and an acking controller,
no computation, on rclpy's own executor: the baseline; and the same with the nodes' GroupExecutor, the
floor with it; and ``bare_lockstep.py --chain`` on the GroupExecutor, the mission's own three-process
topology clock → planner → controller with no computation, the floor of that chain; each round runs the
four in turn, each first in turn, so the machine's load hits all alike), and prints,
per run, sim time, wall time of the stepping (the simulator's own publish times of step 0 and the last
step) and their ratio, the mission's median against the target of 20x real time and against the bare
lock-step's (target >= 25 %), and start-up to step 0 with its phases (target <= 3 s warm). ``--json``:
one JSON object instead (``rtf_median``, ``bare_lockstep_rtf``, ``ratio``, ``bare_group_lockstep_rtf``,
``ratio_to_bare_group``, ``bare_chain_lockstep_rtf``, ``ratio_to_bare_chain``, spreads, ``startup_s``,
``startup_phases_s``, the runs); with ``--make`` it also times the README's main command
(`make mission`) end to end, against the target of 30 s on a warm venv.

``--long``: one lock-step run of ``--sim-duration`` s of sim time (default 1 hour) in the Fig. 4 scene
with its obstacles at rest (moving ones would leave the work area in an hour), not stopping at the
goal (the vehicle then holds station there). Every ``--sample`` wall s it prints the recorder's CPU
share over that window, the split count and metadata.yaml's size; at the end the size of the metadata
each split embeds (first, middle, last) and whether the recorder's CPU and that size stayed flat.
"""

from __future__ import annotations

import argparse
import json
import math
import shlex
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

from auv_msgs_py import realtime
from auv_msgs_py.processes import cpu_seconds

REPO = Path(__file__).resolve().parents[1]
TARGET_FACTOR = 20.0
TARGET_MAKE_S = 30.0
TARGET_RATIO = 0.25  # the mission's lock-step rate against the bare two-process lock-step's
TARGET_STARTUP_S = 3.0  # node start-up to step 0, warm


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--scene", default="fig4")
    ap.add_argument("--make", action="store_true", help="also time `make mission` end to end")
    ap.add_argument("--long", action="store_true", help="one long run: recorder CPU and split metadata")
    ap.add_argument("--sim-duration", type=float, default=3600.0, help="--long: sim s (default 1 h)")
    ap.add_argument("--sample", type=float, default=15.0, help="--long: wall s per CPU sample")
    ap.add_argument("--out", type=Path, help="--long: keep the run here (default: a temporary dir)")
    ap.add_argument("--json", action="store_true",
                    help="one JSON object (rtf_median, bare_lockstep_rtf, ratio, ...)")
    ap.add_argument("--mission-args", default="", help="more options for run_mission.py (one string)")
    ap.add_argument("--bare-steps", type=int, default=300, help="steps of each bare lock-step run")
    ap.add_argument("--thread-priority", type=realtime.priority_argument, default=0,
                    help="SCHED_FIFO priority of the mission's three nodes and of both bare lock-step "
                         "processes alike (run_mission.py --thread-priority; 0: normal scheduling)")
    args = ap.parse_args(argv)
    if args.long:
        if args.out is not None:
            return long_run(args, args.out)
        with tempfile.TemporaryDirectory() as tmp:
            return long_run(args, Path(tmp))
    results = interleaved(args)
    if results is None:
        return 1
    if args.json:
        print(json.dumps(results, indent=2))
    else:
        report(results)
    if args.make:
        started = time.perf_counter()
        proc = subprocess.run(["make", "mission"], cwd=REPO, capture_output=True, text=True, check=False)
        elapsed = time.perf_counter() - started
        verdict = "met" if elapsed < TARGET_MAKE_S and proc.returncode == 0 else "NOT met"
        print(f"`make mission` end to end: {elapsed:.1f} s, exit {proc.returncode} "
              f"(target < {TARGET_MAKE_S:.0f} s: {verdict})")
    return 0


def _mission(scene: str, extra: str = "") -> dict | None:
    """One lock-step mission (scripts/run_mission.py); its summary, or None (said) when it failed."""
    with tempfile.TemporaryDirectory() as tmp:
        proc = subprocess.run([sys.executable, REPO / "scripts" / "run_mission.py", "--scene", scene,
                               "--out", tmp, "--quiet", "--no-plots", *shlex.split(extra)],
                              capture_output=True, text=True, check=False)
        path = Path(tmp) / "summary.json"
        summary = json.loads(path.read_text()) if path.exists() else {}
    if proc.returncode != 0:
        print(f"mission failed ({summary.get('reason')})\n{proc.stderr[-2000:]}", file=sys.stderr)
        return None
    return summary


def _spread(values: list[float]) -> dict[str, float]:
    return {"min": min(values), "median": statistics.median(values), "max": max(values)}


def interleaved(args) -> dict | None:
    """``--runs`` rounds of one mission and one bare lock-step (scripts/bare_lockstep.py), the order
    alternating between rounds, so the machine's load hits both alike; medians, spreads and per-round
    ratios (None when a run failed)."""
    import bare_lockstep

    missions, bares, group_bares, chain_bares = [], [], [], []
    kinds = ["mission", "bare", "bare_group", "bare_chain"]
    priority = args.thread_priority
    mission_args = f"{args.mission_args} --thread-priority {priority}"
    for i in range(args.runs):
        for which in kinds[i % len(kinds):] + kinds[:i % len(kinds)]:  # each kind first in turn
            if which == "mission":
                summary = _mission(args.scene, mission_args)
                if summary is None:
                    return None
                missions.append(summary)
            else:
                try:
                    if which == "bare":
                        bares.append(bare_lockstep.run_pair(args.bare_steps, 0.2, thread_priority=priority))
                    elif which == "bare_group":
                        group_bares.append(bare_lockstep.run_pair(args.bare_steps, 0.2, executor="group",
                                                                  thread_priority=priority))
                    else:
                        chain_bares.append(bare_lockstep.run_pair(args.bare_steps, 0.2, executor="group",
                                                                  thread_priority=priority, chain=True))
                except RuntimeError as err:
                    print(err, file=sys.stderr)
                    return None
    rtf = [m["sim_time_s"] / m["wall_time_s"] for m in missions]
    bare = [b["rtf"] for b in bares]
    group_bare = [b["rtf"] for b in group_bares]
    chain_bare = [b["rtf"] for b in chain_bares]
    rtf_median, bare_median = statistics.median(rtf), statistics.median(bare)
    phases = [m.get("startup_phases_s", {}) for m in missions]
    return {
        "scene": args.scene, "runs": args.runs, "thread_priority": priority,
        "rtf_median": rtf_median, "bare_lockstep_rtf": bare_median, "ratio": rtf_median / bare_median,
        "rtf": _spread(rtf), "bare_rtf": _spread(bare),
        # The same bare lock-step with the nodes' executor (auv_msgs_py.executor) in both processes: what
        # the floor would be with it; the issue's baseline above is rclpy's own.
        "bare_group_lockstep_rtf": statistics.median(group_bare),
        "ratio_to_bare_group": rtf_median / statistics.median(group_bare),
        "bare_group_rtf": _spread(group_bare),
        # The mission's own topology with nothing computed (bare_lockstep.py --chain, GroupExecutor): three
        # hops a step, the clock's burst read by two processes; what the mission's stepping could reach if
        # the nodes took no time at all.
        "bare_chain_lockstep_rtf": statistics.median(chain_bare),
        "ratio_to_bare_chain": rtf_median / statistics.median(chain_bare),
        "bare_chain_rtf": _spread(chain_bare),
        "ratio_per_round": [m / b for m, b in zip(rtf, bare, strict=True)],
        "step_ms": _spread([1000.0 * m["wall_time_s"] / max(1, m["steps"]) for m in missions]),
        "bare_step_ms": _spread([b["step_ms"] for b in bares]),
        "startup_s": _spread([m["startup_s"] for m in missions]),
        "startup_phases_s": {k: statistics.median(p.get(k, math.nan) for p in phases) for k in phases[0]},
        "missions": [{k: m.get(k) for k in ("outcome", "sim_time_s", "wall_time_s", "startup_s", "steps",
                                            "planner_solves", "step_resends")} for m in missions],
        "bare": bares,
        "bare_group": group_bares,
        "bare_chain": chain_bares,
    }


def report(res: dict) -> None:
    if res["thread_priority"]:
        print(f"thread priority {res['thread_priority']} (SCHED_FIFO) for the mission's nodes and the bare "
              "lock-step's processes alike")
    print(f"{'run':>3} {'sim [s]':>8} {'stepping wall [s]':>18} {'start-up [s]':>13} {'x real time':>12} "
          f"{'solves':>7} {'steps':>6} {'bare x real time':>17}")
    for i, (m, b) in enumerate(zip(res["missions"], res["bare"], strict=True)):
        print(f"{i:>3} {m['sim_time_s']:>8.1f} {m['wall_time_s']:>18.3f} {m['startup_s']:>13.2f} "
              f"{m['sim_time_s'] / m['wall_time_s']:>12.1f} {m['planner_solves']:>7} {m['steps']:>6} "
              f"{b['rtf']:>17.1f}")
    median, rtf, bare, up = res["rtf_median"], res["rtf"], res["bare_rtf"], res["startup_s"]
    print(f"\nlock-step speed: median {median:.1f}x real time ({rtf['min']:.1f}..{rtf['max']:.1f}), "
          f"{res['step_ms']['median']:.2f} ms per step; target >= {TARGET_FACTOR:.0f}x: "
          f"{'met' if median >= TARGET_FACTOR else 'NOT met'}")
    print(f"bare two-process lock-step (same run, interleaved): median {res['bare_lockstep_rtf']:.1f}x real "
          f"time ({bare['min']:.1f}..{bare['max']:.1f}), {res['bare_step_ms']['median']:.2f} ms per step")
    print(f"ratio mission / bare: {res['ratio']:.3f} (per round "
          f"{', '.join(f'{r:.3f}' for r in res['ratio_per_round'])}; target >= {TARGET_RATIO:.2f}: "
          f"{'met' if res['ratio'] >= TARGET_RATIO else 'NOT met'})")
    group = res["bare_group_rtf"]
    print(f"the bare lock-step with the nodes' GroupExecutor instead of rclpy's: median "
          f"{res['bare_group_lockstep_rtf']:.1f}x ({group['min']:.1f}..{group['max']:.1f}); mission / that: "
          f"{res['ratio_to_bare_group']:.3f}")
    chain = res["bare_chain_rtf"]
    print(f"the bare three-process chain of the mission's topology (clock -> planner -> controller, nothing "
          f"computed, GroupExecutor): median {res['bare_chain_lockstep_rtf']:.1f}x ({chain['min']:.1f}.."
          f"{chain['max']:.1f}); mission / that: {res['ratio_to_bare_chain']:.3f}; that / the two-process "
          f"bare: {res['bare_chain_lockstep_rtf'] / res['bare_lockstep_rtf']:.3f}")
    phases = ", ".join(f"{k} {v:.2f}" for k, v in res["startup_phases_s"].items())
    print(f"start-up to step 0: median {up['median']:.2f} s ({up['min']:.2f}..{up['max']:.2f}; target <= "
          f"{TARGET_STARTUP_S:.0f} s warm: {'met' if up['median'] <= TARGET_STARTUP_S else 'NOT met'}); "
          f"phases (s from the start, medians): {phases}")


def long_run(args, out: Path) -> int:
    from auv_core.scene import load_scene, scene_to_dict
    from auv_msgs_py import bag_io
    from auv_msgs_py.processes import children_of, read_json

    scene = scene_to_dict(load_scene(args.scene))
    scene.update(name=f"{scene['name']}_static", duration=args.sim_duration)
    for ob in scene["obstacles"]:
        ob["velocity"] = [0.0, 0.0]
        ob.pop("changes", None)
    out.mkdir(parents=True, exist_ok=True)
    scene_path = out / "long_scene.yaml"
    scene_path.write_text(yaml.safe_dump(scene, sort_keys=False))
    mission_out = out / "mission"
    wall_timeout = max(600.0, args.sim_duration * 2.0)
    proc = subprocess.Popen([sys.executable, REPO / "scripts" / "run_mission.py", "--scene", scene_path,
                             "--out", mission_out, "--quiet", "--no-plots", "--no-stop-at-goal",
                             "--stall-timeout", "0", "--wall-timeout", str(wall_timeout)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    recorder = None
    while recorder is None and proc.poll() is None:
        found = [pid for pid in children_of(proc.pid)
                 if b"bag_recorder.py" in Path(f"/proc/{pid}/cmdline").read_bytes()]
        recorder = found[0] if found else None
        time.sleep(0.2)  # polling /proc: there is no event for "a grandchild started"
    if recorder is None:
        print(proc.communicate()[0])
        return 1
    bag = mission_out / "bag"
    print(f"long lock-step run: {args.sim_duration:.0f} s of sim time, recorder pid {recorder}, "
          f"sample every {args.sample:.0f} wall s")
    print(f"{'wall [s]':>9} {'sim [s]':>8} {'splits':>7} {'messages':>9} {'recorder CPU [%]':>17} "
          f"{'CPU ms / 1000 msgs':>19} {'metadata.yaml [B]':>18}")
    rows = []
    started = time.monotonic()
    last_cpu, last_wall, last_msgs = cpu_seconds(recorder), time.monotonic(), 0
    status_file = mission_out / "recorder_status.json"
    while proc.poll() is None:
        try:
            proc.wait(timeout=args.sample)
            break
        except subprocess.TimeoutExpired:
            pass
        used, now = cpu_seconds(recorder), time.monotonic()
        if used is None or last_cpu is None:
            break
        cpu = 100.0 * (used - last_cpu) / (now - last_wall)
        msgs = int((read_json(status_file) or {}).get("messages", last_msgs))
        # CPU per message recorded: the recorder's cost independent of how fast the run goes.
        per_k = 1000.0 * (used - last_cpu) * 1000.0 / max(1, msgs - last_msgs)
        last_cpu, last_wall, last_msgs = used, now, msgs
        state = read_json(mission_out / "sim_state.json") or {"t": 0.0}
        splits = sum(1 for p in bag.glob("*.mcap"))
        try:
            meta_size = (bag / "metadata.yaml").stat().st_size
        except OSError:
            meta_size = 0
        rows.append((now - started, float(state["t"]), splits, cpu, meta_size, per_k))
        print(f"{rows[-1][0]:>9.0f} {rows[-1][1]:>8.0f} {splits:>7} {msgs:>9} {cpu:>17.1f} {per_k:>19.1f} "
              f"{meta_size:>18}", flush=True)
    output, _ = proc.communicate()
    print(output.strip().splitlines()[-1] if output.strip() else "(no mission output)")
    summary = json.loads((mission_out / "summary.json").read_text())
    sizes = [n for _, n in bag_io.split_metadata_sizes(bag)]
    if not sizes or len(rows) < 4:
        print("too short to judge flatness")
        return 1
    quarter = max(1, len(rows) // 4)
    first_cpu = statistics.mean(r[3] for r in rows[:quarter])
    last_cpu = statistics.mean(r[3] for r in rows[-quarter:])
    print(f"\nsim {summary['sim_time_s']:.0f} s in {summary['wall_time_s']:.0f} s wall "
          f"({summary.get('real_time_factor', 0):.1f}x), outcome {summary['outcome']}, "
          f"{summary['steps']} steps, "
          f"{summary['bag_messages']} messages in {len(sizes)} splits")
    # The share follows the message rate (the run speeds up and slows down with the planner's load and
    # the machine's); the cost per message is what must not grow with the bag.
    first_k = statistics.mean(r[5] for r in rows[1:quarter + 1])  # the first window includes start-up
    last_k = statistics.mean(r[5] for r in rows[-quarter - 1:-1])  # the last one the end of the run
    print(f"recorder CPU share: first quarter {first_cpu:.1f} %, last quarter {last_cpu:.1f} %; "
          f"per 1000 messages: first quarter {first_k:.0f} ms, last quarter {last_k:.0f} ms "
          f"({'flat' if last_k <= 1.25 * first_k else 'GROWING'})")
    # The first splits embed less: topics join as the nodes come up. Judged from 10 % of the run on.
    steady = sizes[len(sizes) // 10:]
    mid = sizes[len(sizes) // 2]
    print(f"metadata embedded per split: first {sizes[0]} B, 10 % {steady[0]} B, middle {mid} B, "
          f"last {sizes[-1]} B, from 10 % on {min(steady)}..{max(steady)} B "
          f"({'flat' if max(steady) - min(steady) <= 64 else 'GROWING'}); "
          f"metadata.yaml {rows[-1][4]} B at the last sample "
          f"({rows[-1][4] / max(1, rows[-1][2]):.0f} B per split)")
    return 0 if summary["outcome"] == "reached" else 1


if __name__ == "__main__":
    sys.exit(main())
