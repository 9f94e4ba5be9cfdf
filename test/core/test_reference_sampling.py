"""The per-plan table and the written-out sine (issue 16) sample what the former formulas sampled.

The former ``PlanReference.sample`` / ``SineReference.sample`` (before issue 16: a np.where per input,
the sine's products with its constant ẋ, ẍ formed per time, τ_D stacked through broadcast arrays) are
kept here verbatim as the oracle, on random plans (planned inputs and bare poses), at times before,
inside and after each plan, on its stamps exactly, and on a one-pose and a two-pose plan.
"""

from __future__ import annotations

import numpy as np
import pytest

from auv_core.backend import NUMPY
from auv_core.geometry import wrap_angle
from auv_core.models import DEFAULT_FALCON, FalconParams, falcon_wrench
from auv_core.plan import Plan
from auv_core.reference import PlanReference, SineReference, station_reference, time_parameterise


def _old_assemble(t, x, y, psi, speed, speed_rate, xdot, ydot, xddot, yddot, r, rdot, params):
    tau = falcon_wrench([speed, 0.0, r], [speed_rate, 0.0, rdot], params, NUMPY)
    wrench = np.stack(np.broadcast_arrays(*tau), axis=1)
    state = np.stack([x, y, psi, speed, np.zeros_like(t), r], axis=1)
    terms = np.stack([x, y, psi, xdot, ydot, xddot, yddot, r, rdot], axis=1)
    return state, wrench, terms


def _old_plan_sample(ref: PlanReference, times):
    t = np.atleast_1d(np.asarray(times, dtype=float))
    nseg = ref._v.size
    before = t < ref._times[0]
    after = t >= ref._times[-1]
    moving = ~(before | after)
    seg = np.clip(np.searchsorted(ref._times, t, side="right") - 1, 0, max(nseg - 1, 0))
    anchor = np.where(after, len(ref._times) - 1, np.where(before, 0, seg))
    base = ref._poses[anchor]
    if nseg == 0:
        zeros = np.zeros_like(t)
        v = w = vdot = wdot = tau = zeros
    else:
        v = np.where(moving, ref._v[seg], 0.0)
        w = np.where(moving, ref._w[seg], 0.0)
        vdot = np.where(moving, ref._vdot[seg], 0.0)
        wdot = np.where(moving, ref._wdot[seg], 0.0)
        tau = np.where(moving, t - ref._times[seg], 0.0)
    turn = w * tau
    chord_heading = base[:, 2] + 0.5 * turn
    chord = v * tau * np.sinc(0.5 * turn / np.pi)
    x = base[:, 0] + chord * np.cos(chord_heading)
    y = base[:, 1] + chord * np.sin(chord_heading)
    psi = base[:, 2] + turn
    c, s = np.cos(psi), np.sin(psi)
    xd, yd = v * c, v * s
    xdd = vdot * c - v * w * s
    ydd = vdot * s + v * w * c
    return _old_assemble(t, x, y, wrap_angle(psi), v, vdot, xd, yd, xdd, ydd, w, wdot, ref.params)


def _old_sine_sample(ref: SineReference, times):
    t = np.atleast_1d(np.asarray(times, dtype=float))
    a, amp, w = ref.x_speed, ref.amplitude, ref.frequency
    sin, cos = np.sin(w * t), np.cos(w * t)
    x, y = a * t, amp * sin
    xd, yd = np.full_like(t, a), amp * w * cos
    xdd, ydd = np.zeros_like(t), -amp * w * w * sin
    yddd = -amp * w**3 * cos
    speed_sq = xd * xd + yd * yd
    speed = np.sqrt(speed_sq)
    cross = xd * ydd - yd * xdd
    speed_rate = (xd * xdd + yd * ydd) / speed
    r = cross / speed_sq
    rdot = (xd * yddd) / speed_sq - cross * 2.0 * (xd * xdd + yd * ydd) / speed_sq**2
    psi = np.arctan2(yd, xd)
    return _old_assemble(t, x, y, psi, speed, speed_rate, xd, yd, xdd, ydd, r, rdot, ref.params)


def _assert_same(sample, old):
    for new, ref in zip((sample.state, sample.wrench, sample.terms), old, strict=True):
        assert new.shape == ref.shape
        np.testing.assert_allclose(new, ref, rtol=1e-14, atol=1e-12)


def _query_times(plan: Plan, rng: np.random.Generator) -> np.ndarray:
    span = plan.end_time - plan.times[0]
    inside = rng.uniform(plan.times[0], plan.end_time, 40)
    ends = [plan.times[0] - 1.0, plan.times[0], plan.end_time, plan.end_time + 2.0,
            np.nextafter(plan.end_time, -np.inf)]
    return np.concatenate([inside, plan.times, ends, plan.times[0] + span * np.linspace(-0.2, 1.2, 11)])


@pytest.mark.parametrize("seed", range(6))
def test_plan_sample_equals_the_former_formula_on_random_plans(seed):
    rng = np.random.default_rng(seed)
    count = int(rng.integers(2, 15))
    poses = np.cumsum(rng.normal(0.0, 0.6, (count, 3)), axis=0)
    timed = time_parameterise(poses, float(rng.uniform(-5, 5)))
    planned = Plan(timed.times, timed.poses, rng.normal(0.0, 0.4, (len(timed) - 1, 2)))  # own (v, ω)
    model = FalconParams(M_x=float(rng.uniform(200, 400)))
    for plan in (timed, planned):
        ref = PlanReference(plan, model)
        times = _query_times(plan, rng)
        _assert_same(ref.sample(times), _old_plan_sample(ref, times))


def test_plan_sample_equals_the_former_formula_on_short_plans_and_scalars():
    rng = np.random.default_rng(7)
    one = station_reference((1.0, -2.0, 3.0))
    two = PlanReference(Plan(np.array([1.0, 3.0]), np.array([[0.0, 0.0, 0.0], [1.0, 0.5, 0.4]])))
    for ref in (one, two):
        times = np.concatenate([[-1e9, 0.0, 1.0, 3.0, 1e9], rng.uniform(-2, 6, 30)])
        _assert_same(ref.sample(times), _old_plan_sample(ref, times))
        _assert_same(ref.sample(2.0), _old_plan_sample(ref, 2.0))  # a scalar time: one row
    held = one.sample([0.0, 5.0])
    np.testing.assert_array_equal(held.pose, [[1.0, -2.0, wrap_angle(3.0)]] * 2)
    np.testing.assert_array_equal(held.wrench, 0.0)


def test_sine_sample_equals_the_former_formula():
    rng = np.random.default_rng(11)
    times = np.concatenate([[0.0], rng.uniform(-30, 300, 200)])
    for ref in (SineReference(), SineReference(0.3, -2.0, 1.3, DEFAULT_FALCON), SineReference(1.0, 0.0, 0.5)):
        _assert_same(ref.sample(times), _old_sine_sample(ref, times))
