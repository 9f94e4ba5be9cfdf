"""auv_msgs_py.cdr_read: a MarkerArray or an Odometry read from its CDR bytes is the message rclpy
deserializes, field by field, for random messages; corrupted bytes it reads give what rclpy gives, and
what rclpy refuses it refuses too; the Inbox's reader hands the obstacle and odometry conversions the
same values and errors."""

from __future__ import annotations

import array
import math
import random
from functools import partial

import numpy as np
import pytest
from geometry_msgs.msg import Point, PoseStamped
from nav_msgs.msg import Odometry, Path
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray, UVCoordinate

from auv_core.obstacles import ObstacleState
from auv_msgs_py import conversions as cv
from auv_msgs_py.cdr_read import Unreadable, marker_array, odometry, path
from auv_msgs_py.conversions import MessageRejected
from auv_msgs_py.inbox import _reader_for

WORDS = ["", "map", "obstacles", "obstacle_velocities", "ünïcödé", "a" * 37, "odom/base_link"]


def _float(rng: random.Random) -> float:
    return rng.choice([0.0, -0.0, 1.5, -3.25, 1e300, -1e-300, math.inf, -math.inf, math.nan,
                       rng.uniform(-50, 50)])


def _f32(rng: random.Random) -> float:
    return float(np.float32(rng.choice([0.0, 1.0, 0.5, rng.uniform(-2, 2), math.inf])))


def random_header(header, rng: random.Random) -> None:
    """Any stamp a header can carry (nanoseconds beyond 1e9 too) and any frame of WORDS."""
    header.stamp.sec = rng.randint(-2**31, 2**31 - 1)
    header.stamp.nanosec = rng.randint(0, 2**32 - 1)
    header.frame_id = rng.choice(WORDS)


def random_marker(rng: random.Random) -> Marker:
    m = Marker()
    random_header(m.header, rng)
    m.ns = rng.choice(WORDS)
    m.id, m.type, m.action = (rng.randint(-2**31, 2**31 - 1) for _ in range(3))
    for part in (m.pose.position, m.scale):
        part.x, part.y, part.z = (_float(rng) for _ in range(3))
    o = m.pose.orientation
    o.x, o.y, o.z, o.w = (_float(rng) for _ in range(4))
    m.color.r, m.color.g, m.color.b, m.color.a = (_f32(rng) for _ in range(4))
    m.lifetime.sec, m.lifetime.nanosec = rng.randint(-5, 5), rng.randint(0, 10**9 - 1)
    m.frame_locked = rng.random() < 0.5
    m.points = [Point(x=_float(rng), y=_float(rng), z=_float(rng))
                for _ in range(rng.choice([0, 1, 2, 5]))]
    m.colors = [ColorRGBA(r=_f32(rng), g=_f32(rng), b=_f32(rng), a=_f32(rng))
                for _ in range(rng.choice([0, 2]))]
    m.texture_resource = rng.choice(WORDS)
    m.texture.header.frame_id = rng.choice(WORDS)
    m.texture.format = rng.choice(WORDS)
    m.texture.data = bytes(rng.randrange(256) for _ in range(rng.choice([0, 3, 8])))
    m.uv_coordinates = [UVCoordinate(u=_f32(rng), v=_f32(rng)) for _ in range(rng.choice([0, 1, 3]))]
    m.text = rng.choice(WORDS)
    m.mesh_resource = rng.choice(WORDS)
    m.mesh_file.filename = rng.choice(WORDS)
    m.mesh_file.data = bytes(rng.randrange(256) for _ in range(rng.choice([0, 5])))
    m.mesh_use_embedded_materials = rng.random() < 0.5
    return m


def plain(value):
    """A deserialized rclpy message or a cdr_read object as nested plain data (NaN as a string)."""
    if hasattr(value, "get_fields_and_field_types"):
        return {k: plain(getattr(value, k)) for k in value.get_fields_and_field_types()}
    if hasattr(value, "__dict__"):
        return {k: plain(v) for k, v in vars(value).items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, (bytes, array.array, np.ndarray)):
        return bytes(value)
    if isinstance(value, float) and math.isnan(value):
        return "nan"
    return value


@pytest.mark.parametrize("seed", range(40))
def test_a_random_array_reads_as_rclpy_deserializes_it(seed):
    rng = random.Random(seed)
    msg = MarkerArray(markers=[random_marker(rng) for _ in range(rng.choice([0, 1, 2, 6]))])
    data = serialize_message(msg)
    assert plain(marker_array(data)) == plain(deserialize_message(data, MarkerArray))


def random_odometry(rng: random.Random) -> Odometry:
    m = Odometry()
    random_header(m.header, rng)
    m.child_frame_id = rng.choice(WORDS)
    p, o = m.pose.pose.position, m.pose.pose.orientation
    p.x, p.y, p.z = (_float(rng) for _ in range(3))
    o.x, o.y, o.z, o.w = (_float(rng) for _ in range(4))
    for part in (m.twist.twist.linear, m.twist.twist.angular):
        part.x, part.y, part.z = (_float(rng) for _ in range(3))
    m.pose.covariance = [_float(rng) for _ in range(36)]
    m.twist.covariance = [_float(rng) for _ in range(36)]
    return m


