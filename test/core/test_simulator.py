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


def test_substep_clearance_and_contacts_are_those_of_the_scene_motion():
    # Moving, appearing, disappearing and velocity-changing obstacles the vehicle passes through: the
    # clearance kept at every substep and the contacted ids are exactly what obstacles_at (the one motion
    # definition) and geometry.clearance give at the substep positions.
    from auv_core.geometry import clearance
    from auv_core.scene import obstacles_at

    obstacles = [
        {"id": 1, "center": [0.6, 0.05], "radius": 0.1},
        {"id": 2, "center": [1.5, 1.0], "radius": 0.2, "velocity": [0.0, -0.5]},
        {"id": 3, "center": [2.4, 0.0], "radius": 0.15, "appears_at": 1.0},
        {"id": 4, "center": [0.3, -0.1], "radius": 0.1, "disappears_at": 0.3},
        {"id": 5, "center": [2.9, -1.2], "radius": 0.15, "velocity": [0.0, 0.6], "moves_at": 0.5,
         "changes": [{"at": 1.9, "velocity": [0.0, 0.0]}, {"at": 2.5, "velocity": [0.1, 0.3]}]},
    ]
    sim = Simulator(_scene(obstacles), SimParams(dt=0.2, substeps=10), x0=[0, 0, 0, 1.0, 0, 0])
    expected_min, expected_contacts = np.inf, set()
    for k in range(25):
        t0 = sim.t
        sim.step([200.0, 0.0, 0.0] if k < 12 else [0.0, 0.0, 0.0])
        h = sim.params.dt / sim.params.substeps
        for i, p in enumerate(sim.substep_positions[1:]):
            present = obstacles_at(sim.scene, t0 + (i + 1) * h)
            expected_min = min(expected_min, clearance(p, present, sim.radius))
            expected_contacts |= {o.id for o in present if clearance(p, [o], sim.radius) < 0.0}
        assert sim.min_clearance == expected_min
        # what the step reports (status, outcome, measurement): the obstacles of its own time, not the last
        # step's (obstacles() is computed once per step)
        now = obstacles_at(sim.scene, sim.t)
        assert sim.obstacles() == now and sim.obstacles() == now
        assert sim.clearance() == clearance(sim.x[:2], now, sim.radius)
    assert sim.contact_ids == expected_contacts and {1, 5} <= expected_contacts
    assert sim.collided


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


# --- real water (issue 11): current, thruster lag, sensing ------------------------------------------

from auv_core.sensing import SensingParams  # noqa: E402
from auv_core.water import CurrentParams  # noqa: E402


def test_a_vehicle_at_rest_drifts_with_the_current_in_its_enu_direction():
    # Current to the north-west; heading east: the drift must be in world (ENU), not body, axes.
    sim = Simulator(_scene(), SimParams(current=CurrentParams(velocity=(-0.1, 0.2))))
    for _ in range(300):  # 60 s: the drag has long brought the vehicle to the water's speed
        sim.step(np.zeros(3))
    assert sim.x[0] < -4.0 and sim.x[1] > 8.0
    before = sim.x[:2].copy()
    for _ in range(50):  # 10 s more, now moving with the water
        sim.step(np.zeros(3))
    displacement = sim.x[:2] - before
    np.testing.assert_allclose(displacement, [-1.0, 2.0], atol=0.02)
    direction = displacement / np.linalg.norm(displacement)
    np.testing.assert_allclose(direction, np.array([-0.1, 0.2]) / np.hypot(0.1, 0.2), atol=0.01)
    # The body velocity (FLU) equals the current in the body frame at steady state (the Munk moment of
    # the transient turned the vehicle a little: R(ψ)ᵀ v_c at the heading it has now).
    c, s = np.cos(sim.x[2]), np.sin(sim.x[2])
    np.testing.assert_allclose(sim.x[3:5], [c * -0.1 + s * 0.2, -s * -0.1 + c * 0.2], atol=2e-3)
    assert sim.current_velocity == (-0.1, 0.2)


def test_a_turning_vehicle_drifting_with_the_water_keeps_its_world_drift():
    # Water-relative velocity zero, yaw rate held: the ground velocity must stay the current's in ENU.
    sim = Simulator(_scene(), SimParams(current=CurrentParams(velocity=(0.2, 0.0))),
                    x0=[0, 0, 0, 0.2, 0.0, 0.0])
    psi_dot = 0.3
    for _ in range(20):
        # τ that holds r at 0.3 rad/s against yaw damping, nothing else (ν_r = 0 otherwise)
        p = sim.params.falcon
        sim.step([0.0, 0.0, p.N_r * psi_dot + p.D_r * psi_dot * abs(psi_dot)])
        if sim.steps == 1:
            sim.x[5] = psi_dot  # start turning from the first step on
    c, s = np.cos(sim.x[2]), np.sin(sim.x[2])
    world = np.array([c * sim.x[3] - s * sim.x[4], s * sim.x[3] + c * sim.x[4]])
    np.testing.assert_allclose(world, [0.2, 0.0], atol=5e-3)


def test_a_head_current_lowers_the_ground_speed_under_the_same_thrust():
    def ground_speed(current):
        sim = Simulator(_scene(), SimParams(current=CurrentParams(velocity=current)))
        for _ in range(200):
            sim.step([150.0, 0.0, 0.0])
        return sim.x[3]

    still, head, following = ground_speed((0.0, 0.0)), ground_speed((-0.2, 0.0)), ground_speed((0.2, 0.0))
    assert still > 0.3
    np.testing.assert_allclose(head, still - 0.2, atol=1e-3)  # same speed through the water
    np.testing.assert_allclose(following, still + 0.2, atol=1e-3)


