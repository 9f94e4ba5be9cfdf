"""Scene format, validation errors (file, field, value) and obstacle motion (SPEC §9)."""

import math

import pytest
import yaml

from auv_core import scene as scene_module
from auv_core.config import Vehicle
from auv_core.scene import (
    SceneError,
    load_scene,
    obstacles_at,
    parse_scene,
    random_scene,
    scene_to_dict,
    shipped_scenes,
)

BASE = {
    "name": "t",
    "start": [0.0, 0.0, 0.0],
    "target": [3.0, 0.0, 0.0],
    "obstacles": [
        {"id": 1, "center": [1.0, 1.0], "radius": 0.2, "velocity": [0.1, 0.0], "moves_at": 2.0,
         "changes": [{"at": 5.0, "velocity": [0.0, -0.2]}], "appears_at": 1.0, "disappears_at": 8.0},
        {"id": 2, "center": [2.0, -1.0], "radius": 0.3},
    ],
}


def test_shipped_scenes_load_with_paper_counts():
    assert set(shipped_scenes()) >= {"fig4", "fig6", "fig7"}
    counts = {name: len(load_scene(name).obstacles) for name in ("fig4", "fig6", "fig7")}
    assert counts == {"fig4": 2, "fig6": 7, "fig7": 10}
    fig4 = load_scene("fig4")
    speeds = sorted(round(math.hypot(*o.velocity), 6) for o in fig4.obstacles)
    assert speeds == sorted([0.025, round(math.hypot(0.005, 0.01), 6)])
    assert all(o.moves_at > 0 for o in fig4.obstacles)  # both at rest at first
    assert "reconstructed" in fig4.notes


def test_motion_rest_move_change_appear_disappear():
    scene = parse_scene(BASE)
    assert [o.id for o in obstacles_at(scene, 0.5)] == [2]          # 1 not yet appeared
    o = {s.id: s for s in obstacles_at(scene, 1.5)}[1]
    assert o.center == (1.0, 1.0) and o.velocity == (0.0, 0.0)      # at rest until moves_at
    o = {s.id: s for s in obstacles_at(scene, 4.0)}[1]
    assert o.center == pytest.approx((1.2, 1.0)) and o.velocity == (0.1, 0.0)
    o = {s.id: s for s in obstacles_at(scene, 6.0)}[1]
    assert o.center == pytest.approx((1.3, 0.8)) and o.velocity == (0.0, -0.2)
    assert [o.id for o in obstacles_at(scene, 8.0)] == [2]          # gone at disappears_at


def test_default_fixed_point_is_scene_centre():
    scene = parse_scene(BASE)
    assert scene.fixed_point_or_centre == pytest.approx((1.5, 0.0))
    assert parse_scene({**BASE, "fixed_point": [0.5, 0.5]}).fixed_point_or_centre == (0.5, 0.5)


@pytest.mark.parametrize(
    "patch, field, value",
    [
        ({"start": [0.0, 0.0]}, "start", "[0.0, 0.0]"),
        ({"duration": -1.0}, "duration", "-1.0"),
        ({"obstacles": [{"id": 1, "center": [0, 0], "radius": -0.2}]}, "obstacles[0].radius", "-0.2"),
        ({"obstacles": [{"id": 1, "center": [0, "a"], "radius": 0.2}]}, "obstacles[0].center[1]", "'a'"),
        ({"obstacles": [{"id": 1, "center": [0, 0], "radius": 0.2, "moves_at": 3.0,
                         "changes": [{"at": 2.0, "velocity": [0, 0]}]}]},
         "obstacles[0].changes[0].at", "2.0"),
        ({"obstacles": [{"id": 1, "center": [0, 0], "radius": 0.2, "appears_at": 5.0,
                         "disappears_at": 4.0}]}, "obstacles[0].disappears_at", "4.0"),
        ({"obstacles": [{"id": 1, "center": [0, 0], "radius": 0.2, "speed": 1}]}, "obstacles[0]", "speed"),
    ],
)
def test_validation_errors_name_file_field_value(tmp_path, patch, field, value):
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump({**BASE, **patch}))
    with pytest.raises(SceneError) as err:
        load_scene(path)
    msg = str(err.value)
    assert str(path) in msg and field in msg and value in msg


def test_duplicate_ids_and_unknown_scene_are_errors(tmp_path):
    dup = {**BASE, "obstacles": [{"id": 3, "center": [0, 0], "radius": 0.1}] * 2}
    with pytest.raises(SceneError, match="duplicate id"):
        parse_scene(dup)
    with pytest.raises(SceneError, match="no shipped scene named 'nope'"):
        load_scene("nope")


def test_random_scene_is_seeded_and_round_trips():
    a, b, c = random_scene(7), random_scene(7), random_scene(8)
    assert a == b and a != c
    again = parse_scene(scene_to_dict(a))
    for t in (0.0, 5.0, 17.3):
        assert obstacles_at(again, t) == obstacles_at(a, t)
    for o in obstacles_at(a, 0.0):  # start and target clear at t = 0
        assert math.dist(o.center, a.start[:2]) > o.radius + Vehicle.radius


