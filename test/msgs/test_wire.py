"""The simulator's per-step messages as patched bytes (auv_msgs_py.wire): a reader gets exactly the message
the conversion functions build, whatever the values, frames, obstacle sets; bad values are refused."""

import math

import numpy as np
import pytest
from nav_msgs.msg import Odometry, Path
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import MarkerArray

from auv_core.obstacles import ObstacleState
from auv_core.plan import Plan
from auv_msgs_py import conversions as cv
from auv_msgs_py import wire
from auv_msgs_py.frames import Frames
from auv_msgs_py.tf import tf_message


def read(data: bytes, msg_type):
    """The message a subscriber (or a bag reader) gets from these bytes."""
    return deserialize_message(data, msg_type)


def usual(msg):
    """What a subscriber gets when the node publishes the message object (float32 colours rounded)."""
    return read(serialize_message(msg), type(msg))


def test_every_message_equals_the_usual_one_over_random_steps():
    rng = np.random.default_rng(16)
    frames = Frames("falcon/odom", "falcon/base_link")
    covariance = cv.odometry_covariance((0.1, 0.1, 0.01), (0.02, 0.02, 0.01))
    obstacles_wire, odom_wire = wire.ObstacleWire(frames.world), wire.OdometryWire(frames, covariance)
    tf_wire, clock_wire = wire.TransformWire(frames), wire.ClockWire()
    layouts = set()
    for _ in range(120):
        # obstacle sets change (ids appear and vanish): each new layout is built and checked once
        ids = sorted(rng.choice(12, size=int(rng.integers(0, 4)), replace=False).tolist())
        layouts.add(tuple(ids))
        obstacles = [ObstacleState(i, tuple(rng.normal(0.0, 80.0, 2)), float(rng.uniform(0.05, 5.0)),
                                   tuple(rng.normal(0.0, 1.5, 2))) for i in ids]
        t = float(rng.choice([0.0, rng.uniform(0.0, 2e5), 0.2 * int(rng.integers(0, 10_000))]))
        x = rng.normal(0.0, 30.0, 6)
        assert read(obstacles_wire.serialized(obstacles, t), MarkerArray) == usual(
            cv.obstacles_to_markers(obstacles, t, frames.world))
        assert read(odom_wire.serialized(x, t), Odometry) == usual(
            cv.state_to_odometry(x, t, frames.world, frames.body, covariance=covariance))
        assert read(tf_wire.serialized(x, t), TFMessage) == usual(tf_message(x, t, frames))
        assert read(clock_wire.serialized(t), Clock) == usual(Clock(clock=cv.sec_to_time(t)))
    assert len(layouts) > 10
    assert obstacles_wire.fallbacks == odom_wire.fallbacks == tf_wire.fallbacks == clock_wire.fallbacks == 0


def test_patched_values_are_the_published_ones():
    """Two steps of one layout: the second carries its own stamp, positions and arrow, not the first's."""
    stream = wire.ObstacleWire()
    stream.serialized([ObstacleState(3, (1.0, 2.0), 0.5, (0.1, 0.2))], 0.2)
    got = read(stream.serialized([ObstacleState(3, (-4.0, 7.5), 0.75, (0.0, -0.3))], 12.4), MarkerArray)
    (back,) = cv.obstacles_from_markers(got)
    assert (back.id, back.center, back.radius) == (3, (-4.0, 7.5), 0.75)
    assert back.velocity == pytest.approx((0.0, -0.3), abs=1e-12)
    assert all(cv.time_to_sec(m.header.stamp) == pytest.approx(12.4, abs=1e-9) for m in got.markers)


def test_non_finite_state_is_refused_as_before():
    for builder, call in ((wire.OdometryWire(), lambda b, x: b.serialized(x, 1.0)),
                          (wire.TransformWire(), lambda b, x: b.serialized(x, 1.0))):
        with pytest.raises(cv.MessageRejected, match="non-finite"):
            call(builder, np.array([0.0, math.nan, 0.0, 0.0, 0.0, 0.0]))
    with pytest.raises(cv.MessageRejected, match="non-finite"):
        wire.ClockWire().serialized(math.inf)


def test_a_layout_that_cannot_be_patched_is_published_the_usual_way():
    """A message whose slot cannot be located (here: a count that does not match) is serialized by
    rclpy every time and counted, never sent with wrong bytes."""
    builder = wire.ClockWire()
    data = builder._serialized(
        0, {"sec": 5, "nanosec": 7}, {"sec": "I", "nanosec": "I"}, {"sec": 2, "nanosec": 1},
        lambda v: Clock(clock=cv.Time(sec=v["sec"], nanosec=v["nanosec"])),
        lambda: Clock(clock=cv.Time(sec=5, nanosec=7)))
    assert builder.fallbacks == 1
    assert read(data, Clock).clock == cv.Time(sec=5, nanosec=7)


