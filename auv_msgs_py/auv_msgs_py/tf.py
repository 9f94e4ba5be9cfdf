"""/tf: the vehicle's world_frame -> body_frame transform as tf2_msgs/TFMessage.

tf2_msgs comes from the ROS install when there is one, else from this workspace's interface package
(interfaces/tf2_msgs, built by ``make build``); it is imported here only, so the rest of the adapter
floor works without it.
"""

from __future__ import annotations

from .conversions import state_to_transform
from .frames import DEFAULT_FRAMES, Frames
from .topics import TF, TF_QOS


def tf_message(x, t: float, frames: Frames = DEFAULT_FRAMES):
    """tf2_msgs/TFMessage holding the one transform ``frames.world`` -> ``frames.body`` of the state ``x``
    at time ``t`` [s] (conversions.state_to_transform)."""
    from tf2_msgs.msg import TFMessage

    return TFMessage(transforms=[state_to_transform(x, t, frames.world, frames.body)])


def tf_publisher(node):
    """The node's /tf publisher (topic and QoS as tf2's TransformBroadcaster)."""
    from tf2_msgs.msg import TFMessage

    return node.create_publisher(TFMessage, TF, TF_QOS)