# --- bad files and out-of-bounds values (issue 10): SceneError naming the file and the field -----------

OBSTACLE = {"id": 1, "center": [1.0, 1.0], "radius": 0.2}


def _text(**fields) -> str:
    return yaml.safe_dump({**BASE, **fields})


@pytest.mark.parametrize(
    "patch, field",
    [
        ({"duration": 1e300}, "duration"),
        ({"duration": 1e6}, "duration"),
        ({"start": [1e308, 0.0, 0.0]}, "start[0]"),
        ({"target": [0.0, 5000.0, 0.0]}, "target[1]"),
        ({"target": [0.0, 0.0, 1e300]}, "target[2]"),
        ({"fixed_point": [0.0, -1e300]}, "fixed_point[1]"),
        ({"auv_radius": 1e300}, "auv_radius"),
        ({"obstacles": [{**OBSTACLE, "radius": 1e300}]}, "obstacles[0].radius"),
        ({"obstacles": [{**OBSTACLE, "center": [1e300, 0.0]}]}, "obstacles[0].center[0]"),
        ({"obstacles": [{**OBSTACLE, "velocity": [1e308, 0.0]}]}, "obstacles[0].velocity"),
        ({"obstacles": [{**OBSTACLE, "velocity": [8.0, 8.0]}]}, "obstacles[0].velocity"),  # 11.3 m/s
        ({"obstacles": [{**OBSTACLE, "changes": [{"at": 1.0, "velocity": [0.0, 1e300]}]}]},
         "obstacles[0].changes[0].velocity"),
        ({"obstacles": [{**OBSTACLE, "moves_at": 1e300}]}, "obstacles[0].moves_at"),
        ({"obstacles": [{**OBSTACLE, "appears_at": 1e300}]}, "obstacles[0].appears_at"),
        ({"obstacles": [{**OBSTACLE, "disappears_at": 1e300}]}, "obstacles[0].disappears_at"),
        ({"obstacles": [{**OBSTACLE, "id": 2**31}]}, "obstacles[0].id"),
        ({"obstacles": [{**OBSTACLE, "id": -(2**31) - 1}]}, "obstacles[0].id"),
        # 10 m/s for 60 s from x = 900 m: leaves the ±1000 m area while present
        ({"obstacles": [{**OBSTACLE, "center": [900.0, 0.0], "velocity": [10.0, 0.0]}]}, "obstacles[0]"),
    ],
)
def test_magnitudes_beyond_the_bounds_are_refused_naming_the_field(tmp_path, patch, field):
    path = tmp_path / "big.yaml"
    path.write_text(_text(**patch))
    with pytest.raises(SceneError) as err:
        load_scene(path)
    msg = str(err.value)
    assert str(path) in msg and repr(field) in msg, msg


def test_the_bounds_themselves_are_accepted():
    lim = scene_module.SCENE_LIMITS
    scene = parse_scene({**BASE, "duration": lim.time, "start": [-lim.coordinate, lim.coordinate, 0.0],
                         "obstacles": [{"id": 2**31 - 1, "center": [0.0, 0.0], "radius": lim.radius,
                                        "velocity": [lim.speed, 0.0], "disappears_at": 10.0},
                                       {"id": -(2**31), "center": [5.0, 5.0], "radius": 0.1}]})
    assert scene.obstacles[0].id == 2**31 - 1 and scene.duration == lim.time


def test_a_400_digit_integer_is_refused_not_an_overflow_traceback(tmp_path):
    for field, text in [("duration", f"duration: {'9' * 400}\n"),
                        ("obstacles[0].radius", None), ("obstacles[0].id", None)]:
        path = tmp_path / "huge.yaml"
        if text is None:
            key = field.split(".")[-1]
            obstacle = {**OBSTACLE, key: "HUGE"}
            text = _text(obstacles=[obstacle]).replace("HUGE", "9" * 400)
        else:
            text = _text() + text
        path.write_text(text)
        with pytest.raises(SceneError) as err:
            load_scene(path)
        msg = str(err.value)
        assert repr(field) in msg and "400 digits" in msg and len(msg) < 300, msg


def test_a_file_that_is_not_utf8_is_refused(tmp_path):
    path = tmp_path / "latin1.yaml"
    path.write_bytes(_text().encode().replace(b"name: t", b"name: caf\xe9"))  # Latin-1
    with pytest.raises(SceneError, match=r"not UTF-8 text \(byte 0xe9 at line \d+"):
        load_scene(path)


def test_a_directory_is_refused(tmp_path):
    for path in (tmp_path / "scene.yaml", tmp_path / "scenes"):
        path.mkdir()
        with pytest.raises(SceneError, match="is a directory"):
            load_scene(path)


def test_an_oversized_file_is_refused(tmp_path):
    path = tmp_path / "big.yaml"
    path.write_text(_text() + "#" * scene_module.SCENE_LIMITS.max_file_bytes)
    with pytest.raises(SceneError, match="larger than a scene file may be"):
        load_scene(path)


