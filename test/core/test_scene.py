"""Scene format, validation errors (file, field, value) and obstacle motion (SPEC §9)."""

import math

import pytest
import yaml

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
