"""thrust_cmd: per-thruster forces as a labelled std_msgs/Float64MultiArray, and its validated reader."""

import numpy as np
import pytest
from std_msgs.msg import MultiArrayDimension

from auv_core.allocation import ThrustAllocator
from auv_msgs_py import conversions as cv
from auv_msgs_py.topics import SINGLE_SOURCE_TOPICS, THRUST_CMD


def test_allocated_forces_round_trip_and_deliver_the_wrench():
    allocator = ThrustAllocator()
    tau = np.array([400.0, -150.0, 60.0])
    msg = cv.thrust_to_msg(allocator.allocate(tau).forces)
    assert [(d.label, d.size, d.stride) for d in msg.layout.dim] == [(cv.THRUST_LABEL, 4, 4)]
    forces = cv.thrust_from_msg(msg, 4)
    np.testing.assert_allclose(allocator.matrix @ forces, tau, atol=1e-3)
    assert THRUST_CMD == "thrust_cmd" and THRUST_CMD in SINGLE_SOURCE_TOPICS


def test_non_finite_forces_are_never_published():
    with pytest.raises(cv.MessageRejected, match="non-finite thrust"):
        cv.thrust_to_msg([1.0, float("nan"), 0.0, 0.0])


@pytest.mark.parametrize(("mutate", "field"), [
    (lambda m: setattr(m.layout.dim[0], "label", "rpm"), r"layout.dim\[0\].label = 'rpm'"),
    (lambda m: m.layout.dim.append(MultiArrayDimension(label="x", size=1, stride=1)), "layout.dim"),
    (lambda m: setattr(m.layout.dim[0], "size", 3), r"layout.dim\[0\].size"),
    (lambda m: setattr(m.layout, "data_offset", 1), "layout.data_offset"),
    (lambda m: setattr(m, "data", [0.0, 0.0, 0.0]), "data = 3"),
    (lambda m: setattr(m, "data", [0.0, float("inf"), 0.0, 0.0]), r"data\[1\]"),
    (lambda m: setattr(m, "data", [0.0, 0.0, 2e4, 0.0]), r"data\[2\] = 20000.0: beyond ±10000 N"),
])
def test_reader_rejects_another_layout_or_bad_forces_naming_the_field(mutate, field):
    msg = cv.thrust_to_msg([10.0, -20.0, 30.0, 0.0])
    mutate(msg)
    with pytest.raises(cv.MessageRejected, match=field):
        cv.thrust_from_msg(msg, 4)


def test_reader_limit_is_the_configurable_force_limit():
    msg = cv.thrust_to_msg([600.0, 0.0, 0.0, 0.0])
    with pytest.raises(cv.MessageRejected, match=r"input_limits.max_force"):
        cv.thrust_from_msg(msg, 4, limits=cv.InputLimits(max_force=500.0))
    assert cv.thrust_from_msg(msg, 4)[0] == 600.0
