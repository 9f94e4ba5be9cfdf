"""Reference builder (SPEC §6, §11): the analytic sine, planned and bare paths, re-timing, hold, wrap."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from auv_core.backend import NUMPY
from auv_core.geometry import wrap_angle
from auv_core.models import FalconParams, falcon_accel
from auv_core.plan import Plan
from auv_core.reference import (
    PlanReference,
    SineReference,
    feedforward_wrench,
    inputs_from_poses,
    plan_from_stamped_poses,
    station_reference,
)

REFERENCE = Path(__file__).parent / "data" / "ref_sine.csv"  # copy of the shared reference data


def test_sine_matches_original_reference_generator():
    d = np.genfromtxt(REFERENCE, delimiter=",", names=True)
    s = SineReference().sample(d["t"])
    for i, name in enumerate(("x_D", "y_D", "psi_D", "u_D", "v_D", "r_D")):
        np.testing.assert_allclose(s.state[:, i], d[name], rtol=1e-12, atol=1e-12, err_msg=name)
    for i, name in enumerate(("tau_uD", "tau_vD", "tau_rD")):
        np.testing.assert_allclose(s.wrench[:, i], d[name], rtol=1e-12, atol=1e-12, err_msg=name)


MODIFIED = FalconParams(M_x=350.0, M_psi=35.0, X_u=40.0, N_r=6.0, D_u=300.0, D_r=60.0)


@pytest.mark.parametrize("params", [FalconParams(), MODIFIED], ids=["falcon", "modified"])
def test_feedforward_is_the_models_inverse_dynamics_and_spec_6(params):
    """τ_D is the SPEC §6 closed form, and applied to the same model it gives ν̇ = ν̇_D exactly (v̇ = 0)."""
    ref, h = SineReference(params=params), 1e-5
    t = np.linspace(0.0, 25.0, 40)
    mid, plus, minus = ref.sample(t), ref.sample(t + h), ref.sample(t - h)
    u_d, r_d = mid.state[:, 3], mid.state[:, 5]
    udot_d = (plus.state[:, 3] - minus.state[:, 3]) / (2 * h)
    rdot_d = mid.terms[:, 8]
    p = params
    spec = np.stack([p.M_x * udot_d + p.X_u * u_d + p.D_u * u_d * np.abs(u_d),
                     p.M_x * u_d * r_d,
                     p.M_psi * rdot_d + p.N_r * r_d + p.D_r * r_d * np.abs(r_d)], axis=1)
    np.testing.assert_allclose(mid.wrench, spec, rtol=1e-8, atol=1e-6)  # u̇_D by central differences here
    np.testing.assert_allclose(feedforward_wrench(u_d, udot_d, r_d, rdot_d, params), spec, rtol=1e-15, atol=0)
    nudot = np.array(falcon_accel([u_d, np.zeros_like(t), r_d], mid.wrench.T, params, NUMPY))
    np.testing.assert_allclose(nudot[1], 0.0, atol=1e-15)
    np.testing.assert_allclose(nudot[0], udot_d, atol=1e-8)
    np.testing.assert_allclose(nudot[2], rdot_d, atol=1e-12)


def test_sine_derivatives_are_consistent():
    """r_D = ψ̇_D and the world rates are the time derivatives of the pose (central differences)."""
    ref, h = SineReference(), 1e-5
    t = np.linspace(0.1, 20.0, 50)
    plus, minus, mid = ref.sample(t + h), ref.sample(t - h), ref.sample(t)
    rate = (plus.terms - minus.terms) / (2 * h)
    np.testing.assert_allclose(rate[:, :2], mid.terms[:, 3:5], atol=1e-8)
    np.testing.assert_allclose(rate[:, 3:5], mid.terms[:, 5:7], atol=1e-8)
    np.testing.assert_allclose(wrap_angle(plus.terms[:, 2] - minus.terms[:, 2]) / (2 * h), mid.terms[:, 7],
                               atol=1e-8)
    np.testing.assert_allclose((plus.terms[:, 7] - minus.terms[:, 7]) / (2 * h), mid.terms[:, 8], atol=1e-8)


def _arc_path(v, w, dt=0.2, start=(0.0, 0.0, 3.0)):
    """Poses of exact constant-(v, ω) arcs (the unicycle's closed form), one per segment input."""
    poses = [np.array(start, dtype=float)]
    for vi, wi in zip(v, w, strict=True):
        x, y, psi = poses[-1]
        turn = wi * dt
        chord = vi * dt * np.sinc(turn / (2 * np.pi))
        poses.append(np.array([x + chord * np.cos(psi + turn / 2), y + chord * np.sin(psi + turn / 2),
                               wrap_angle(psi + turn)]))
    return np.arange(len(poses)) * dt, np.array(poses)


def test_bare_poses_recover_the_planned_inputs_and_the_same_reference():
    v = np.array([0.5, 0.6, 0.7, -0.3, 0.4, 0.4])
    w = np.array([0.3, 0.5, -0.2, 0.1, 0.0, 0.7])  # start at ψ = 3: the path crosses ±π
    times, poses = _arc_path(v, w)
    np.testing.assert_allclose(inputs_from_poses(times, poses), np.stack([v, w], 1), atol=1e-12)
    planned = PlanReference(Plan(times, poses, np.stack([v, w], 1)))
    bare = PlanReference(Plan(times, poses))
    q = np.linspace(-0.5, 2.0, 77)
    a, b = planned.sample(q), bare.sample(q)
    np.testing.assert_allclose(a.state, b.state, atol=1e-12)
    np.testing.assert_allclose(a.wrench, b.wrench, atol=1e-9)
    # the reference passes through every planned pose, heading wrapped to (−π, π]
    knots = planned.sample(times[:-1])
    np.testing.assert_allclose(knots.pose[:, :2], poses[:-1, :2], atol=1e-12)
    np.testing.assert_allclose(wrap_angle(knots.pose[:, 2] - poses[:-1, 2]), 0.0, atol=1e-12)
    assert np.all(a.pose[:, 2] > -np.pi) and np.all(a.pose[:, 2] <= np.pi)
    # and arrives at the last one continuously
    end = planned.sample([times[-1] - 1e-9]).pose[0]
    np.testing.assert_allclose(end[:2], poses[-1, :2], atol=1e-8)
    # vectorised sampling equals one-at-a-time sampling
    one = np.array([planned.sample([t]).state[0] for t in q])
    np.testing.assert_allclose(one, a.state, atol=0)


def test_hold_last_pose_at_rest_past_the_end():
    times, poses = _arc_path([0.5, 0.5], [0.2, 0.2])
    ref = PlanReference(Plan(times, poses, np.array([[0.5, 0.2], [0.5, 0.2]])))
    s = ref.sample([times[-1], times[-1] + 5.0, 1e6])
    np.testing.assert_allclose(s.pose, np.tile(poses[-1], (3, 1)), atol=1e-15)
    assert np.all(s.state[:, 3:] == 0.0) and np.all(s.wrench == 0.0) and np.all(s.terms[:, 3:] == 0.0)
    inside = ref.sample([0.1])
    assert inside.state[0, 3] == pytest.approx(0.5) and inside.wrench[0, 0] > 0


def test_zero_stamps_are_retimed_at_nominal_speed():
    poses = np.array([[0, 0, 0], [1, 0, 0], [1, 0, 0], [1, 2, np.pi / 2]], dtype=float)
    plan = plan_from_stamped_poses(np.zeros(4), poses, start_time=5.0, nominal_speed=0.5,
                                   nominal_yaw_rate=1.0)
    assert len(plan) == 3  # the duplicate pose is dropped
    np.testing.assert_allclose(plan.times, [5.0, 7.0, 5.0 + 2.0 + np.hypot(0, 2) / 0.5])
    ref = PlanReference(plan)
    assert ref.sample([6.0]).state[0, 3] == pytest.approx(0.5)
    # stamped paths are taken as they are
    stamped = plan_from_stamped_poses([1.0, 2.0], poses[:2], start_time=0.0)
    np.testing.assert_allclose(stamped.times, [1.0, 2.0])


def test_station_reference_is_a_pose_at_rest():
    s = station_reference((1.0, 2.0, -3.0)).sample([-1.0, 0.0, 42.0])
    np.testing.assert_allclose(s.state, np.tile([1.0, 2.0, -3.0, 0, 0, 0], (3, 1)))
    assert np.all(s.wrench == 0.0)


def test_extend_plan_continues_the_last_arc_and_zero_keeps_spec_behaviour():
    from auv_core.reference import arc_end, extend_plan

    start = np.array([0.0, 0.0, 0.0])
    middle = arc_end(start, 0.5, 0.0, 0.2)
    end = arc_end(middle, 0.5, 0.3, 0.2)
    plan = Plan([0.0, 0.2, 0.4], np.array([start, middle, end]), np.array([[0.5, 0.0], [0.5, 0.3]]))
    assert extend_plan(plan, 0.0) is plan
    longer = extend_plan(plan, 1.0)
    assert longer.end_time == pytest.approx(1.4)
    ref = PlanReference(longer).sample([0.9, 2.0])
    # Inside the extension: still moving at the last (v, ω), on the same arc.
    assert ref.state[0, 3] == pytest.approx(0.5) and ref.state[0, 5] == pytest.approx(0.3)
    np.testing.assert_allclose(ref.state[0, :2], arc_end(end, 0.5, 0.3, 0.5)[:2], atol=1e-12)
    # Past the extension: at rest at its end.
    assert ref.state[1, 3] == 0.0 and ref.state[1, 5] == 0.0
