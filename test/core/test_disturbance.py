"""Issue 11, controller side: the disturbance observer, offset-free tracking, the chatter-free default,
the paper's LMPC kept bit for bit, bounded estimates under forged odometry, bad parameters refused."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from auv_core.disturbance import DisturbanceObserver, ObserverParams
from auv_core.ismc import IsmcGains
from auv_core.models import DEFAULT_FALCON, falcon_step
from auv_core.reference import SineReference
from auv_core.scene import Scene
from auv_core.simulator import SimParams, Simulator
from auv_core.tracker import PAPER_SETTINGS, LmpcTracker, TrackerParams
from auv_core.tracking_loop import SaturatedIsmc, run_tracking_loop
from auv_core.water import CurrentParams

X0 = (0.0, 0.0, math.pi / 3, 0.0, 0.0, 0.0)
T = 0.2
GOLDEN = Path(__file__).parent / "data" / "lmpc_sine_tau_golden.csv"
REFERENCE = SineReference()


class ForcedPlant:
    """The controllers' model plus a constant body wrench d [N, N, N m] (a Plant for run_tracking_loop)."""

    def __init__(self, force, x0=X0):
        self.force = np.asarray(force, dtype=float)
        self.x = np.array(x0, dtype=float)

    def measure(self):
        return self.x.copy()

    def step(self, tau):
        self.x = falcon_step(self.x, np.asarray(tau) + self.force, T, DEFAULT_FALCON, 10)
        return self.x


def errors(run):
    d = np.hypot(run.states[:-1, 0] - run.references[:-1, 0], run.states[:-1, 1] - run.references[:-1, 1])
    last = run.times >= run.times[-1] * 0.75 - 1e-9
    return d, float(np.mean(d[last]))


def tracker(**settings) -> LmpcTracker:
    t = LmpcTracker(TrackerParams(sample_time=T, **settings), DEFAULT_FALCON, IsmcGains())
    t.set_reference(REFERENCE)
    return t


def test_disabled_estimator_is_the_paper_lmpc():
    """The τ of the commit before the observer, recorded on the processor it ran on. There it is the same
    bit for bit; on another one OpenBLAS picks other kernels (AVX-512 or AVX2), which moves the last bits:
    ≈ 1e-9 relative on an AVX2 processor (2026-12-17), where a change to the law moves τ by far more."""
    golden = np.loadtxt(GOLDEN, delimiter=",")
    for column, settings in ((0, {}), (3, {"use_contraction": False})):
        run = run_tracking_loop(tracker(**PAPER_SETTINGS, **settings), REFERENCE, X0, len(golden), T, 10)
        np.testing.assert_allclose(run.taus, golden[:, column:column + 3], rtol=1e-7, atol=1e-6,
                                   err_msg=str(settings))


def test_estimate_converges_to_a_constant_force_and_the_tracking_is_offset_free():
    force = np.array([40.0, -30.0, 8.0])  # N, N, N m, body FLU
    plain = run_tracking_loop(tracker(), REFERENCE, X0, 150, T, plant=ForcedPlant(force))
    est = tracker(disturbance_estimation=True)
    run = run_tracking_loop(est, REFERENCE, X0, 150, T, plant=ForcedPlant(force))
    tail = np.array([s.disturbance for s in run.steps[-30:]])
    assert np.allclose(tail.mean(axis=0), force, rtol=0.05, atol=1.0), tail.mean(axis=0)
    _, steady = errors(run)
    _, steady_plain = errors(plain)
    assert steady <= 0.02 and steady < 0.5 * steady_plain, (steady, steady_plain)
    assert est.fallback_count == 0 and all(s.contraction_ok for s in run.steps)


def test_offset_free_in_a_current_on_the_core_simulator():
    angle = math.radians(45.0)
    current = CurrentParams(velocity=(0.2 * math.cos(angle), 0.2 * math.sin(angle)))
    scene = Scene("water", start=X0[:3], target=(100.0, 0.0, 0.0), obstacles=(), duration=100.0)
    plant = Simulator(scene, SimParams(dt=T, current=current), x0=X0)
    est = tracker(disturbance_estimation=True)
    run = run_tracking_loop(est, REFERENCE, X0, 150, T, plant=plant)
    _, steady = errors(run)
    assert steady <= 0.02, steady
    # the current pushes: a non-trivial estimate, within its bound
    d = run.steps[-1].disturbance
    assert np.linalg.norm(d[:2]) > 5.0 and np.all(np.abs(d) <= np.asarray(est.params.observer.bound))


