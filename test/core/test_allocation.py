"""Constrained thruster allocation (auv_core.allocation): exact within bounds when deliverable, the
priority's closest wrench when not, any 3 x n matrix, never a non-finite or out-of-bounds force."""

import math

import numpy as np
import pytest

from auv_core.allocation import AllocationParams, ThrustAllocator, thrust_matrix, wrench_angle
from auv_core.models import FalconParams

FALCON = ThrustAllocator()


def _within_bounds(allocator, forces):
    return bool(np.all(forces <= allocator.limits + 1e-9)
                and np.all(forces >= -allocator.reverse_limits - 1e-9))


def test_deliverable_wrench_met_exactly_with_the_least_effort_inside_the_bounds():
    rng = np.random.default_rng(3)
    met = 0
    for _ in range(300):
        tau = rng.uniform(-0.5, 0.5, 3) * FALCON.capacity
        result = FALCON.allocate(tau)
        assert _within_bounds(FALCON, result.forces)
        if result.status == "exact":
            met += 1
            np.testing.assert_allclose(FALCON.matrix @ result.forces, tau, atol=1e-6 * FALCON.capacity.max())
    assert met > 150  # half-capacity demands are mostly deliverable
    # Small demands: the least-effort answer is the weighted pseudo-inverse, which pinv equals for equal
    # bounds (min ||f||² s.t. B f = τ).
    tau = np.array([100.0, 50.0, 10.0])
    np.testing.assert_allclose(FALCON.allocate(tau).forces, np.linalg.pinv(FALCON.matrix) @ tau, atol=1e-6)


def test_pinv_clip_misses_a_deliverable_wrench_and_turns_it_the_qp_delivers_it():
    tau = np.array([-1090.0, 290.0, -180.0])  # N, N, N m: deliverable, with 5 % to spare
    assert FALCON.allocate(1.05 * tau).status == "exact"
    assert np.max(np.abs(np.linalg.pinv(FALCON.matrix) @ tau)) > 500.0  # one thruster beyond its bound
    delivered_by_pinv = FALCON.matrix @ FALCON.pinv_clip(tau)
    assert wrench_angle(tau, delivered_by_pinv, FALCON.capacity) > math.radians(3.0)  # 3.3° measured
    assert abs(delivered_by_pinv[2] - tau[2]) > 0.1 * abs(tau[2])  # a fifth of the yaw moment lost
    result = FALCON.allocate(tau)
    assert result.status == "exact"
    assert _within_bounds(FALCON, result.forces)
    np.testing.assert_allclose(result.wrench, tau, atol=1e-6 * 1650.0)


def test_saturated_wrench_direction_priority_keeps_the_direction_pinv_clip_does_not():
    allocator = ThrustAllocator(params=AllocationParams(priority="direction"))
    tau = np.array([1000.0, 800.0, 300.0])  # beyond what the four 500 N thrusters give together
    pinv_wrench = allocator.matrix @ allocator.pinv_clip(tau)
    assert wrench_angle(tau, pinv_wrench, allocator.capacity) > math.radians(3.0)
    result = allocator.allocate(tau)
    assert result.status == "saturated"
    assert _within_bounds(allocator, result.forces)
    assert wrench_angle(tau, result.wrench, allocator.capacity) < 1e-6
    scale = result.wrench @ tau / (tau @ tau)
    assert 0.5 < scale < 1.0  # scaled down, not reversed or zeroed
    # ... and as far along the direction as the thrusters go: a little more is not deliverable.
    assert ThrustAllocator().allocate(tau * min(1.0, scale * 1.01)).status == "saturated"


def test_saturated_wrench_weighted_priority_holds_the_yaw_moment_first():
    tau = np.array([1600.0, 0.0, 150.0])  # surge near its capacity plus a turn: not deliverable
    result = FALCON.allocate(tau)
    assert result.status == "saturated"
    assert _within_bounds(FALCON, result.forces)
    pinv_wrench = FALCON.matrix @ FALCON.pinv_clip(tau)
    # yaw error of the QP within 1 % of the demand; pinv + clip loses a fifth of it
    assert abs(result.wrench[2] - tau[2]) < 0.01 * tau[2]
    assert abs(pinv_wrench[2] - tau[2]) > 0.1 * tau[2]
    # the weighted error the QP minimises is no larger than pinv + clip's
    w = np.asarray(FALCON.params.error_weights) / FALCON.capacity**2
    assert w @ (result.wrench - tau) ** 2 <= w @ (pinv_wrench - tau) ** 2


def test_six_horizontal_thrusters_per_thruster_limits():
    # Four vectored corner thrusters (45°) and two lateral tunnel thrusters, different sizes.
    positions = [(0.6, 0.3), (0.6, -0.3), (-0.6, 0.3), (-0.6, -0.3), (0.3, 0.0), (-0.3, 0.0)]
    headings = [math.radians(a) for a in (-45.0, 45.0, 45.0, -45.0, 90.0, 90.0)]
    falcon = FalconParams(thrust_matrix=thrust_matrix(positions, headings), thrust_max=300.0)
    allocator = ThrustAllocator(falcon, AllocationParams(thrust_limits=(300, 300, 300, 300, 120, 120)))
    assert allocator.n_thrusters == 6
    np.testing.assert_allclose(allocator.limits, [300, 300, 300, 300, 120, 120])
    tau = np.array([300.0, 150.0, 40.0])
    result = allocator.allocate(tau)
    assert result.status == "exact" and result.forces.shape == (6,)
    np.testing.assert_allclose(result.wrench, tau, atol=1e-6 * 300.0)
    assert _within_bounds(allocator, result.forces)
    saturated = allocator.allocate(3.0 * allocator.capacity)
    assert saturated.status == "saturated" and _within_bounds(allocator, saturated.forces)
    assert np.all(np.isfinite(saturated.forces))


