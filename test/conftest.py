"""Fixtures for the whole suite: a private ROS_DOMAIN_ID per ROS test, clean shared memory,
and node processes whose output is shown when a test fails."""

from __future__ import annotations

import os
import shutil
import subprocess

import pytest

from ros_harness import GraphProbe, NodeProcess


def _shm_clean():
    # Killed DDS participants leave shared-memory segments that slow or confuse later ones.
    fastdds = shutil.which("fastdds")
    if fastdds:
        subprocess.run([fastdds, "shm", "clean"], capture_output=True, timeout=30, check=False)


@pytest.fixture(scope="session", autouse=True)
def clean_shared_memory():
    _shm_clean()
    yield
    _shm_clean()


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

    probe = GraphProbe(ros_domain)
    yield probe
    probe.close()


@pytest.hookimpl(hookwrapper=True, tryfirst=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    report = outcome.get_result()
    setattr(item, f"rep_{report.when}", report)


@pytest.fixture
def launch(request, ros_env):
    """Start node processes; all are stopped at teardown, and their output printed on failure."""
    from ros_harness import NodeProcess

    started: list[NodeProcess] = []

    def _launch(argv, label, env=None):
        proc = NodeProcess(argv, env or ros_env, label)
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
            print(f"\n----- output of {proc.label} (exit {proc.returncode}) -----\n{proc.output()}")