def test_simulator_plant_of_the_ideal_water_is_the_model_plant():
    scene = Scene("still", start=X0[:3], target=(100.0, 0.0, 0.0), obstacles=(), duration=100.0)
    a = run_tracking_loop(tracker(), REFERENCE, X0, 40, T, 10)
    b = run_tracking_loop(tracker(), REFERENCE, X0, 40, T, plant=Simulator(scene, SimParams(dt=T), x0=X0))
    assert np.array_equal(a.taus, b.taus) and np.array_equal(a.states, b.states)


def test_default_lmpc_chatters_at_most_half_of_sgn_tau_h_and_tracks_as_well_as_the_paper():
    ismc = run_tracking_loop(SaturatedIsmc(REFERENCE, TrackerParams().tau_max), REFERENCE, X0, 120, T, 10)
    paper = run_tracking_loop(tracker(**PAPER_SETTINGS), REFERENCE, X0, 120, T, 10)
    smooth_tracker = tracker()
    smooth = run_tracking_loop(smooth_tracker, REFERENCE, X0, 120, T, 10)

    def chatter(run):
        return np.mean(np.abs(np.diff(run.taus, axis=0)), axis=0)

    assert np.all(chatter(smooth)[:2] <= 0.5 * chatter(ismc)[:2]), (chatter(smooth), chatter(ismc))
    # the paper's LMPC does not meet it on sway (its period-2 oscillation)
    assert chatter(paper)[1] > 0.5 * chatter(ismc)[1]
    after = paper.times >= 2.0 - 1e-9

    def rmse(run):
        d, _ = errors(run)
        return float(np.sqrt(np.mean(d[after] ** 2)))

    assert rmse(smooth) <= 1.05 * rmse(paper), (rmse(smooth), rmse(paper))
    assert smooth_tracker.fallback_count == 0 and all(s.contraction_ok for s in smooth.steps)


def test_estimate_stays_bounded_and_finite_under_forged_odometry():
    params = ObserverParams(bound=(200.0, 200.0, 50.0))
    obs = DisturbanceObserver(params, DEFAULT_FALCON, sample_time=T, tau_max=(1000.0, 1000.0, 500.0))
    rng = np.random.default_rng(3)
    x = np.array(X0)
    for k in range(300):
        forged = x.copy()
        if k % 3 == 0:
            forged += rng.normal(0.0, 50.0, 6)  # outliers far beyond any gate
        elif k % 3 == 1:
            forged[3:] += rng.choice([-0.4, 0.4], 3)  # inside the gate: the largest accepted lie
        est = obs.update(k * T, forged, np.zeros(3))
        assert np.all(np.isfinite(est.state)) and np.all(np.isfinite(est.disturbance))
        assert np.all(np.abs(est.disturbance) <= np.asarray(params.bound))
    assert obs.rejected >= 100
    with pytest.raises(ValueError, match="finite"):
        obs.update(301 * T, np.full(6, np.nan), np.zeros(3))


def test_tracker_with_estimation_under_forged_odometry_gives_bounded_wrenches():
    est = tracker(disturbance_estimation=True)
    rng = np.random.default_rng(5)
    x = np.array(X0)
    for k in range(60):
        seen = x + (rng.normal(0.0, 30.0, 6) if k % 4 == 3 else 0.0)  # the gate keeps these out
        step = est.step(k * T, seen)
        assert np.all(np.isfinite(step.tau)) and np.all(np.abs(step.tau) <= np.asarray(est.params.tau_max))
        assert np.all(np.abs(step.disturbance) <= np.asarray(est.params.observer.bound))
        x = falcon_step(x, step.tau, T, DEFAULT_FALCON, 10)
    assert est.observer is not None and est.observer.rejected >= 10


def test_anti_windup_holds_the_estimate_while_the_command_is_at_the_box():
    obs = DisturbanceObserver(ObserverParams(state_gains=(1.0,) * 6), DEFAULT_FALCON, sample_time=T,
                              tau_max=(100.0, 100.0, 50.0))
    x = np.zeros(6)
    obs.update(0.0, x, np.zeros(3))
    # the command is at +τ_max on surge but the vehicle did not accelerate (thrust missing): d̂_u would
    # go negative (more thrust asked); conditional integration holds it
    for k in range(1, 10):
        est = obs.update(k * T, x, np.array([100.0, 0.0, 0.0]))
        assert est.accepted
    assert est.disturbance[0] == 0.0
    est = obs.update(10 * T, x, np.array([60.0, 0.0, 0.0]))
    assert est.accepted and est.disturbance[0] < -5.0  # off the box, the deficit is estimated


