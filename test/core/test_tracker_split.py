"""The LMPC's real-time iteration split into preparation and feedback (issue 16, ``TrackerParams.rti_split``):
the feedback phase is the full RTI's QP to first order in the measured state, it tracks as well, and any
step it was not prepared for falls back to the full step."""

from __future__ import annotations

import numpy as np
import pytest

from auv_core.config import Timing
from auv_core.models import FalconParams, falcon_step
from auv_core.reference import SineReference
from auv_core.tracker import LmpcTracker, TrackerParams
from auv_core.tracking_loop import run_tracking_loop

MODEL = FalconParams()
X0 = np.array([0.0, 0.0, np.pi / 3, 0.0, 0.0, 0.0])
T = Timing.period


def _rmse_mm(run) -> float:
    after = run.times >= 2.0 - 1e-9  # after the initial transient, as the Section 5.2 table
    d = run.states[:-1][after, :2] - run.references[:-1][after, :2]
    return 1e3 * float(np.sqrt(np.mean(np.sum(d * d, axis=1))))


@pytest.mark.parametrize("estimating", [False, True])
def test_split_tracks_the_sine_as_well_as_the_full_rti_with_every_step_prepared(estimating):
    reference = SineReference()
    runs = {}
    for split in (False, True):
        tracker = LmpcTracker(TrackerParams(rti_split=split, disturbance_estimation=estimating))
        tracker.set_reference(reference)
        runs[split] = run_tracking_loop(tracker, reference, X0, 120, T, Timing.plant_substeps, MODEL)
        assert tracker.fallback_count == 0
    steps = runs[True].steps
    assert [s.prepared for s in steps] == [False] + [True] * 119  # the first step has nothing prepared
    assert all(s.contraction_ok for s in steps)  # the contraction row is the measured state's, exactly
    assert _rmse_mm(runs[True]) <= 1.05 * _rmse_mm(runs[False])
    # the plant differs from the one-step model prediction only a little: so do the wrenches
    assert np.max(np.abs(runs[True].taus - runs[False].taus)) < 50.0


def test_when_the_plant_does_what_the_model_predicted_the_feedback_is_the_full_rti_step():
    reference = SineReference()
    split = LmpcTracker(TrackerParams(rti_split=True))
    full = LmpcTracker(TrackerParams())
    for tracker in (split, full):
        tracker.set_reference(reference)
    x, t = X0.copy(), 0.0
    for _ in range(15):
        a, b = split.step(t, x), full.step(t, x)
        np.testing.assert_allclose(a.tau, b.tau, rtol=0, atol=1e-6)
        # the state the split tracker linearised about: the model's one-step prediction (falcon_step, one
        # RK4 step, as the OCP predicts); a plant that does exactly this makes the first-order term vanish
        assert split.prepare()
        x = falcon_step(x, a.tau, T, MODEL)
        t += T
    assert split.step(t, x).prepared


def test_a_step_it_was_not_prepared_for_is_a_full_step():
    reference = SineReference()
    tracker = LmpcTracker(TrackerParams(rti_split=True))
    tracker.set_reference(reference)
    r = tracker.step(0.0, X0)
    assert tracker.prepare() and not tracker.prepare()  # one preparation per step; the second keeps it
    x = falcon_step(X0, r.tau, T, MODEL, substeps=10)
    r = tracker.step(T, x)
    assert r.prepared
    assert tracker.prepare()
    x = falcon_step(x, r.tau, T, MODEL, substeps=10)
    late = tracker.step(3 * T, x)  # a lost odometry message: not the prepared time (2 T)
    assert not late.prepared and np.all(np.isfinite(late.tau))
    assert tracker.prepare()
    tracker.set_reference(SineReference(), reset_integral=False)  # a new plan between the phases
    assert not tracker.step(4 * T, x).prepared
    assert not LmpcTracker(TrackerParams()).prepare()  # split off: prepare() does nothing


def test_split_needs_a_real_time_iteration():
    with pytest.raises(ValueError, match="rti_split.*ipopt"):
        TrackerParams(rti_split=True, solver="ipopt")
    with pytest.raises(ValueError, match="rti_split.*sqp_iterations 2"):
        TrackerParams(rti_split=True, sqp_iterations=2)
    with pytest.raises(ValueError, match="rti_split must be a bool"):
        TrackerParams(rti_split="yes")
