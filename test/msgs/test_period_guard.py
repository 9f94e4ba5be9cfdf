"""The lock-step period guard: it decides on the shortest of the first intervals; a repeated stamp or
a lost message decides nothing."""

from __future__ import annotations

import pytest

from auv_msgs_py.node_runtime import PERIOD_INTERVALS, FatalNodeError, LockstepPeriodGuard


def test_another_period_is_refused_naming_both_values():
    guard = LockstepPeriodGuard("lmpc_tracker", "sample_time", 0.1)
    for k in range(PERIOD_INTERVALS):
        guard.observe(1.0 + 0.2 * k)
    named = r"sample_time\) has 0\.1 s but the simulator \(odometry step\) has 0\.(2|1999)"
    with pytest.raises(FatalNodeError, match=named):
        guard.observe(1.0 + 0.2 * PERIOD_INTERVALS)


def test_a_repeated_stamp_or_a_lost_odometry_is_no_other_period():
    guard = LockstepPeriodGuard("lmpc_tracker", "sample_time", 0.2)
    guard.observe(1.0)
    guard.observe(1.0)  # delivered twice under load: was "period mismatch ... 0.0 s"
    guard.observe(0.8)  # older: not an interval either
    guard.observe(1.4)  # one odometry lost under a flood (real time): was "period mismatch ... 0.4 s"
    for k in range(1, 2 * PERIOD_INTERVALS):
        guard.observe(1.4 + 0.2 * k)  # the period agrees: decided, no exit
