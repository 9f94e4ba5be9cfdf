"""LMPC tracker (SPEC §8, §11): contraction on every step, the τ_h fallback, validation, plan changes."""

from __future__ import annotations

import time

import numpy as np
import pytest

from auv_core.config import Timing
from auv_core.geometry import wrap_angle
from auv_core.ismc import IsmcGains, evaluate
from auv_core.models import FalconParams, falcon_step
from auv_core.reference import SineReference
from auv_core.tracker import LmpcTracker, TrackerParams

MODEL = FalconParams()
GAINS = IsmcGains()
X0 = np.array([0.0, 0.0, np.pi / 3, 0.0, 0.0, 0.0])


def _closed_loop(tracker, reference, steps, x0=X0, check=None):
    tracker.set_reference(reference)
    x, t, results = x0.copy(), 0.0, []
    for _ in range(steps):
        result = tracker.step(t, x)
        if check:
            check(t, x, result)
        results.append(result)
        x = falcon_step(x, result.tau, tracker.params.sample_time, MODEL, substeps=10)
        t += tracker.params.sample_time
    return x, results


@pytest.mark.parametrize("rho", [1.0, 0.3])
def test_contraction_holds_on_every_step(rho):
    """Recompute sᵀṡ independently (numpy law, the tracker's integral) and check the §11 bound each step."""
    params = TrackerParams(rho=rho)
    tracker = LmpcTracker(params)
    reference = SineReference()
    tau_max = np.array(params.tau_max)
    worst = []

    def check(t, x, result):
        terms = reference.sample([t]).terms[0]
        z = tracker.integral
        law = evaluate(x, terms, z, GAINS, MODEL)
        s, a, g = np.array(law.s), np.array(law.a), np.array(law.G, dtype=float)
        tau_h = np.clip(law.tau_h, -tau_max, tau_max)
        vdot_h = s @ (a + g @ tau_h)
        bound = max(rho * vdot_h, vdot_h)
        vdot = s @ (a + g @ result.tau)
        assert np.all(np.isfinite(result.tau)) and np.all(np.abs(result.tau) <= tau_max)
        assert result.contraction_ok
        assert vdot <= bound + 1e-6 * (1 + abs(s @ a) + abs(bound)), (t, vdot, bound)
        assert result.vdot == pytest.approx(vdot, rel=1e-8, abs=1e-10)
        worst.append(vdot - bound)

    x_end, results = _closed_loop(tracker, reference, 120, check=check)
    assert tracker.fallback_count == 0, tracker.fallback_reasons
    assert sum(r.fallback for r in results) == 0
    # the LMPC tracks: the final position error is at the millimetre level
    assert np.hypot(*(x_end[:2] - reference.sample([24.0]).state[0, :2])) < 0.01
    # the constraint is really active in part of the run (else the test would prove nothing)
    assert np.sum(np.array(worst) > -1e-6) >= 10


def test_without_contraction_tracks_tighter():
    """The comparison row (SPEC §11): plain MPC is not bound by sᵀṡ ≤ V̇_h and tracks tighter."""
    reference = SineReference()
    errors = {}
    for use in (True, False):
        tracker = LmpcTracker(TrackerParams(use_contraction=use))
        x_end, results = _closed_loop(tracker, reference, 60)
        errors[use] = np.hypot(*(x_end[:2] - reference.sample([12.0]).state[0, :2]))
        assert tracker.fallback_count == 0
    assert errors[False] < errors[True]


def test_iteration_budget_zero_falls_back_to_clipped_tau_h():
    tracker = LmpcTracker(TrackerParams(max_qp_iterations=0))
    reference = SineReference()
    tau_max = np.array(tracker.params.tau_max)

    def check(t, x, result):
        terms = reference.sample([t]).terms[0]
        expected = np.clip(evaluate(x, terms, tracker.integral, GAINS, MODEL).tau_h, -tau_max, tau_max)
        assert result.fallback and result.reason.startswith("solver failed")
        np.testing.assert_allclose(result.tau, expected, rtol=1e-9, atol=1e-9)
        assert np.all(np.isfinite(result.tau))

    _closed_loop(tracker, reference, 15, check=check)
    assert tracker.fallback_count == 15
    assert tracker.fallback_reasons["solver failed"] == 15


@pytest.mark.parametrize("clock, falls_back", [(time.perf_counter, True), (time.thread_time, False)],
                         ids=["wall clock (a vehicle)", "thread CPU time (a campaign)"])
