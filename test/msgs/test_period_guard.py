"""The lock-step period guard: the first odometry interval decides, a repeated stamp decides nothing."""

from __future__ import annotations

import pytest

from auv_msgs_py.node_runtime import FatalNodeError, LockstepPeriodGuard


def test_another_period_is_refused_naming_both_values():
    guard = LockstepPeriodGuard("lmpc_tracker", "sample_time", 0.1)
    guard.observe(1.0)
    named = r"sample_time\) has 0\.1 s but the simulator \(odometry step\) has 0\.(2|1999)"
    with pytest.raises(FatalNodeError, match=named):
        guard.observe(1.2)


def test_the_same_odometry_twice_is_no_interval():
    guard = LockstepPeriodGuard("lmpc_tracker", "sample_time", 0.2)
    guard.observe(1.0)
    guard.observe(1.0)  # delivered twice under load: was "period mismatch ... 0.0 s"
    guard.observe(0.8)  # older: not an interval either
    guard.observe(1.2)  # the first true interval: the period agrees
    guard.observe(1.3)  # decided once: later gaps (a lost message) are not periods
