"""Frames as settings (auv_msgs_py.frames): defaults as before, a prefix that follows the namespace,
read-only parameters, and conversions refusing another frame with a reason naming both."""

from __future__ import annotations

import numpy as np
import pytest
import rclpy
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions

from auv_msgs_py import conversions as cv
from auv_msgs_py.frames import DEFAULT_FRAMES, FRAME_PARAMETERS, FrameParams, Frames, declare_frames
from auv_msgs_py.params import ParameterError


@pytest.fixture
def context():
    from domain_coordinator import domain_id

    with domain_id() as did:
        ctx = rclpy.Context()
        rclpy.init(context=ctx, domain_id=did, signal_handler_options=SignalHandlerOptions.NO)
        yield ctx
        rclpy.try_shutdown(context=ctx)


def test_defaults_are_todays_frames():
    assert FrameParams().resolve("/") == DEFAULT_FRAMES == Frames("map", "base_link")
    assert FrameParams().resolve("/falcon") == DEFAULT_FRAMES  # the namespace only when asked


@pytest.mark.parametrize(("params", "namespace", "world", "body"), [
    (FrameParams(world_frame="odom", frames_follow_namespace=True), "/falcon", "falcon/odom",
     "falcon/base_link"),
    (FrameParams(frame_prefix="falcon/"), "/", "falcon/map", "falcon/base_link"),
    (FrameParams(frame_prefix="falcon"), "/", "falcon/map", "falcon/base_link"),
    (FrameParams(frames_follow_namespace=True, world_frame_shared=True), "/fleet/falcon", "map",
     "fleet/falcon/base_link"),
    (FrameParams(frames_follow_namespace=True, frame_prefix="sim"), "/a", "a/sim/map", "a/sim/base_link"),
])
def test_prefix_and_namespace(params, namespace, world, body):
    assert params.resolve(namespace) == Frames(world, body)


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"world_frame": ""}, "world_frame"), ({"body_frame": "/base_link"}, "body_frame"),
    ({"world_frame": "my map"}, "world_frame"), ({"frame_prefix": "a b/"}, "frame_prefix"),
    ({"frames_follow_namespace": "yes"}, "frames_follow_namespace"),
])
def test_bad_frame_settings_are_refused_naming_the_field(kwargs, field):
    with pytest.raises(ValueError, match=f"FrameParams.{field}"):
        FrameParams(**kwargs)
    with pytest.raises(ValueError, match="both 'odom'"):
        FrameParams(world_frame="odom", body_frame="odom").resolve()


def test_declared_read_only_on_a_node_in_a_namespace(context):
    node = rclpy.create_node("frames_test", namespace="/falcon", context=context, parameter_overrides=[
        Parameter("world_frame", value="odom"), Parameter("frames_follow_namespace", value=True)])
    try:
        frames = declare_frames(node)
        assert frames == Frames("falcon/odom", "falcon/base_link")
        for name in FRAME_PARAMETERS:
            assert node.describe_parameter(name).read_only, name
        result = node.set_parameters([Parameter("world_frame", value="map")])[0]
        assert not result.successful and "read-only" in result.reason
    finally:
        node.destroy_node()


def test_a_bad_frame_parameter_stops_the_node_naming_it(context):
    node = rclpy.create_node("frames_bad", context=context,
                             parameter_overrides=[Parameter("body_frame", value="base link")])
    try:
        with pytest.raises(ParameterError, match="FrameParams.body_frame"):
            declare_frames(node)
    finally:
        node.destroy_node()


def test_conversions_use_the_configured_frames_and_name_both_on_a_mismatch():
    frames = Frames("falcon/odom", "falcon/base_link")
    x = np.array([1.0, 2.0, 0.5, 0.3, 0.0, 0.1])
    msg = cv.state_to_odometry(x, 1.0, frames.world, frames.body)
    np.testing.assert_allclose(cv.state_from_odometry(msg, frames.world, body_frame=frames.body), x)
    with pytest.raises(cv.MessageRejected) as err:
        cv.state_from_odometry(msg, "map")
    text = str(err.value)
    assert "expected frame 'map' (the configured world_frame)" in text and "'falcon/odom'" in text
    with pytest.raises(cv.MessageRejected, match=r"child_frame_id.*configured body_frame"):
        cv.state_from_odometry(msg, frames.world, body_frame="base_link")
    wrench = cv.tau_to_wrench([1.0, 2.0, 3.0], 1.0, frames.body)
    with pytest.raises(cv.MessageRejected, match=r"expected frame 'base_link' \(the configured body_frame\)"):
        cv.tau_from_wrench(wrench)
    np.testing.assert_allclose(cv.tau_from_wrench(wrench, frames.body), [1.0, 2.0, 3.0])