def test_a_solve_held_up_past_the_budget_falls_back_only_by_the_wall_clock(clock, falls_back):
    """Step 3's QP is held up 0.15 s (a preempted process: no CPU used) against a 0.1 s budget. Timed by
    the wall clock it is late and the step falls back to τ_h; timed by the thread's CPU time (what a
    campaign gives) it is on time, and every wrench is the unhindered tracker's."""
    reference = SineReference()
    _, unhindered = _closed_loop(LmpcTracker(), reference, 5)
    tracker = LmpcTracker(budget_clock=clock)
    run_qp, calls = tracker._run_qp, []

    def held_up():
        calls.append(None)
        if len(calls) == 3:
            time.sleep(0.15)
        return run_qp()

    tracker._run_qp = held_up  # type: ignore[method-assign]
    _, results = _closed_loop(tracker, reference, 5)
    assert [r.fallback for r in results] == [False, False, falls_back, False, False]
    if falls_back:
        assert results[2].reason.startswith("time budget exceeded"), results[2].reason
    else:
        for got, want in zip(results, unhindered, strict=True):
            np.testing.assert_array_equal(got.tau, want.tau)


def test_a_failed_daqp_qp_names_its_status_and_the_next_step_solves_again():
    # DAQP raises on a failure (its stats are read only then): the step falls back with DAQP's status,
    # the solver object stays usable, and a step whose QP is solvable is accepted (issue 16).
    reference = SineReference()
    tracker = LmpcTracker(TrackerParams(max_qp_iterations=0))
    tracker.set_reference(reference)
    failed = tracker.step(0.0, X0)
    assert failed.fallback and failed.reason == "solver failed (-4)"  # DAQP_EXIT_ITERLIMIT
    assert failed.iterations == 1
    tracker = LmpcTracker(TrackerParams())
    tracker.set_reference(reference)
    assert not tracker.step(0.0, X0).fallback
    tracker._qp.inputs[4][:] = -1e9  # the contraction row made infeasible in the buffers: DAQP fails
    _, _, failure = tracker._run_qp()
    assert failure is not None and failure.startswith("solver failed (")
    solved = tracker.step(Timing.period, X0)  # the same solver object: the next QP is solved
    assert not solved.fallback and solved.reason == "" and solved.iterations == 1
    # the iteration count DAQP does not give: CasADi's interface reports -1 (counted as one QP)
    assert tracker._qp.stats()["iter_count"] == -1 and tracker._qp.stats()["success"]


def test_the_ocp_forms_the_references_feedforward_wrench():
    # τ_D is formed inside the compiled OCP from (u_D, u̇_D, r_D, ṙ_D) (issue 16): at u = 0 the input
    # residuals are −√R·τ_D, which must be the sample's own τ_D (ReferenceSample.wrench) to round-off.
    from auv_core.reference import PlanReference, time_parameterise

    rng = np.random.default_rng(5)
    model = FalconParams(M_x=300.0, D_u=80.0)
    tracker = LmpcTracker(TrackerParams(input_rate_weights=(0.0, 0.0, 0.0), compile=False), model)
    n = tracker.params.horizon
    plan = time_parameterise(np.cumsum(rng.normal(0.0, 0.5, (8, 3)), axis=0), 0.0, nominal_speed=0.8)
    for reference in (SineReference(0.7, 1.5, 0.8, model), PlanReference(plan, model)):
        sample = reference.sample(1.3 + np.arange(n) * tracker.params.sample_time)
        tracker._parameter_vector(X0, sample.terms[0], sample, tracker._step_data.inputs[1])
        tracker._step_data.inputs[0][:] = 0.0
        res = tracker._step_data()[0]
        tau_d = -res[-3 * n:].reshape(n, 3) / np.sqrt(tracker.params.input_weights)
        assert np.any(np.abs(sample.wrench) > 1.0)
        np.testing.assert_allclose(tau_d, sample.wrench, rtol=1e-9, atol=1e-9)


def test_nan_solver_output_is_never_applied():
    tracker = LmpcTracker(TrackerParams())
    real_qp = tracker._qp

    class NanQp:
        inputs = real_qp.inputs

        def __call__(self):
            outputs = real_qp()
            outputs[0][:] = np.nan
            return outputs

        def stats(self):
            return {"success": True, "iter_count": 1}

    tracker._qp = NanQp()
    _, results = _closed_loop(tracker, SineReference(), 5)
    assert all(r.fallback and r.reason == "non-finite solver output" for r in results)
    assert all(np.all(np.isfinite(r.tau)) for r in results)
    assert tracker.fallback_count == 5