def test_state_filter_attenuates_position_noise():
    obs = DisturbanceObserver(ObserverParams(), DEFAULT_FALCON, sample_time=T, tau_max=(1e3, 1e3, 5e2),
                              estimate_disturbance=False)
    rng = np.random.default_rng(1)
    truth = np.array([1.0, 2.0, 0.3, 0.0, 0.0, 0.0])
    out = [obs.update(k * T, truth + np.r_[rng.normal(0, 0.05, 2), 0, 0, 0, 0], np.zeros(3)).state
           for k in range(400)]
    spread = np.std(np.array(out[50:])[:, :2] - truth[:2], axis=0)
    assert np.all(spread < 0.4 * 0.05), spread  # K = 0.1: σ·√(K/(2−K)) ≈ 0.23 σ


@pytest.mark.parametrize("kwargs, field", [
    ({"time_constant": 0.0}, "ObserverParams.time_constant"),
    ({"bound": (1.0, -1.0, 1.0)}, "ObserverParams.bound"),
    ({"state_gains": (1.0, 1.0, 1.5, 1.0, 1.0, 1.0)}, r"ObserverParams.state_gains\[2\]"),
    ({"state_gains": (1.0, 1.0, 0.0, 1.0, 1.0, 1.0)}, "ObserverParams.state_gains"),
    ({"innovation_gate": (1.0,) * 5}, "ObserverParams.innovation_gate"),
    ({"max_rejections": -1}, "ObserverParams.max_rejections"),
    ({"delay_steps": 101}, "ObserverParams.delay_steps"),
])
def test_bad_observer_parameters_are_refused_naming_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        ObserverParams(**kwargs)


@pytest.mark.parametrize("kwargs, field", [
    ({"input_rate_weights": (1e-6, -1.0, 0.0)}, r"TrackerParams.input_rate_weights\[1\]"),
    ({"input_rate_weights": (1e-6, 1e-6)}, "TrackerParams.input_rate_weights"),
    ({"disturbance_estimation": "yes"}, "TrackerParams.disturbance_estimation"),
    ({"thruster_time_constant": -0.1}, "TrackerParams.thruster_time_constant"),
    ({"thruster_time_constant": 1e3}, "TrackerParams.thruster_time_constant"),
    ({"observer": {"time_constant": 1.0}}, "TrackerParams.observer"),
])
def test_bad_tracker_parameters_are_refused_naming_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        TrackerParams(**kwargs)


def test_a_modelled_thruster_lag_keeps_the_lmpc_on_the_path_an_unmodelled_one_does_not():
    scene = Scene("lag", start=X0[:3], target=(100.0, 0.0, 0.0), obstacles=(), duration=100.0)

    def rmse(time_constant):
        plant = Simulator(scene, SimParams(dt=T, thruster_time_constant=0.1), x0=X0)
        t = tracker(thruster_time_constant=time_constant)
        run = run_tracking_loop(t, REFERENCE, X0, 100, T, plant=plant)
        d, _ = errors(run)
        return float(np.sqrt(np.mean(d[run.times >= 2.0 - 1e-9] ** 2))), t.fallback_count

    told, fallbacks = rmse(0.1)
    untold, _ = rmse(0.0)
    assert told < 0.005 and fallbacks == 0, told
    assert untold > 5.0 * told, (told, untold)


def test_observer_compensates_a_known_measurement_delay():
    from auv_core.disturbance import ObserverParams as Observer
    from auv_core.sensing import SensingParams

    scene = Scene("late", start=X0[:3], target=(100.0, 0.0, 0.0), obstacles=(), duration=100.0)

    def rmse(delay_steps):
        plant = Simulator(scene, SimParams(dt=T, sensing=SensingParams(delay_steps=2)), x0=X0)
        t = tracker(disturbance_estimation=True, observer=Observer(delay_steps=delay_steps))
        run = run_tracking_loop(t, REFERENCE, X0, 100, T, plant=plant)
        d, _ = errors(run)
        return float(np.sqrt(np.mean(d[run.times >= 2.0 - 1e-9] ** 2)))

    told, untold = rmse(2), rmse(0)
    assert told < 0.005, told  # 0.4 s late odometry, predicted forward over the two steps
    assert untold > 20.0 * told, (told, untold)