def test_the_default_plant_is_the_ideal_one_bit_for_bit():
    ideal = Simulator(_scene(), SimParams())
    for k in range(20):
        tau = np.array([300.0 * np.sin(k), 100.0, -20.0])
        expected = falcon_step(ideal.x, tau, ideal.params.dt, FalconParams(), substeps=ideal.params.substeps)
        np.testing.assert_array_equal(ideal.step(tau), expected)
        np.testing.assert_array_equal(ideal.measure(), ideal.x)
        assert ideal.current_velocity == (0.0, 0.0)


def test_the_plant_gives_the_same_bits_with_and_without_its_compiled_integrator():
    # The plant integrates through one CasADi function (simulator.plant_integrator) and falls back to the
    # numpy model where that function would differ: both must give the same bits,
    # also with a thruster lag (a wrench per substep) and a varying current.
    from auv_core.water import CurrentParams

    params = SimParams(thruster_time_constant=0.1, substeps=7,
                       current=CurrentParams(velocity=(0.1, -0.2), sigma=0.05, time_constant=5.0, seed=3))
    compiled, on_numpy = Simulator(_scene(), params), Simulator(_scene(), params)
    assert compiled._integrator is not None
    on_numpy._integrator = None
    for k in range(30):
        tau = [400.0 * np.sin(0.3 * k), 150.0 * np.cos(0.2 * k), 40.0 * np.sin(0.5 * k)]
        assert compiled.step(tau).tobytes() == on_numpy.step(tau).tobytes()
        assert compiled.substep_positions.tobytes() == on_numpy.substep_positions.tobytes()
    assert abs(compiled.x[5]) > 0.1 and compiled.x[3] > 0.1  # it turned and moved


def test_thruster_lag_reaches_63_percent_at_one_time_constant():
    lag = 0.5
    sim = Simulator(_scene(), SimParams(dt=0.1, substeps=10, thruster_time_constant=lag))
    tau = np.array([200.0, 50.0, 10.0])
    f_cmd = allocate_thrust(tau)
    for _ in range(5):  # 0.5 s
        sim.step(tau)
    np.testing.assert_allclose(sim.thrust, f_cmd * (1.0 - np.exp(-1.0)), rtol=1e-12)
    for _ in range(60):
        sim.step(tau)
    np.testing.assert_allclose(sim.applied_tau, tau, rtol=1e-4)  # settled: B f = τ
    assert sim.limited_steps == 0


def test_a_lagged_plant_moves_less_in_the_first_step_than_an_instant_one():
    instant = Simulator(_scene(), SimParams())
    lagged = Simulator(_scene(), SimParams(thruster_time_constant=0.1))
    instant.step([500.0, 0, 0])
    lagged.step([500.0, 0, 0])
    assert 0.0 < lagged.x[3] < instant.x[3]
    assert lagged.applied_tau[0] < 500.0  # the mean wrench delivered over the step


def test_per_thruster_saturation_with_lag_clips_each_thruster():
    sim = Simulator(_scene(), SimParams(thruster_saturation=True, thruster_time_constant=0.1))
    for _ in range(30):
        sim.step([1000.0, 1000.0, 0.0])  # beyond the deliverable set
    assert np.max(np.abs(sim.thrust)) <= FalconParams().thrust_max + 1e-9
    np.testing.assert_allclose(np.max(np.abs(sim.thrust)), FalconParams().thrust_max, rtol=1e-3)
    assert sim.limited_steps == 30


def test_measurements_carry_noise_delay_and_dropouts_and_the_truth_is_kept():
    sensing = SensingParams(pose_sigma=(0.05, 0.05, 0.01), delay_steps=2, dropout_probability=0.3, seed=1)
    sim = Simulator(_scene(), SimParams(sensing=sensing))
    truth, reports, held = [sim.x.copy()], [sim.measure()], [sim.measure_held()]
    for _ in range(200):
        sim.step([200.0, 0.0, 0.0])
        truth.append(sim.x.copy())
        reports.append(sim.measure())
        held.append(sim.measure_held())
    lost = [k for k, r in enumerate(reports) if r is None]
    assert 40 < len(lost) < 80
    for k, r in enumerate(reports):
        if r is not None:
            assert abs(r[0] - truth[max(0, k - 2)][0]) < 5 * 0.05  # the state of 2 steps ago + noise
            np.testing.assert_array_equal(r[3:], truth[max(0, k - 2)][3:])  # no twist noise set
    for k in lost:
        np.testing.assert_array_equal(held[k], held[k - 1] if k else truth[0])  # a dropout holds
    assert sim.distance_to([truth[-1][0], truth[-1][1]]) == 0.0  # the plant's own state is the truth


def test_measured_obstacles_are_noisy_and_stable_within_a_step():
    ob = {"id": 1, "center": [2.0, 1.0], "radius": 0.3}
    sim = Simulator(_scene([ob]), SimParams(sensing=SensingParams(obstacle_position_sigma=0.1, seed=2)))
    first = sim.measured_obstacles()
    assert first == sim.measured_obstacles()
    assert first[0].center != (2.0, 1.0) and first[0].radius == 0.3
    sim.step(np.zeros(3))
    assert sim.measured_obstacles() != first
    assert sim.obstacles()[0].center == (2.0, 1.0)  # the truth is untouched


@pytest.mark.parametrize("kwargs, field", [
    ({"thruster_time_constant": -0.1}, "SimParams.thruster_time_constant"),
    ({"thruster_time_constant": 1e300}, "SimParams.thruster_time_constant"),
    ({"current": (0.2, 0.0)}, "SimParams.current"),
    ({"sensing": None}, "SimParams.sensing"),
])
def test_water_settings_are_validated_naming_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        SimParams(**kwargs)