@pytest.mark.parametrize("seed", range(20))
def test_a_random_odometry_reads_as_rclpy_deserializes_it(seed):
    data = serialize_message(random_odometry(random.Random(seed)))
    assert plain(odometry(data)) == plain(deserialize_message(data, Odometry))


def _random_array(rng: random.Random) -> MarkerArray:
    return MarkerArray(markers=[random_marker(rng) for _ in range(2)])


def corrupted(rng: random.Random, data: bytes) -> bytes:
    """``data`` truncated (one time in three, or when there is no payload to flip), else 1-4 of its
    payload bytes set at random."""
    out = bytearray(data)
    if rng.randrange(3) == 0 or len(out) <= 4:
        return bytes(out[:rng.randrange(len(out))])
    for _ in range(rng.randint(1, 4)):
        out[rng.randrange(4, len(out))] = rng.randrange(256)
    return bytes(out)


def both_reads(data: bytes, msg_type, read) -> tuple[object | None, object | None]:
    """(rclpy's message or None where it refuses the bytes, this reader's or None where it leaves
    them to rclpy); a reader that reads what rclpy refuses fails the test."""
    try:
        expected = deserialize_message(data, msg_type)
    except Exception:
        expected = None
    try:
        got = read(data)
    except Unreadable:
        got = None
    assert expected is not None or got is None, "read bytes rclpy refuses"
    return expected, got


@pytest.mark.parametrize(("make", "msg_type", "read"), [(_random_array, MarkerArray, marker_array),
                                                        (random_odometry, Odometry, odometry)])
def test_corrupted_bytes_read_as_rclpy_reads_them_or_are_left_to_it(make, msg_type, read):
    rng = random.Random(7)
    checked = refused_by_both = 0
    for _ in range(400):
        expected, got = both_reads(corrupted(rng, serialize_message(make(rng))), msg_type, read)
        if expected is None:
            refused_by_both += 1
        elif got is not None:
            assert plain(got) == plain(expected)
            checked += 1
    assert checked > 50 and refused_by_both > 50


@pytest.mark.parametrize(("msg", "read"), [
    (MarkerArray(markers=[random_marker(random.Random(1))]), marker_array),
    (random_odometry(random.Random(1)), odometry)])
def test_other_encodings_are_left_to_rclpy(msg, read):
    data = serialize_message(msg)
    with pytest.raises(Unreadable):
        read(b"\x00\x00" + data[2:])  # big-endian CDR: not this reader's
    with pytest.raises(Unreadable):
        read(data + b"\x00" * 8)  # more than the padding after it


def _obstacles():
    return [ObstacleState(1, (2.0, 1.0), 0.4, (0.1, -0.2)), ObstacleState(2, (5.0, -1.5), 0.7, (0.0, 0.0))]


def test_the_inbox_reader_gives_the_conversion_the_same_obstacles_and_refusals():
    read = _reader_for(MarkerArray)
    good = cv.obstacles_to_markers(_obstacles(), 3.0, "map")
    data = serialize_message(good)
    assert cv.obstacles_from_markers(read(data), "map") == cv.obstacles_from_markers(good, "map")
    # A refusal names the same field and value either way.
    bad = cv.obstacles_to_markers(_obstacles(), 3.0, "map")
    bad.markers[0].scale.x = -1.0
    bad.markers[1].header.frame_id = "elsewhere"
    for msg in (bad,):
        with pytest.raises(MessageRejected) as usual:
            cv.obstacles_from_markers(msg, "map")
        with pytest.raises(MessageRejected) as fast:
            cv.obstacles_from_markers(read(serialize_message(msg)), "map")
        assert str(fast.value) == str(usual.value)
    # Bytes the reader leaves to rclpy still arrive (read the usual way).
    padded = read(data + b"\x00" * 8)
    assert cv.obstacles_from_markers(padded, "map") == cv.obstacles_from_markers(good, "map")


def test_the_inbox_reader_gives_the_odometry_conversion_the_same_state_and_refusals():
    read = _reader_for(Odometry)
    convert = partial(cv.state_from_odometry, world_frame="map", body_frame="base_link")
    good = cv.state_to_odometry(np.array([1.0, -2.0, 0.3, 0.5, -0.1, 0.05]), 4.2, "map", "base_link")
    data = serialize_message(good)
    assert np.array_equal(convert(read(data)), convert(good))
    rng = random.Random(3)
    refusals = 0
    for _ in range(200):  # random field values: the same state or the same refusal (field, value, why)
        msg = random_odometry(rng)
        msg.header.frame_id = rng.choice(["map", "map", "odom"])
        msg.child_frame_id = rng.choice(["base_link", "base_link", ""])
        try:
            usual = convert(msg)
        except MessageRejected as err:
            with pytest.raises(MessageRejected) as fast:
                convert(read(serialize_message(msg)))
            assert str(fast.value) == str(err)
            refusals += 1
        else:
            assert np.array_equal(convert(read(serialize_message(msg))), usual, equal_nan=True)
    assert refusals > 20


