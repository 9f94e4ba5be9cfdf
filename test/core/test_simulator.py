"""The plant used by the sim node and the closed loop: stepping, time, collisions, bad commands."""

import numpy as np
import pytest

from auv_core.models import FalconParams, allocate_thrust, falcon_step
from auv_core.scene import parse_scene
from auv_core.simulator import SimParams, Simulator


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
