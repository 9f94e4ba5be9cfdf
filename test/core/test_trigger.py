"""Event-trigger causes (SPEC §4, Algorithm 1) and the κ hysteresis (SPEC §3)."""

import pytest

from auv_core.obstacles import ObstacleState as Obs
from auv_core.trigger import (
    CAUSE_EXHAUSTED,
    CAUSE_HAZARD,
    CAUSE_INITIAL,
    CAUSE_KAPPA,
    CAUSE_OBSTACLE_SET,
    CAUSE_OFF_PLAN,
    CAUSE_TIME,
    EventTrigger,
    KappaSwitch,
)

T, NP = 0.2, 10


def moving_at(t, velocity=(0.05, 0.02), t0=0.0, c0=(1.0, -1.0)):
    """A constant-velocity obstacle measured at t (exactly as the scene's motion function does)."""
    return Obs(1, (c0[0] + velocity[0] * (t - t0), c0[1] + velocity[1] * (t - t0)), 0.3, velocity)


STATIC = Obs(2, (0.5, 0.5), 0.2)


def started(obstacles, t=0.0, **kw):
    trig = EventTrigger((0.0, 0.0), NP, T, **kw)
    assert trig.cause(t, obstacles, False) == CAUSE_INITIAL
    trig.record_solve(t, obstacles)
    return trig


def test_constant_velocity_obstacle_is_not_a_change_until_exhausted():
    trig = started([moving_at(0.0), STATIC])
    for i in range(1, NP):
        assert trig.cause(i * T, [moving_at(i * T), STATIC], False) is None
    assert trig.cause(NP * T, [moving_at(NP * T), STATIC], False) == CAUSE_EXHAUSTED


def test_velocity_change_is_detected_at_the_fixed_point():
    trig = started([moving_at(0.0), STATIC])
    assert trig.cause(T, [moving_at(T), STATIC], False) is None
    # from t = T on the obstacle moves with a new velocity: at 2T its position and velocity differ
    changed = Obs(1, (moving_at(T).center[0] + 0.08 * T, moving_at(T).center[1]), 0.3, (0.08, 0.0))
    assert trig.cause(2 * T, [changed, STATIC], False) == CAUSE_HAZARD


def test_static_obstacle_starting_to_move_is_detected():
    rest = Obs(1, (1.0, -1.0), 0.3)
    trig = started([rest, STATIC])
    assert trig.cause(T, [rest, STATIC], False) is None
    assert trig.cause(2 * T, [moving_at(2 * T, t0=T), STATIC], False) == CAUSE_HAZARD


def test_new_and_removed_static_obstacles_change_the_set():
    trig = started([STATIC])
    new = Obs(3, (-1.0, 2.0), 0.2)
    assert trig.cause(T, [STATIC, new], False) == CAUSE_OBSTACLE_SET  # invisible at A, seen by id
    trig.record_solve(T, [STATIC, new])
    assert trig.cause(2 * T, [STATIC, new], False) is None
    assert trig.cause(3 * T, [new], False) == CAUSE_OBSTACLE_SET
    # a replacement with another id at the same place is also a change
    trig.record_solve(3 * T, [new])
    assert trig.cause(4 * T, [Obs(4, new.center, new.radius)], False) == CAUSE_OBSTACLE_SET


def test_kappa_switch_on_fires_and_only_then():
    trig = started([STATIC])
    assert trig.cause(T, [STATIC], True) == CAUSE_KAPPA
    assert trig.cause(T, [STATIC], False) is None


def test_off_plan_fires_beyond_the_distance_only():
    trig = started([STATIC], off_plan_distance=0.1)
    assert trig.cause(T, [STATIC], False, deviation=0.0) is None       # on the plan
    assert trig.cause(T, [STATIC], False, deviation=0.1) is None       # at the threshold: not beyond
    assert trig.cause(T, [STATIC], False, deviation=None) is None      # no stored pose to compare
    assert trig.cause(T, [STATIC], False, deviation=0.1001) == CAUSE_OFF_PLAN
    # the SPEC's causes come first; the sequence running out is still its own cause when on the plan
    assert trig.cause(T, [STATIC], True, deviation=0.5) == CAUSE_KAPPA
    assert trig.cause(NP * T, [STATIC], False, deviation=0.0) == CAUSE_EXHAUSTED
    # off by default (the paper's trigger)
    assert started([STATIC]).cause(T, [STATIC], False, deviation=5.0) is None
    with pytest.raises(ValueError, match="off_plan_distance"):
        EventTrigger((0.0, 0.0), NP, T, off_plan_distance=0.0)


def test_time_triggered_mode_fires_every_step():
    trig = started([STATIC], time_triggered=True)
    for i in range(1, 4):
        assert trig.cause(i * T, [STATIC], False) == CAUSE_TIME


def test_kappa_hysteresis():
    sw = KappaSwitch(a_delta=10.0, beta_ratio=0.5)
    seq = [(9.9, 0, False), (10.0, 1, True), (6.0, 1, False), (5.0, 1, False), (4.99, 0, False),
           (7.0, 0, False), (12.0, 1, True)]
    for rate, kappa, on in seq:
        assert sw.update(rate) == (kappa, on)
    with pytest.raises(ValueError, match="beta_ratio"):
        KappaSwitch(10.0, 1.0)
