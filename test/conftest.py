"""Fixtures for the whole suite: a private ROS_DOMAIN_ID per ROS test, clean shared memory,
and node processes whose output is shown when a test fails."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from auv_msgs_py.processes import GraphProbe, NodeProcess, shm_clean


@pytest.fixture(scope="session", autouse=True)
def clean_shared_memory():
    shm_clean()
    yield
    shm_clean()


@pytest.fixture(scope="session", autouse=True)
def warm_solver_cache():
    """Compile the default planner and tracker once, before any node process needs them.

    The compiled code is cached on disk (.cache/auv_core), so node processes started by the tests
    load it in milliseconds instead of each compiling it (tens of seconds on a fresh clone).
    """
    from auv_core.planner import EventTriggeredPlanner
    from auv_core.planner_params import PlannerParams
    from auv_core.tracker import LmpcTracker

    EventTriggeredPlanner(PlannerParams())
    LmpcTracker()


@pytest.fixture
def ros_domain(monkeypatch):
    """A ROS_DOMAIN_ID no other test process on this machine holds, set for child processes."""
    from domain_coordinator import domain_id

    with domain_id() as did:
        monkeypatch.setenv("ROS_DOMAIN_ID", str(did))
        monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        yield did


@pytest.fixture
def ros_env(ros_domain):
    """The environment for node subprocesses: this process's, with the private domain id."""
    return dict(os.environ)


@pytest.fixture
def graph_probe(ros_domain):
    """A GraphProbe (auv_msgs_py.processes) on the test's private domain."""
    with GraphProbe(ros_domain, "test_probe") as probe:
        yield probe


@pytest.hookimpl(hookwrapper=True, tryfirst=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    report = outcome.get_result()
    setattr(item, f"rep_{report.when}", report)


@pytest.fixture
def launch(request, ros_env, tmp_path):
    """Start processes (auv_msgs_py.processes.NodeProcess, output in the test's tmp_path); all are
    stopped at teardown (SIGINT, then SIGKILL of the group), and their output printed on failure."""
    started: list[NodeProcess] = []

    def _launch(argv, label, env=None):
        log = tmp_path / f"{label}.log"
        if log.exists():
            log = tmp_path / f"{label}-{len(started)}.log"
        proc = NodeProcess(argv, env or ros_env, label, log)
        started.append(proc)
        return proc

    yield _launch
    for proc in started:
        proc.stop()
    failed = any(
        getattr(request.node, f"rep_{when}", None) is not None
        and getattr(request.node, f"rep_{when}").failed
        for when in ("setup", "call")
    )
    if failed:
        for proc in started:
            print(f"\n----- output of {proc.name} (exit {proc.returncode}) -----\n{proc.output()}")


def script_module(name: str):
    """scripts/<name>.py as a module, for tests of its rules (scripts/ is not on the test path: it is
    otherwise run as a process; importing a script runs none of its ``__main__`` code)."""
    import importlib.util
    import sys
    from pathlib import Path

    spec = importlib.util.spec_from_file_location(
        name, Path(__file__).resolve().parents[1] / "scripts" / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # its dataclasses look their module up
    try:
        spec.loader.exec_module(module)
    finally:
        del sys.modules[name]
    return module


@pytest.fixture
def run_mission_module():
    """scripts/run_mission.py as a module."""
    return script_module("run_mission")


@pytest.fixture
def recorder_module():
    """scripts/bag_recorder.py as a module (importing it installs no signal handler)."""
    return script_module("bag_recorder")


#: Fixtures of tests that start node processes or join DDS (this file's).
_PROCESS_FIXTURES = frozenset({"ros_domain", "ros_env", "graph_probe", "launch"})

#: The xdist group of the tests run one at a time.
ALONE = "one_at_a_time"

#: Modules of test/ whose tests run real-time missions, SCHED_FIFO missions, kills and stops against
#: deadlines, latency measurements or wall-clock solver budgets: under pytest-xdist, one at a time.
ONE_AT_A_TIME = frozenset({
    "test_attacks", "test_input_boundary", "test_faults", "test_mission", "test_mission_process",
    "test_stack_done_when", "test_campaigns", "test_bag_recorder", "test_tracker_latency", "test_bench_tools",
})


def pytest_collection_modifyitems(config, items):
    """Under pytest-xdist (``make test``: ``-n 2 --dist loadgroup``) the tests of :data:`ONE_AT_A_TIME`,
    and those of test/core and test/msgs that join DDS, form one group, run in order on one worker as in
    a serial run: two such missions side by side starve each other's real-time steps (one of them
    under SCHED_FIFO starves everything) and solver budgets. Every other module is a group of its own
    (its fixtures built once), run on the other worker beside them: the in-process maths and adapters,
    and the lock-step missions and node start-ups, which a loaded core only slows."""
    here = Path(__file__).resolve().parent
    in_process = {here / "core", here / "msgs"}
    for item in items:
        path = Path(str(item.path)).resolve()
        joins_dds = (item.get_closest_marker("ros") is not None
                     or _PROCESS_FIXTURES.intersection(getattr(item, "fixturenames", ())))
        alone = ((path.parent == here and path.stem in ONE_AT_A_TIME)
                 or (path.parent in in_process and joins_dds))
        item.add_marker(pytest.mark.xdist_group(ALONE if alone else str(path.relative_to(here))))
    # The long group first (a stable sort: its own order and every module's stay as collected), so a
    # worker starts on it at once instead of after the in-process modules.
    items.sort(key=lambda item: item.get_closest_marker("xdist_group").args[0] != ALONE)