def test_reverse_thrust_weaker_than_forward():
    # propellers that push 500 N ahead and 200 N astern: Falcon's surge row is all positive, so astern
    # surge is at most 200 N x sum of the row (~660 N)
    allocator = ThrustAllocator(params=AllocationParams(thrust_limits=500.0, reverse_thrust_limits=200.0))
    np.testing.assert_allclose(allocator.reverse_limits, 200.0)
    astern = allocator.allocate((-500.0, 0.0, 0.0))
    assert astern.status == "exact" and _within_bounds(allocator, astern.forces)
    assert astern.forces.min() >= -200.0 - 1e-9
    np.testing.assert_allclose(astern.wrench, (-500.0, 0.0, 0.0), atol=1e-3)
    ahead = allocator.allocate((1500.0, 0.0, 0.0))  # ahead the full 500 N are there
    assert ahead.status == "exact" and ahead.forces.max() > 200.0
    direction = ThrustAllocator(params=AllocationParams(priority="direction", thrust_limits=500.0,
                                                        reverse_thrust_limits=200.0))
    too_much = direction.allocate((-1000.0, 0.0, 0.0))
    assert too_much.status == "saturated" and _within_bounds(direction, too_much.forces)
    assert -0.2 * 1000 > too_much.wrench[0] > -700.0  # as far astern as 200 N per thruster goes
    assert wrench_angle((-1000.0, 0.0, 0.0), too_much.wrench, direction.capacity) < 1e-6
    with pytest.raises(ValueError, match=r"reverse_thrust_limits\[0\]"):
        AllocationParams(reverse_thrust_limits=(0.0,))


def test_thrust_matrix_from_geometry():
    # one thruster ahead of the centre pushing to port: sway force and a counter-clockwise moment
    b = np.array(thrust_matrix([(1.0, 0.0), (0.0, 0.0), (0.0, 0.5)], [math.pi / 2, 0.0, 0.0]))
    np.testing.assert_allclose(b[:, 0], [0.0, 1.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(b[:, 2], [1.0, 0.0, -0.5], atol=1e-12)
    with pytest.raises(ValueError, match="positions"):
        thrust_matrix([(0.0, 0.0)], [0.0, 1.0])


@pytest.mark.parametrize("bad", [(float("nan"), 0.0, 0.0), (0.0, float("inf"), 0.0), (1.0, 2.0)])
def test_non_finite_or_malformed_wrench_refused_naming_the_field(bad):
    with pytest.raises(ValueError, match=r"tau"):
        FALCON.allocate(bad)


def test_never_a_non_finite_or_out_of_bounds_force():
    rng = np.random.default_rng(7)
    for allocator in (FALCON, ThrustAllocator(params=AllocationParams(priority="direction"))):
        for scale in (1e-9, 1.0, 10.0, 1e6):
            for _ in range(40):
                result = allocator.allocate(rng.standard_normal(3) * scale * allocator.capacity)
                assert np.all(np.isfinite(result.forces)) and _within_bounds(allocator, result.forces)
                assert result.status in ("exact", "saturated")
        assert allocator.fallbacks == 0


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"priority": "pinv"}, "priority"),
    ({"error_weights": (1.0, 0.0, 1.0)}, r"error_weights\[1\]"),
    ({"error_weights": (1.0, 1.0, 1e9)}, r"error_weights\[2\]"),
    ({"thrust_limits": (500.0, float("nan"))}, r"thrust_limits\[1\]"),
    ({"thrust_limits": ()}, "thrust_limits"),
    ({"thrust_limits": (-1.0,)}, r"thrust_limits\[0\]"),
])
def test_params_validated_naming_the_field(kwargs, message):
    with pytest.raises(ValueError, match=message):
        AllocationParams(**kwargs)


def test_limits_scalar_or_per_thruster_must_match_the_matrix():
    assert np.all(ThrustAllocator(params=AllocationParams(thrust_limits=250.0)).limits == 250.0)
    with pytest.raises(ValueError, match="3 values, the thrust matrix 4 thrusters"):
        ThrustAllocator(params=AllocationParams(thrust_limits=(1.0, 2.0, 3.0)))


def test_no_demand_is_zero_thrust_even_when_the_exact_qp_fails(monkeypatch):
    """A QP that fails on a zero wrench (one allocator once shared by two threads did) goes on to the
    closest-wrench QP with the demand unscaled, never a division by its zero peak."""
    allocator = ThrustAllocator()
    monkeypatch.setattr(allocator, "_met", lambda demand: None)
    result = allocator.allocate(np.zeros(3))
    assert np.all(result.forces == 0.0) and np.all(result.wrench == 0.0), result
