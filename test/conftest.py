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


def pytest_collection_modifyitems(config, items):
    """Under pytest-xdist (``make test``: ``-n 2 --dist loadgroup``) the tests that start processes, join
    DDS or time themselves against the wall clock form one group, run one after another on one worker
    as in a serial run: two missions side by side, one of them under SCHED_FIFO, starve each other's
    real-time steps and solver budgets. Everything else (test/core, test/msgs without DDS: the
    in-process maths and adapters) runs on the other worker beside them, one module per group so that
    a module's fixtures are built once."""
    here = Path(__file__).resolve().parent
    in_process = {here / "core", here / "msgs"}
    for item in items:
        path = Path(str(item.path)).resolve()
        alone = (item.get_closest_marker("ros") is not None
                 or _PROCESS_FIXTURES.intersection(getattr(item, "fixturenames", ()))
                 or path.parent not in in_process)
        item.add_marker(pytest.mark.xdist_group("processes" if alone else path.stem))