def test_tracker_commands_and_the_planner_step_note_equal_the_usual_ones():
    from geometry_msgs.msg import WrenchStamped
    from std_msgs.msg import Float64MultiArray, Header

    rng = np.random.default_rng(3)
    wrench, thrust = wire.WrenchWire("falcon/base_link"), wire.ThrustWire()
    for k in range(40):
        tau, t = rng.normal(0.0, 300.0, 3), float(rng.uniform(0.0, 1e4))
        assert read(wrench.serialized(tau, t), WrenchStamped) == usual(
            cv.tau_to_wrench(tau, t, "falcon/base_link"))
        forces = rng.normal(0.0, 200.0, 4 + k % 3)  # the number of thrusters decides the layout
        assert read(thrust.serialized(forces), Float64MultiArray) == usual(cv.thrust_to_msg(forces))
        plan = None if k % 4 == 0 else cv.sec_to_time(float(rng.uniform(0.0, 1e4)))
        note = wire.planner_step_serialized(t, plan)
        assert read(note, Header) == usual(cv.planner_step_to_msg(t, plan))
        assert len(note) == len(serialize_message(cv.planner_step_to_msg(t, plan)))
    assert wrench.fallbacks == thrust.fallbacks == 0
    for bad in (lambda: wrench.serialized([0.0, math.inf, 0.0], 1.0),
                lambda: thrust.serialized([1.0, math.nan])):
        with pytest.raises(cv.MessageRejected, match="non-finite"):
            bad()


def _random_plan(rng, n: int) -> Plan:
    t0 = float(rng.choice([0.0, 1e-9, rng.uniform(0.0, 50.0), rng.uniform(1.9e9, 2.0e9),
                           -rng.uniform(0, 50)]))
    steps = rng.choice([np.full(n, 0.2), rng.uniform(1e-6, 0.7, n)])
    times = t0 + np.concatenate([[0.0], np.cumsum(steps[1:])])
    psi = rng.choice([rng.uniform(-3 * math.pi, 3 * math.pi, n),
                      rng.choice([math.pi, -math.pi, -0.0, 0.0], n)])
    xy = rng.normal(0.0, float(rng.choice([1.0, 300.0, 1e6])), (n, 2))
    return Plan(times, np.column_stack([xy, psi]))


def test_the_plan_path_equals_plan_to_path_over_random_plans():
    """Every length 1..60 (a layout each), frames, stamps near 0, large and negative, yaws beyond ±π: a
    subscriber gets the message plan_to_path builds, including after a layout's first (checked) fill."""
    rng = np.random.default_rng(18)
    builders = {frame: wire.PathWire(frame) for frame in ("map", "falcon/odom", "ünï/wörld")}
    lengths = set()
    for k in range(180):
        frame = str(rng.choice(list(builders)))
        plan = _random_plan(rng, 11 if k % 3 == 0 else int(rng.integers(1, 61)))  # 11: fig4's N_p + 1
        lengths.add(len(plan.times))
        got = read(builders[frame].serialized(plan), Path)
        assert got == usual(cv.plan_to_path(plan, frame))
        assert got.header.stamp == cv.path_stamp(plan) == got.poses[0].header.stamp
    station = cv.station_plan([3.0, -4.0, -math.pi], 12.4)
    assert read(builders["map"].serialized(station), Path) == usual(cv.plan_to_path(station, "map"))
    assert len(lengths) > 30
    assert all(b.fallbacks == 0 for b in builders.values())


def test_a_prepared_layout_gives_the_first_plan_its_own_values():
    """The planner builds its layouts at configure from a made-up plan: the first real plan of that
    length is then a patched template, and carries its own stamps and poses, not the made-up ones."""
    builder = wire.PathWire("map")
    builder.prepare(11)
    builder.prepare(1)
    plan = _random_plan(np.random.default_rng(5), 11)
    assert read(builder.serialized(plan), Path) == usual(cv.plan_to_path(plan, "map"))
    hold = cv.station_plan([1.0, 2.0, 0.5], 7.0)
    assert read(builder.serialized(hold), Path) == usual(cv.plan_to_path(hold, "map"))
    assert builder.fallbacks == 0 and set(builder._layouts) == {11, 1}


def test_a_non_finite_plan_is_refused_as_plan_to_path_refuses_it():
    builder = wire.PathWire()
    builder.serialized(Plan([0.0, 0.2], np.zeros((2, 3))))  # the layout exists: not the build refuses
    for where, bad in (((1, 0), math.nan), ((0, 2), math.inf), ((1, 1), -math.inf)):
        plan = Plan([0.0, 0.2], np.zeros((2, 3)))
        plan.poses[where] = bad  # a Plan refuses these when built; changed in place after, refused here
        with pytest.raises(cv.MessageRejected) as usual_err:
            cv.plan_to_path(plan)
        with pytest.raises(cv.MessageRejected) as wire_err:
            builder.serialized(plan)
        assert str(wire_err.value) == str(usual_err.value) and "non-finite plan" in str(usual_err.value)
    plan = Plan([0.0, 0.2], np.zeros((2, 3)))
    plan.times[1] = math.nan
    with pytest.raises(cv.MessageRejected, match="non-finite plan"):
        builder.serialized(plan)
    with pytest.raises(ValueError, match="finite"):  # the station path's plan, as plan_to_path's
        builder.serialized(cv.station_plan([math.nan, 0.0, 0.0], 1.0))
