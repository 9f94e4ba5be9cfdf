"""Plant profiles: the shipped realistic profile, what it sets in a mission, seeds, bad files."""

import pytest

from auv_core.models import FalconParams, scaled_falcon
from auv_core.plant_profile import ProfileError, load_profile, parse_profile, shipped_profiles
from auv_core.scene import load_scene, parse_scene

BARE = parse_scene({"name": "bare", "start": [0, 0, 0], "target": [3, 0, 0], "obstacles": []})


def test_the_realistic_profile_sets_the_issues_plant_and_the_trackers_estimator():
    assert "realistic" in shipped_profiles()
    profile = load_profile("realistic")
    m = profile.mission(BARE)
    sim = m.sim_params
    assert sim.current.mean_speed == pytest.approx(0.2, abs=1e-4) and sim.current.varies
    assert sim.falcon == scaled_falcon(FalconParams(), added_mass=1.2, damping=0.8)
    assert m.vehicle.model == FalconParams()  # the controllers keep the nominal model
    assert sim.thruster_time_constant == 0.1
    assert sim.sensing.pose_sigma == (0.05, 0.05, 0.0175) and sim.sensing.obstacle_position_sigma > 0
    assert m.tracker_params.disturbance_estimation is True
    assert m.tracker_params.thruster_time_constant == sim.thruster_time_constant  # the tracker knows the lag
    assert profile.summary()["plant_model"] == {"added_mass": 1.2, "damping": 0.8}


def test_runs_get_their_own_reproducible_noise_seeds():
    profile = load_profile("realistic")
    a, b = profile.mission(BARE, seed_offset=5), profile.mission(BARE, seed_offset=6)
    assert a.sim_params.sensing.seed != b.sim_params.sensing.seed
    assert a.sim_params.current.seed != b.sim_params.current.seed
    assert profile.mission(BARE, seed_offset=5).sim_params == a.sim_params


def test_a_scenes_own_current_wins_over_the_profiles():
    scene = load_scene("fig4_current")
    assert load_profile("realistic").mission(scene).sim_params.current == scene.current


def test_an_empty_profile_is_the_ideal_plant():
    m = parse_profile({"name": "none"}).mission(BARE)
    assert m.sim_params.current.is_still_water and m.sim_params.sensing.is_ideal
    assert m.sim_params.thruster_time_constant == 0.0 and m.sim_params.falcon == FalconParams()


@pytest.mark.parametrize("data, message", [
    ({"currents": {}}, "unknown key"),
    ({"plant_model": {"added_mass": 0.0}}, "plant_model.added_mass"),
    ({"plant_model": {"mass": 1.2}}, "unknown key"),
    ({"thrusters": {"time_constant": -0.1}}, "thrusters.time_constant"),
    ({"thrusters": {"saturation": "yes"}}, "thrusters.saturation"),
    ({"sensing": {"dropout_probability": 2}}, "SensingParams.dropout_probability"),
    ({"sensing": {"pose_sigma": [0.1]}}, "SensingParams.pose_sigma"),
    ({"current": {"velocity": [1e300, 0]}}, "current.velocity"),
    ({"tracker": {"no_such_field": 1}}, "no_such_field"),
    ([1, 2], "must be a mapping"),
])
def test_a_bad_profile_is_refused_naming_the_field(data, message):
    with pytest.raises(ProfileError, match=message):
        parse_profile(data, "p.yaml")


def test_a_missing_profile_names_the_shipped_ones(tmp_path):
    with pytest.raises(ProfileError, match="realistic"):
        load_profile("no_such_profile")
    with pytest.raises(ProfileError, match="no such file"):
        load_profile(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("sensing: {seed: 1}\nsensing: {seed: 2}\n")
    with pytest.raises(ProfileError, match="twice"):
        load_profile(bad)
