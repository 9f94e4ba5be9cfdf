"""The plant used by the sim node and the closed loop: stepping, time, collisions, bad commands."""

import numpy as np
import pytest

from auv_core.models import FALCON_THRUST_MATRIX, FalconParams, allocate_thrust, falcon_step
from auv_core.scene import parse_scene
from auv_core.simulator import SimParams, Simulator, wrench_envelope
from auv_core.tracker import TrackerParams


def _scene(obstacles=()):
    return parse_scene(
        {"name": "t", "start": [0, 0, 0], "target": [5, 0, 0], "obstacles": list(obstacles)}, "test"
    )


def test_step_matches_the_model_and_time_does_not_drift():
    sim = Simulator(_scene(), SimParams(dt=0.2, substeps=10))
    tau = np.array([100.0, -20.0, 5.0])
    expected = falcon_step(sim.x, tau, 0.2, FalconParams(), substeps=10)
    np.testing.assert_allclose(sim.step(tau), expected, rtol=0, atol=1e-15)
    for _ in range(999):
        sim.step(np.zeros(3))
    assert sim.t == 200.0 and sim.steps == 1000


def test_collision_between_samples_is_caught():
    # A thin obstacle the vehicle crosses inside one long control step, not at either end of it.
    ob = {"id": 1, "center": [0.5, 0.0], "radius": 0.05}
    sim = Simulator(_scene([ob]), SimParams(dt=1.0, substeps=50), x0=[0, 0, 0, 1.0, 0, 0])
    sim.step([400.0, 0, 0])
    assert sim.x[0] > 0.7  # past the obstacle at the end of the step
    assert sim.collided and sim.min_clearance < 0


def test_non_finite_command_is_refused_and_state_kept():
    sim = Simulator(_scene())
    before = sim.x.copy()
    with pytest.raises(ValueError, match="finite"):
        sim.step([np.nan, 0, 0])
    np.testing.assert_array_equal(sim.x, before)
    assert sim.t == 0.0


def test_thruster_saturation_limits_what_the_plant_receives():
    sim = Simulator(_scene(), SimParams(thruster_saturation=True))
    sim.step([1000.0, 1000.0, 500.0])
    f = allocate_thrust(sim.applied_tau)
    assert np.all(np.abs(f) <= 500.0 + 1e-9)
    assert sim.applied_tau[0] < 1000.0


def test_params_validation_names_the_field():
    with pytest.raises(ValueError, match="SimParams.substeps"):
        SimParams(substeps=0)
    with pytest.raises(ValueError, match="SimParams.dt"):
        SimParams(dt=float("nan"))


# --- bounds (issue 10): no wrench beyond what the thrusters deliver reaches the model -----------------


def test_a_1e6_newton_wrench_never_reaches_the_plant():
    for saturation in (False, True):
        sim = Simulator(_scene(), SimParams(thruster_saturation=saturation))
        for _ in range(50):
            sim.step([1e6, -1e6, 1e6])
        assert np.all(np.isfinite(sim.x)), (saturation, sim.x)
        envelope = wrench_envelope(sim.params.falcon)
        assert np.all(np.abs(sim.applied_tau) <= envelope + 1e-9)
        assert sim.limited_steps == 50
        assert np.abs(sim.x[3]) < 3.0  # Falcon's top surge speed under full thrust is ~2.6 m/s


def test_the_ideal_plant_clips_each_axis_to_the_thruster_envelope():
    envelope = wrench_envelope(FalconParams())
    np.testing.assert_allclose(envelope, 500.0 * np.abs(np.asarray(FALCON_THRUST_MATRIX)).sum(axis=1))
    sim = Simulator(_scene())
    sim.step([5000.0, -5000.0, 5000.0])
    np.testing.assert_array_equal(sim.applied_tau, [envelope[0], -envelope[1], envelope[2]])


def test_the_trackers_box_passes_the_ideal_plant_unchanged():
    """Why the bound changes no figure: every wrench the tracker may send (|τ| ≤ τ_max) is inside the
    envelope, so the ideal plant applies it bit for bit."""
    tau_max = np.asarray(TrackerParams().tau_max)
    assert np.all(tau_max <= wrench_envelope(FalconParams()))
    sim = Simulator(_scene())
    corner = tau_max * np.array([1.0, -1.0, 1.0])
    sim.step(corner)
    np.testing.assert_array_equal(sim.applied_tau, corner)
    assert sim.limited_steps == 0


@pytest.mark.parametrize(
    "kwargs, field",
    [({"dt": 11.0}, "SimParams.dt"), ({"substeps": 10**6}, "SimParams.substeps"),
     ({"auv_radius": 1e300}, "SimParams.auv_radius"), ({"thruster_saturation": 1}, "thruster_saturation")],
)
def test_params_beyond_sane_bounds_are_refused(kwargs, field):
    with pytest.raises(ValueError, match=field):
        SimParams(**kwargs)