def test_ipopt_iteration_budget_zero_falls_back():
    tracker = LmpcTracker(TrackerParams(solver="ipopt", max_nlp_iterations=0))
    _, results = _closed_loop(tracker, SineReference(), 3)
    assert all(r.fallback for r in results) and tracker.fallback_count == 3
    assert all(np.all(np.isfinite(r.tau)) for r in results)


def test_ipopt_agrees_with_rti():
    reference = SineReference()
    ends = []
    for solver in ("rti-daqp", "ipopt"):
        tracker = LmpcTracker(TrackerParams(solver=solver))
        x_end, _ = _closed_loop(tracker, reference, 25)
        assert tracker.fallback_count == 0
        ends.append(x_end)
    assert np.hypot(*(ends[0][:2] - ends[1][:2])) < 2e-3


@pytest.mark.parametrize(
    "field,value",
    [("horizon", 1), ("rho", 1.5), ("rho", 0.0), ("solver", "hpipm"), ("tau_max", (1.0, 2.0)),
     ("sample_time", -0.2), ("max_qp_iterations", -1), ("state_weights", (1, 1, 1, 1, 1, float("nan")))],
)
def test_validation_names_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        TrackerParams(**{field: value})


def test_horizon_and_period_default_to_the_timing_spine():
    params, timing = TrackerParams(), Timing()
    assert (params.horizon, params.sample_time) == (timing.tracker_horizon, timing.period)


def test_compiled_contraction_data_follows_a_modified_model():
    """The OCP's τ_h and sᵀṡ come from the model the tracker is given (no coefficient baked in)."""
    model = FalconParams(M_x=350.0, M_y=520.0, M_psi=35.0, X_u=40.0, D_u=300.0, D_v=450.0, N_r=6.0)
    tracker = LmpcTracker(TrackerParams(compile=False), model=model)
    reference = SineReference(params=model)
    tau_max = np.array(tracker.params.tau_max)
    tracker.set_reference(reference)
    x, t = X0.copy(), 0.0
    for _ in range(4):
        result = tracker.step(t, x)
        law = evaluate(x, reference.sample([t]).terms[0], tracker.integral, GAINS, model)
        np.testing.assert_allclose(result.tau_h, np.clip(law.tau_h, -tau_max, tau_max), rtol=1e-10, atol=1e-9)
        s = np.array(law.s)
        vdot = s @ (np.array(law.a) + np.array(law.G, dtype=float) @ result.tau)
        assert result.vdot == pytest.approx(vdot, rel=1e-8, abs=1e-10)
        assert result.contraction_ok and not result.fallback
        x = falcon_step(x, result.tau, tracker.params.sample_time, model, substeps=10)
        t += tracker.params.sample_time


