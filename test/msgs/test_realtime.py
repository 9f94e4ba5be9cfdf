"""thread_priority's system side (auv_msgs_py.realtime), without ROS: every thread of the process under
SCHED_FIFO, threads started later included; a refusal said and nothing changed; bad values named."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys

import pytest

from auv_msgs_py import realtime

#: Applies the priority given on the command line, starts a thread after it, prints what it returned
#: and the threads' policies.
CHILD = """
import json, sys, threading
from auv_msgs_py import realtime
before = threading.Event(); before_thread = threading.Thread(target=before.wait); before_thread.start()
refused = realtime.apply_thread_priority(int(sys.argv[1]))
after = threading.Event(); after_thread = threading.Thread(target=after.wait); after_thread.start()
policies = sorted(set(realtime.thread_policies().values()))
threads = len(realtime.thread_ids())  # before the two are let go: a thread that ended is not listed
before.set(); after.set()
print(json.dumps({"refused": refused, "threads": threads, "policies": policies}))
"""


def _child(priority: int, prefix: tuple[str, ...] = ()) -> dict:
    out = subprocess.run([*prefix, sys.executable, "-c", CHILD, str(priority)], capture_output=True,
                         text=True, timeout=60, check=True)
    return json.loads(out.stdout)


def _allowed(priority: int) -> bool:
    import resource

    return os.geteuid() == 0 or resource.getrlimit(resource.RLIMIT_RTPRIO)[0] >= priority


def test_every_thread_and_every_later_one_runs_under_sched_fifo():
    got = _child(9)
    assert got["threads"] == 3  # main, one started before, one after
    if _allowed(9):
        assert got["refused"] is None
        assert got["policies"] == [[os.SCHED_FIFO, 9]]
    else:
        assert "SCHED_FIFO refused" in got["refused"]
        assert got["policies"] == [[os.SCHED_OTHER, 0]]


def test_zero_leaves_the_scheduling_alone():
    got = _child(0)
    assert got["refused"] is None and got["policies"] == [[os.SCHED_OTHER, 0]]


#: Runs a command as this root user without CAP_SYS_NICE (util-linux's setpriv): SCHED_FIFO refused.
WITHOUT_SYS_NICE = ("setpriv", "--bounding-set", "-sys_nice", "--inh-caps", "-sys_nice")


@pytest.mark.skipif(os.geteuid() != 0 or shutil.which("setpriv") is None,
                    reason="dropping CAP_SYS_NICE needs root and setpriv")
def test_without_the_permission_it_says_why_and_changes_nothing():
    got = _child(9, WITHOUT_SYS_NICE)
    assert got["refused"].startswith("thread_priority 9: SCHED_FIFO refused (Operation not permitted)")
    assert got["policies"] == [[os.SCHED_OTHER, 0]]


@pytest.mark.parametrize("bad", [-1, 100, True, 1.5, "5"])
def test_a_bad_priority_is_refused_naming_the_parameter(bad):
    with pytest.raises(ValueError, match=r"parameter thread_priority must be an integer in 0\.\.99, got"):
        realtime.check_priority(bad)


@pytest.mark.parametrize("text", ["100", "-1", "x", "2.5"])
def test_a_scripts_bad_thread_priority_option_is_refused_naming_the_value(text):
    import argparse

    ap = argparse.ArgumentParser(prog="run_mission.py", exit_on_error=False)
    ap.add_argument("--thread-priority", type=realtime.priority_argument, default=0)
    assert ap.parse_args(["--thread-priority", "20"]).thread_priority == 20
    refused = rf"must be an integer in 0\.\.99, got '{re.escape(text)}'"
    with pytest.raises(argparse.ArgumentError, match=refused):
        ap.parse_args(["--thread-priority", text])