# --- nav_msgs/Path ------------------------------------------------------------------------------


def random_path(rng: random.Random) -> Path:
    """Any Path: frames, stamps and numbers as a planner (or an attacker) may send them."""
    msg = Path()
    msg.header.frame_id = rng.choice(WORDS)
    msg.header.stamp.sec, msg.header.stamp.nanosec = rng.randint(-2**31, 2**31 - 1), rng.randint(0, 10**9 - 1)
    t = rng.uniform(0.0, 100.0)
    for _ in range(rng.choice([0, 1, 2, 5, 21])):
        t += rng.choice([0.2, 0.0, -0.1, rng.uniform(0.0, 2.0)])
        pose = PoseStamped()
        pose.header.frame_id = rng.choice(["map", "map", "", *WORDS])
        pose.header.stamp = cv.sec_to_time(max(t, 0.0)) if rng.random() < 0.9 else cv.Time(
            sec=rng.randint(-2**31, 2**31 - 1), nanosec=rng.randint(0, 2**32 - 1))
        p, q = pose.pose.position, pose.pose.orientation
        p.x, p.y, p.z = (rng.uniform(-100, 100) if rng.random() < 0.8 else _float(rng) for _ in range(3))
        q.x, q.y, q.z, q.w = (rng.uniform(-1, 1) if rng.random() < 0.9 else _float(rng) for _ in range(4))
        msg.poses.append(pose)
    return msg


def path_outcome(msg):
    """What the tracker's check makes of a Path: its stamps and poses, or the refusal's text."""
    try:
        stamps, poses = cv.path_poses_from_msg(msg, "map")
    except MessageRejected as err:
        return str(err)
    return plain([stamps.tolist(), poses.tolist()])


@pytest.mark.parametrize("seed", range(30))
def test_a_random_path_reads_as_rclpy_deserializes_it(seed):
    rng = random.Random(100 + seed)
    data = serialize_message(random_path(rng))
    fast, usual = path(data), deserialize_message(data, Path)
    assert plain(fast) == plain(usual)
    assert path_outcome(fast) == path_outcome(usual)


def test_corrupted_paths_read_as_rclpy_reads_them_or_are_left_to_it():
    rng = random.Random(9)
    checked = refused_by_both = refusals = 0
    for _ in range(600):
        expected, got = both_reads(corrupted(rng, serialize_message(random_path(rng))), Path, path)
        if expected is None:
            refused_by_both += 1
        elif got is not None:
            assert plain(got) == plain(expected)
            outcome = path_outcome(got)
            assert outcome == path_outcome(expected)
            refusals += isinstance(outcome, str)
            checked += 1
    assert checked > 100 and refused_by_both > 50 and refusals > 20


def test_the_inbox_reader_gives_the_tracker_the_same_plan_and_refusals():
    from auv_core.plan import Plan

    read = _reader_for(Path)
    plan = Plan(4.0 + 0.2 * np.arange(21), np.column_stack([np.arange(21) * 0.3, np.ones(21), np.zeros(21)]))
    good = cv.plan_to_path(plan)
    data = serialize_message(good)
    fast = read(data)
    assert path_outcome(fast) == path_outcome(good) and cv.stamp_key(fast.header.stamp) == cv.stamp_key(
        good.header.stamp)
    shared, usual_plan = cv.plan_from_path_msg(fast), cv.plan_from_path_msg(good)  # fleet plan sharing's
    assert shared.times.tolist() == usual_plan.times.tolist()
    assert shared.poses.tolist() == usual_plan.poses.tolist()
    bad = cv.plan_to_path(plan)
    bad.poses[3].pose.position.y = math.nan
    bad.poses[7].header.frame_id = "odom"
    with pytest.raises(MessageRejected) as usual:
        cv.path_poses_from_msg(bad, "map")
    with pytest.raises(MessageRejected) as fast_err:
        cv.path_poses_from_msg(read(serialize_message(bad)), "map")
    assert str(fast_err.value) == str(usual.value) and usual.value.field == "poses[3].pose.position.y"
    # Bytes the reader leaves to rclpy still arrive (read the usual way).
    assert path_outcome(read(data + b"\x00" * 8)) == path_outcome(good)
    with pytest.raises(Unreadable):
        path(b"\x00\x00" + data[2:])  # big-endian CDR: not this reader's
    nul = bytearray(data)
    nul[nul.index(b"map\x00") + 1] = 0  # "m\0p": rclpy's string ends at the first NUL
    with pytest.raises(Unreadable):
        path(bytes(nul))
    assert read(bytes(nul)).header.frame_id == deserialize_message(bytes(nul), Path).header.frame_id == "m"