def test_non_finite_state_is_rejected():
    tracker = LmpcTracker(TrackerParams())
    tracker.hold_station((0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="finite"):
        tracker.step(0.0, [0, 0, np.nan, 0, 0, 0])


def test_hold_station_across_the_heading_wrap_and_reset_on_new_reference():
    tracker = LmpcTracker(TrackerParams())
    target = (1.0, -0.5, np.pi - 0.05)
    tracker.hold_station(target)
    x = np.array([0.8, -0.4, -np.pi + 0.05, 0.0, 0.0, 0.0])  # 0.1 rad away, across ±π
    t = 0.0
    for _ in range(100):
        result = tracker.step(t, x)
        x = falcon_step(x, result.tau, 0.2, MODEL, substeps=10)
        t += 0.2
        assert abs(wrap_angle(x[2] - target[2])) < 0.5  # never turns the long way round
    assert np.hypot(x[0] - target[0], x[1] - target[1]) < 0.01
    assert abs(wrap_angle(x[2] - target[2])) < 0.01
    assert np.any(tracker.integral != 0.0)
    tracker.set_reference(SineReference())
    assert np.all(tracker.integral == 0.0)


def test_tracks_a_bare_stamped_path_then_holds_its_end_and_swaps_plans_via_step():
    """A nav_msgs/Path-like plan (poses + stamps, no inputs): follow it, then hold its last pose."""
    from auv_core.plan import Plan
    from auv_core.reference import PlanReference

    dt, v, w = 0.2, 0.4, 0.15
    poses = [np.array([0.0, 0.0, 0.0])]
    for _ in range(40):  # an exact constant-(v, ω) arc, sampled like a planner's output
        x_, y_, psi = poses[-1]
        chord = v * dt * np.sinc(w * dt / (2 * np.pi))
        poses.append(np.array([x_ + chord * np.cos(psi + w * dt / 2), y_ + chord * np.sin(psi + w * dt / 2),
                               wrap_angle(psi + w * dt)]))
    poses = np.array(poses)
    plan = PlanReference(Plan(np.arange(len(poses)) * dt, poses))
    tracker = LmpcTracker(TrackerParams())
    x, t = np.array([0.05, -0.05, 0.1, 0.0, 0.0, 0.0]), 0.0
    for k in range(80):  # 8 s of path, then 8 s of holding the end pose
        result = tracker.step(t, x, reference=plan)
        assert np.all(np.isfinite(result.tau)) and result.contraction_ok
        x = falcon_step(x, result.tau, dt, MODEL, substeps=10)
        t += dt
        if k == 39:
            assert np.hypot(*(x[:2] - plan.sample([t]).pose[0, :2])) < 0.02
    assert tracker.fallback_count == 0
    assert np.hypot(*(x[:2] - poses[-1, :2])) < 0.01 and abs(x[3]) < 0.02
    # a new reference passed to step() replaces the old one and restarts the integral
    before = tracker.integral
    tracker.step(t, x, reference=SineReference())
    assert np.any(before != 0.0) and np.all(tracker.integral == 0.0)


def test_recover_after_a_failed_step_is_sat_tau_h_or_zero_and_restarts_the_integral():
    tracker = LmpcTracker(TrackerParams(compile=False))
    tau, applied = tracker.recover(0.0, np.zeros(6))
    assert applied == "zero thrust" and np.all(tau == 0.0)  # no reference yet
    tracker.hold_station((1.0, 0.0, 0.0))
    tracker.step(0.0, np.zeros(6))
    tracker.step(0.2, np.zeros(6))
    assert np.any(tracker.integral != 0.0)
    tau, applied = tracker.recover(0.4, np.zeros(6))
    assert applied == "sat(tau_h)" and np.all(np.isfinite(tau)) and tau[0] > 0.0  # pushes towards the pose
    assert np.all(np.abs(tau) <= np.asarray(tracker.params.tau_max))
    assert np.all(tracker.integral == 0.0)
    tau, applied = tracker.recover(0.6, np.full(6, 1e300))
    assert applied == "zero thrust" and np.all(tau == 0.0)


def _bound_of(tracker, reference, t, x, rho):
    """max(ρ V̇_h, V̇_h) at (t, x) from the numpy law (the tracker's integral), SPEC §11."""
    law = evaluate(x, reference.sample([t]).terms[0], tracker.integral, GAINS, MODEL)
    s, a, g = np.array(law.s), np.array(law.a), np.array(law.G, dtype=float)
    tau_max = np.array(tracker.params.tau_max)
    vdot_h = s @ (a + g @ np.clip(law.tau_h, -tau_max, tau_max))
    return max(rho * vdot_h, vdot_h)


def test_retune_swaps_rho_at_the_next_step_and_rebuilds_for_tau_max():
    """Live parameter changes (issue 12): ρ is swapped without a rebuild and the next step's contraction
    bound is the new ρ's; a new τ_max rebuilds the problem and bounds the next wrenches; a structural
    field is refused naming it."""
    params = TrackerParams(compile=False)
    tracker = LmpcTracker(params)
    reference = SineReference()
    tracker.set_reference(reference)
    x, t = X0.copy(), 0.0
    for _ in range(10):
        x = falcon_step(x, tracker.step(t, x).tau, params.sample_time, MODEL, substeps=10)
        t += params.sample_time
    assert tracker.retune(TrackerParams(compile=False, rho=0.3)) == "swapped"
    relaxed = 0
    for _ in range(20):
        result = tracker.step(t, x)  # the bound uses the integral after the step's advance
        bound = _bound_of(tracker, reference, t, x, 0.3)
        assert result.vdot_bound == pytest.approx(bound, rel=1e-6, abs=1e-9)
        relaxed += bound > _bound_of(tracker, reference, t, x, 1.0) + 1e-9  # looser than at ρ = 1
        x = falcon_step(x, result.tau, params.sample_time, MODEL, substeps=10)
        t += params.sample_time
    assert relaxed >= 10, "the new rho never changed the bound"
    small = (200.0, 200.0, 100.0)
    assert tracker.retune(TrackerParams(compile=False, rho=0.3, tau_max=small)) == "rebuilt"
    for _ in range(10):
        result = tracker.step(t, x)
        assert np.all(np.abs(result.tau) <= np.array(small) * (1 + 1e-9))
        x = falcon_step(x, result.tau, params.sample_time, MODEL, substeps=10)
        t += params.sample_time
    with pytest.raises(ValueError, match="TrackerParams.horizon cannot change"):
        tracker.retune(TrackerParams(compile=False, horizon=12))
