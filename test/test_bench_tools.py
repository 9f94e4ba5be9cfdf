"""The measuring tools of docs/PERFORMANCE.md: the bare lock-step bench_mission compares missions with,
and the per-thread profiles profile_mission reads."""

import json
import pstats
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


@pytest.mark.ros
@pytest.mark.parametrize("topology", [[], ["--chain"]], ids=["pair", "chain"])
def test_the_bare_lockstep_acks_every_step_and_reports_its_rate(ros_env, topology):
    """Both the two-process pair and the three-process chain (the controller answers only once the
    planner's note of the step came too) reach the last of their 30 steps, each acked once."""
    proc = subprocess.run([sys.executable, REPO / "scripts" / "bare_lockstep.py", "--steps", "30", "--json",
                           *topology], env=ros_env, capture_output=True, text=True, timeout=120, check=False)
    assert proc.returncode == 0, proc.stderr[-2000:]
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    assert result["steps"] == 30 and result["sim_s"] == pytest.approx(6.0)
    assert result["wall_s"] > 0 and result["rtf"] == pytest.approx(result["sim_s"] / result["wall_s"])


def test_thread_profiles_see_work_done_in_other_threads(tmp_path):
    # In a child: the profiles hook every thread of the process it is created in.
    script = textwrap.dedent("""
        import os, sys, threading
        os.environ["AUV_PROFILE_DIR"] = sys.argv[1]
        from auv_msgs_py.node_runtime import ThreadProfiles
        profiles = ThreadProfiles.from_env()
        def busy_in_worker_thread():
            return sum(i * i for i in range(200000))
        worker = threading.Thread(target=busy_in_worker_thread)
        worker.start(); worker.join()
        print(profiles.dump("probe"))
    """)
    proc = subprocess.run([sys.executable, "-c", script, str(tmp_path)], capture_output=True, text=True,
                          timeout=60, check=False)
    assert proc.returncode == 0, proc.stderr[-2000:]
    path = Path(proc.stdout.strip().splitlines()[-1])
    assert path.parent == tmp_path and path.name.startswith("probe-")
    stats = pstats.Stats(str(path)).stats  # type: ignore[attr-defined]
    worker = [v for k, v in stats.items() if k[2] == "busy_in_worker_thread"]
    assert worker and worker[0][1] == 1 and worker[0][3] > 0  # one call, CPU time counted


def test_solve_step_spans_time_the_planners_step_and_the_plans_way_to_the_tracker(tmp_path):
    """profile_mission --trace's solve-step figures, on traces made up for 10 steps of 10 ms with a
    solve at step 6: only that step counts, each span from its own events."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("profile_mission", REPO / "scripts" / "profile_mission.py")
    assert spec is not None and spec.loader is not None
    profile = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(profile)
    sim, planner, tracker = [], [], []
    for k in range(10):
        t = 0.01 * k
        sim.append([t, "pub /odom"])
        planner += [[t + 0.001, "run _deliver /obstacles"],
                    [t + 0.002 + 0.003 * (k == 6), "pub /planner_step"]]
        tracker.append([t + 0.0025 + 0.004 * (k == 6), "run _deliver /planner_step"])
        if k == 6:
            planner.append([t + 0.004, "pub /plan"])
            tracker += [[t + 0.0045, "take /plan"], [t + 0.0050, "post /plan"]]
    for name, events in (("auv_sim-1", sim), ("empc_planner-2", planner), ("lmpc_tracker-3", tracker)):
        (tmp_path / f"{name}.trace.json").write_text(json.dumps(events))
    spans = profile.solve_step_spans(tmp_path)
    assert spans["planner"] == pytest.approx([4.0]) and spans["plan_to_tracker"] == pytest.approx([2.5])
    assert spans["tracker_plan_check"] == pytest.approx([0.5])
