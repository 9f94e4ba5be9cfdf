"""The simulated sonar (ray casting, occlusion, REP-117 values, determinism) and the obstacle tracker
(circle fit, CV Kalman filter, birth, death, stable ids), the planner's uncertainty handling."""

import math

import numpy as np
import pytest

from auv_core.hazard import hazard_sigma
from auv_core.obstacle_tracking import ObstacleTracker, ObstacleTrackingParams, fit_circle
from auv_core.obstacles import ObstacleState
from auv_core.planner import inflate_uncertain
from auv_core.sonar import Sonar, SonarParams, ray_cast
from auv_core.trigger import EventTrigger

EXACT = SonarParams(enabled=True, range_sigma=0.0, dropout_probability=0.0, false_return_probability=0.0)


def test_ray_cast_hits_the_near_side_and_the_nearer_circle_occludes_the_farther():
    near = ObstacleState(1, (2.0, 0.0), 0.5)
    far = ObstacleState(2, (4.0, 0.0), 0.5)
    s = ray_cast(np.zeros(2), np.array([0.0, math.pi / 2, math.pi]), [far, near])
    assert s[0] == pytest.approx(1.5)          # the near circle's surface, not the far one's
    assert math.isinf(s[1]) and math.isinf(s[2])


def test_scan_is_in_the_body_frame_with_rep117_values():
    sonar = Sonar(SonarParams(enabled=True, fov=math.pi, beams=181, range_max=3.0, range_sigma=0.0,
                              dropout_probability=0.0, false_return_probability=0.0))
    # The vehicle faces +y (ψ = π/2): an obstacle to its world east is on its right, θ = −π/2.
    scan = sonar.scan(0.0, np.array([0.0, 0.0, math.pi / 2]), [ObstacleState(1, (2.0, 0.0), 0.5),
                                                                ObstacleState(2, (0.0, 5.0), 0.5)])
    assert scan.angle_min == pytest.approx(-math.pi / 2)
    assert scan.ranges[0] == pytest.approx(1.5)          # first beam, θ = −π/2: east
    assert math.isinf(scan.ranges[90]) and scan.ranges[90] > 0  # ahead: 4.5 m > range_max → +inf
    blind = Sonar(SonarParams(enabled=True, range_min=1.0, range_sigma=0.0, dropout_probability=0.0,
                              false_return_probability=0.0))
    close = blind.scan(0.0, np.zeros(3), [ObstacleState(1, (0.8, 0.0), 0.2)])
    assert close.ranges[180] == -math.inf                # nearer than range_min


def test_noise_dropouts_and_false_returns_are_seeded_and_deterministic():
    params = SonarParams(enabled=True, dropout_probability=0.1, false_return_probability=0.05, seed=7)
    world = [ObstacleState(1, (2.0, 0.5), 0.4)]
    a = [Sonar(params).scan(0.0, np.zeros(3), world).ranges for _ in range(2)]
    np.testing.assert_array_equal(a[0], a[1])
    b = Sonar(SonarParams(enabled=True, dropout_probability=0.1, false_return_probability=0.05, seed=8))
    assert not np.array_equal(np.nan_to_num(a[0]), np.nan_to_num(b.scan(0.0, np.zeros(3), world).ranges))
    assert 10 < int(np.isnan(a[0]).sum()) < 60                   # ~10 % of 360 beams dropped


@pytest.mark.parametrize("bad", [{"beams": 1}, {"range_min": 7.0}, {"fov": 0.0}, {"rate": -1.0},
                                 {"dropout_probability": 0.9}, {"range_sigma": math.nan}])
def test_bad_sonar_settings_are_refused_naming_the_field(bad):
    with pytest.raises(ValueError, match=f"SonarParams.{next(iter(bad))}|range_min"):
        SonarParams(**bad)


def test_rate_must_divide_the_control_rate():
    assert SonarParams(rate=2.5).steps_per_scan(0.2) == 2
    with pytest.raises(ValueError, match="SonarParams.rate"):
        SonarParams(rate=3.0).steps_per_scan(0.2)


def test_circle_fit_from_the_near_side_recovers_centre_and_radius_with_a_covariance():
    angles = np.linspace(math.pi - 0.6, math.pi + 0.6, 15)   # the arc facing the sensor at the origin
    rng = np.random.default_rng(0)
    pts = np.column_stack([3.0 + 0.35 * np.cos(angles), 1.0 + 0.35 * np.sin(angles)])
    pts += rng.normal(0.0, 0.01, pts.shape)
    det = fit_circle(pts, np.zeros(2), ObstacleTrackingParams(point_sigma=0.01))
    assert det is not None
    assert np.hypot(*(det.center - (3.0, 1.0))) < 0.05 and abs(det.radius - 0.35) < 0.05
    assert np.all(np.linalg.eigvalsh(det.cov) > 0)


def _run(world_at, steps, params=EXACT, tracking=None, pose=None):
    pose = np.zeros(3) if pose is None else pose
    sonar, tracker = Sonar(params), ObstacleTracker(tracking)
    out = []
    for k in range(steps):
        out.append(tracker.update(sonar.scan(0.2 * k, pose, world_at(0.2 * k)), pose))
    return tracker, out