@pytest.mark.parametrize(
    "text, key",
    [
        ("name: a\nname: b\nstart: [0, 0, 0]\ntarget: [1, 0, 0]\nobstacles: []\n", "'name'"),
        ("name: a\nstart: [0, 0, 0]\ntarget: [1, 0, 0]\nobstacles:\n  - id: 1\n    center: [0, 0]\n"
         "    radius: 0.2\n    radius: 0.3\n", "'radius'"),
        ("name: a\nstart: [0, 0, 0]\ntarget: [1, 0, 0]\nobstacles: [{id: 1, id: 2, center: [0, 0], "
         "radius: 1}]\n", "'id'"),
    ],
)
def test_a_key_given_twice_is_refused_not_silently_the_last(tmp_path, text, key):
    path = tmp_path / "dup.yaml"
    path.write_text(text)
    with pytest.raises(SceneError, match=f"key {key} given twice, at lines"):
        load_scene(path)


def test_yaml_merge_keys_are_not_duplicates():
    text = "base: &b {radius: 0.2}\n"
    assert scene_module.load_yaml(text + "x: {<<: *b, radius: 0.3}\n")["x"] == {"radius": 0.3}


@pytest.mark.parametrize("text", ["just a string\n", "- 1\n- 2\n", "", "42\n"])
def test_a_file_that_is_not_a_mapping_is_refused(tmp_path, text):
    path = tmp_path / "flat.yaml"
    path.write_text(text)
    with pytest.raises(SceneError, match="a scene must be a mapping"):
        load_scene(path)


def test_unknown_keys_are_refused_even_if_not_strings(tmp_path):
    path = tmp_path / "keys.yaml"
    path.write_text(_text() + "1: x\nspeed: 3\n")
    with pytest.raises(SceneError, match=r"unknown field\(s\) \['1', 'speed'\]"):
        load_scene(path)


def test_too_many_obstacles_are_refused():
    many = [{"id": i, "center": [0.0, 0.0], "radius": 0.1} for i in range(1001)]
    with pytest.raises(SceneError, match="'obstacles' has 1001 entries"):
        parse_scene({**BASE, "obstacles": many})


# --- the current field (issue 11) -------------------------------------------------------------------


def test_the_current_field_parses_with_its_optional_parts_and_round_trips():
    from auv_core.water import CurrentParams

    assert parse_scene(BASE).current is None
    plain = parse_scene({**BASE, "current": {"velocity": [0.2, -0.1]}})
    assert plain.current == CurrentParams(velocity=(0.2, -0.1))
    full = parse_scene({**BASE, "current": {"velocity": [0.1, 0.1], "seed": 5, "gauss_markov": {
        "sigma": 0.02, "time_constant": 20.0, "direction_sigma": 0.1, "speed_max": 0.5}}})
    assert full.current == CurrentParams(velocity=(0.1, 0.1), sigma=0.02, time_constant=20.0,
                                         direction_sigma=0.1, speed_max=0.5, seed=5)
    assert parse_scene(scene_to_dict(full)).current == full.current


def test_the_shipped_current_scene_is_fig4_in_a_current_at_45_degrees_to_the_path():
    fig4, current = load_scene("fig4"), load_scene("fig4_current")
    assert current.obstacles == fig4.obstacles and current.start == fig4.start
    assert current.current is not None and current.current.varies
    assert math.hypot(*current.current.velocity) == pytest.approx(0.2, abs=1e-3)
    path = math.atan2(fig4.target[1] - fig4.start[1], fig4.target[0] - fig4.start[0])
    flow = math.atan2(current.current.velocity[1], current.current.velocity[0])
    # from 45° off the bow: the flow makes 135° with the direction of travel (against it, and across)
    assert abs(math.degrees(flow - path)) == pytest.approx(135.0, abs=0.1)


@pytest.mark.parametrize("current, field", [
    ([0.1, 0.0], "field 'current' must be a mapping"),
    ({"gauss_markov": {"sigma": 0.1}}, "missing 'velocity'"),
    ({"velocity": [0.1]}, "current.velocity"),
    ({"velocity": [1e300, 0.0]}, r"current.velocity\[0\]"),
    ({"velocity": [0.1, 0.0], "spin": 1}, "unknown key"),
    ({"velocity": [0.1, 0.0], "gauss_markov": {"tau": 1}}, "unknown key"),
    ({"velocity": [0.1, 0.0], "gauss_markov": {"time_constant": -1.0}}, "CurrentParams.time_constant"),
    ({"velocity": [0.1, 0.0], "gauss_markov": {"sigma": "big"}}, "current.gauss_markov.sigma"),
    ({"velocity": [0.1, 0.0], "seed": "x"}, "current.seed"),
])
def test_a_bad_current_is_refused_naming_the_field(current, field):
    with pytest.raises(SceneError, match=field):
        parse_scene({**BASE, "current": current}, "s.yaml")
