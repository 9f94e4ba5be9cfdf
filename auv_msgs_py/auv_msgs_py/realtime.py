"""Real-time scheduling for a node process: every thread under SCHED_FIFO at one priority.

A lock-step step or a control period is a chain of wake-ups across processes (odometry → planner →
tracker → simulator); on a machine with fewer cores than busy processes, each wake-up can wait behind
the recorder, a supervisor or another user's job for a scheduler slice. Under ``SCHED_FIFO`` a woken
thread preempts every normal (``SCHED_OTHER``) one at once. This is what ros2_control's
``ros2_control_node`` does with its ``thread_priority`` parameter (default 50 there), and what
``thread_priority`` does for the suite's managed nodes (``lifecycle.ManagedNode``; default 0: off).

Every thread of the process is set, not only the control thread: a message's path through a node runs
in the middleware's receive thread, then in an executor thread, and a slow wake-up in either counts.
Threads created afterwards inherit the policy from the thread that creates them (POSIX's default
``PTHREAD_INHERIT_SCHED``).

Safe by construction: the suite's threads block in waits between messages; a thread that would spin
is bounded by the kernel's real-time throttling (``/proc/sys/kernel/sched_rt_runtime_us``, 95 % of each
second by default), which leaves the rest to normal processes. Permission: root, ``CAP_SYS_NICE`` or an
``rtprio`` limit (``/etc/security/limits.conf``: ``@realtime - rtprio 99``, as ros2_control's docs
ask); refused, the node goes on at normal priority and says so once.
"""

from __future__ import annotations

import argparse
import os

#: The highest SCHED_FIFO priority accepted (POSIX gives Linux 1..99).
MAX_PRIORITY = 99
PARAMETER = "thread_priority"
DESCRIPTION = (
    "SCHED_FIFO priority (1..99) for every thread of the node's process from activation on, as "
    "ros2_control_node's thread_priority; 0: normal scheduling. Needs root, CAP_SYS_NICE or an rtprio "
    "limit; refused, the node runs at normal priority and logs a warning")


def check_priority(priority: object) -> int:
    """``priority`` as an int in 0..:data:`MAX_PRIORITY`; ValueError naming the parameter otherwise."""
    if isinstance(priority, bool) or not isinstance(priority, int) or not 0 <= priority <= MAX_PRIORITY:
        raise ValueError(f"parameter {PARAMETER} must be an integer in 0..{MAX_PRIORITY}, got {priority!r}")
    return priority


def priority_argument(text: str) -> int:
    """argparse ``type`` of a script's ``--thread-priority``: :func:`check_priority` of ``text``."""
    try:
        return check_priority(int(text))
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer in 0..{MAX_PRIORITY}, got {text!r}") from None


def thread_ids() -> list[int]:
    """The kernel thread ids of this process's threads (Linux: ``/proc/self/task``)."""
    return sorted(int(name) for name in os.listdir("/proc/self/task"))


def apply_thread_priority(priority: int) -> str | None:
    """Put every thread of this process under SCHED_FIFO at ``priority`` (0: leave the scheduling as
    it is). Returns None when done (or nothing asked), else why it could not be done. The calling
    thread is tried first, so a refusal (permission) comes before any thread has changed."""
    priority = check_priority(priority)
    if priority == 0:
        return None
    if not hasattr(os, "sched_setscheduler") or not os.path.isdir("/proc/self/task"):
        return f"{PARAMETER} {priority}: SCHED_FIFO is not available on this system"
    param = os.sched_param(priority)
    for tid in [0, *thread_ids()]:  # 0: the calling thread
        try:
            os.sched_setscheduler(tid, os.SCHED_FIFO, param)
        except ProcessLookupError:
            continue  # a thread that ended meanwhile
        except OSError as err:
            return (f"{PARAMETER} {priority}: SCHED_FIFO refused ({err.strerror}); running at normal "
                    "priority (needs root, CAP_SYS_NICE or an rtprio limit in /etc/security/limits.conf)")
    return None


def thread_policies() -> dict[int, tuple[int, int]]:
    """{thread id: (policy, priority)} of this process's threads now (``os.SCHED_*`` constants)."""
    out = {}
    for tid in thread_ids():
        try:
            out[tid] = (os.sched_getscheduler(tid), os.sched_getparam(tid).sched_priority)
        except ProcessLookupError:
            continue
    return out