def test_a_moving_obstacle_is_confirmed_after_k_hits_and_its_velocity_estimated():
    def world(t):
        return [ObstacleState(5, (3.0 + 0.1 * t, -1.0 + 0.05 * t), 0.3, (0.1, 0.05))]
    params = SonarParams(enabled=True, seed=3)
    tracker, out = _run(world, 100, params, ObstacleTrackingParams(birth_hits=3))
    assert out[1] == [] and len(out[2]) == 1               # born at the third hit
    est = out[-1][0]
    assert est.id == 1 and all(len(o) == 1 and o[0].id == 1 for o in out[2:])  # one stable id
    truth = world(0.2 * 99)[0]
    assert math.dist(est.center, truth.center) < 0.05
    assert math.dist(est.velocity, truth.velocity) < 0.03
    assert 0.0 < est.position_sigma < 0.05 and 0.0 < est.velocity_sigma < 0.05


def test_an_occluded_track_survives_and_a_vanished_one_dies_after_m_misses():
    screen = ObstacleState(1, (1.5, 0.0), 0.4)
    hidden = ObstacleState(2, (4.0, 0.0), 0.3)
    gone = ObstacleState(3, (0.0, 3.0), 0.3)
    tracking = ObstacleTrackingParams(death_misses=5)

    def world(t):  # the hidden one is in the open first, then the screen moves in front of it
        return ([screen] if t >= 2.0 else []) + [hidden] + ([gone] if t < 2.0 else [])
    tracker, out = _run(world, 30, tracking=tracking)
    ids_before = {o.id for o in out[9]}
    assert len(ids_before) == 2
    after = {round(o.center[1]): o.id for o in out[-1]}
    assert len(out[9 + 4]) >= 2                            # four misses: still tracked
    assert 3 not in after                                   # the vanished one (y = 3) is gone
    hidden_id = next(o.id for o in out[9] if o.center[0] > 3.0)
    assert hidden_id in {o.id for o in out[-1]}             # the occluded one kept its id


def test_estimates_can_be_predicted_between_scans_without_changing_the_tracks():
    def world(t):
        return [ObstacleState(1, (3.0 + 0.1 * t, 0.0), 0.3, (0.1, 0.0))]
    tracker, out = _run(world, 40)
    last = tracker.estimates()[0]
    ahead = tracker.estimates(tracker.t + 1.0)[0]
    assert ahead.center[0] == pytest.approx(last.center[0] + last.velocity[0], abs=1e-9)
    assert ahead.position_sigma > last.position_sigma
    assert tracker.estimates()[0] == last


def test_inflation_and_trigger_dead_band_leave_the_ground_truth_alone():
    truth = [ObstacleState(1, (1.0, 1.0), 0.3, (0.1, 0.0))]
    assert inflate_uncertain(truth, 2.0, 2.0) == truth
    assert hazard_sigma((0.0, 0.0), truth) == 0.0
    est = [ObstacleState(1, (1.0, 1.0), 0.3, (0.1, 0.0), position_sigma=0.03, velocity_sigma=0.02)]
    assert inflate_uncertain(est, 2.0, 2.0)[0].radius == pytest.approx(0.3 + 2 * math.hypot(0.03, 0.04))
    assert hazard_sigma((0.0, 0.0), est) > 0.0


def test_noisy_estimates_do_not_depart_the_hazard_every_step_with_the_dead_band():
    rng = np.random.default_rng(1)

    def noisy(t, sp=0.03, sw=0.02):
        c = (0.5 + 0.05 * t + rng.normal(0, sp), 0.4 + rng.normal(0, sp))
        w = (0.05 + rng.normal(0, sw), rng.normal(0, sw))
        return [ObstacleState(1, c, 0.3, w, sp, sw)]
    counts = {}
    for k in (0.0, 3.0):
        trig = EventTrigger((0.0, 0.0), 10, 0.2, noise_sigmas=k)
        trig.record_solve(0.0, noisy(0.0))
        counts[k] = sum(trig.hazard_departed(0.2 * i, noisy(0.2 * i)) for i in range(1, 10))
    assert counts[0.0] == 9          # the paper's test departs at every step under noise
    assert counts[3.0] <= 1


def test_the_closed_loop_with_the_sonar_reaches_fig4_on_tracked_obstacles():
    from auv_core.closed_loop import run_closed_loop
    from auv_core.mission import Mission
    from auv_core.scene import load_scene

    run = run_closed_loop(Mission(load_scene("fig4"), obstacle_source="sonar"))
    assert run.outcome == "reached" and run.min_clearance > 0.0 and run.non_finite_outputs == 0
    # The planner saw estimates (track ids, with σ), near the true obstacles once they were confirmed.
    t, _, truth, seen = run.sensed[-1]
    assert seen and all(o.position_sigma > 0.0 for o in seen)
    for o in truth:
        assert min(math.dist(o.center, e.center) for e in seen) < 0.1


def test_an_obstacle_appearing_close_is_confirmed_at_its_first_scan():
    """k hits cost 0.4 s; an obstacle that pops up 0.4 m from the vehicle is planned around at once."""
    def world(t):
        return [ObstacleState(1, (4.0, 0.0), 0.3)] + ([ObstacleState(2, (0.0, 0.7), 0.3)] if t >= 1.0 else [])
    _, out = _run(world, 8)
    assert [len(o) for o in out] == [0, 0, 1, 1, 1, 2, 2, 2]   # far: after 3 hits; near: at once (t = 1.0)
