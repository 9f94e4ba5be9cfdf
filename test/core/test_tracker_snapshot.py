"""A tracker's step state taken and put back (``LmpcTracker.snapshot`` / ``restore``, issue 16): a step
computed ahead and then not used must leave no trace, bit for bit, in every configuration whose state
a step changes (the ISMC integral, the observer, the thruster lag, the last wrench of R_Δ, the RTI
split's preparation, the counters of a fallback)."""

from __future__ import annotations

import numpy as np
import pytest

from auv_core.config import Timing
from auv_core.disturbance import ObserverParams
from auv_core.models import FalconParams, falcon_step
from auv_core.reference import SineReference
from auv_core.tracker import LmpcTracker, TrackerParams

MODEL = FalconParams()
T = Timing.period
CONFIGURATIONS = {
    "paper": {},
    "observer with delay": {"disturbance_estimation": True, "observer": ObserverParams(delay_steps=2)},
    "thruster lag and input rate": {"thruster_time_constant": 0.3, "input_rate_weights": (1e-3, 1e-3, 1e-3)},
    "rti split": {"rti_split": True},
    "fallbacks": {"max_solve_time": 1e-9},  # every solve over budget: sat(τ_h), counted by reason
}


@pytest.mark.parametrize("settings", CONFIGURATIONS.values(), ids=CONFIGURATIONS.keys())
def test_a_step_taken_back_changes_nothing_that_follows(settings):
    reference = SineReference()
    plain, ahead = (LmpcTracker(TrackerParams(**settings)) for _ in range(2))
    for tracker in (plain, ahead):
        tracker.set_reference(reference)
    x = np.array([0.0, 0.05, np.pi / 3, 0.0, 0.0, 0.0])
    rng = np.random.default_rng(3)
    differed = 0
    for k in range(12):
        t = k * T
        # A step computed ahead at another state (a different answer), then taken back.
        before = ahead.snapshot()
        guess = ahead.step(t, x + rng.normal(0.0, 0.05, 6))
        ahead.prepare()
        ahead.restore(before)
        a, b = ahead.step(t, x), plain.step(t, x)
        differed += not np.array_equal(guess.tau_sequence, a.tau_sequence)
        assert np.array_equal(a.tau, b.tau) and np.array_equal(a.tau_sequence, b.tau_sequence), k
        # (a reason may carry a measured time: compared up to it)
        assert (a.fallback, a.reason.split(" (")[0], a.lyapunov, a.prepared) == (
            b.fallback, b.reason.split(" (")[0], b.lyapunov, b.prepared)
        assert np.array_equal(a.disturbance, b.disturbance) and np.array_equal(ahead.integral, plain.integral)
        for tracker in (plain, ahead):
            tracker.prepare()
        x = falcon_step(x, a.tau, T, MODEL, substeps=10)
    # the steps taken back were other steps (with the observer fewer: its gate refuses most of those
    # measurements, so what they change there is its counters and its delay line)
    assert differed >= 3
    assert (ahead.step_count, ahead.fallback_count, ahead.fallback_reasons) == (
        plain.step_count, plain.fallback_count, plain.fallback_reasons)
    if settings.get("max_solve_time"):
        assert plain.fallback_count == 12


def test_a_snapshot_restores_more_than_once_and_forgets_what_came_after():
    tracker = LmpcTracker(TrackerParams(disturbance_estimation=True))
    tracker.set_reference(SineReference())
    x = np.array([0.0, 0.0, 0.2, 0.1, 0.0, 0.0])
    tracker.step(0.0, x)
    snap = tracker.snapshot()
    first = tracker.step(T, x)
    tracker.restore(snap)
    tracker.late_attribute = 1  # set after the snapshot: gone with the restore
    tracker.restore(snap)
    assert not hasattr(tracker, "late_attribute")
    assert np.array_equal(tracker.step(T, x).tau, first.tau)
    tracker.restore(snap)
    assert tracker.step_count == 1 and np.array_equal(tracker.step(T, x).tau, first.tau)
