"""auv_msgs_py.lockstep.StepResend: a lock-step step's messages published again, unchanged, while its
command is awaited."""

from __future__ import annotations

import pytest

from auv_msgs_py.lockstep import StepResend


class Publisher(list):
    def publish(self, msg):
        self.append(msg)


def test_the_step_goes_out_again_each_interval_unchanged_until_the_next_step():
    clock, odom = Publisher(), Publisher()
    resend = StepResend(2.0)
    resend.publish([(clock, b"clock0"), (odom, b"odom0")], now=100.0)
    assert (clock, odom) == ([b"clock0"], [b"odom0"])
    assert not resend.due(101.9) and odom == [b"odom0"]
    assert resend.due(102.0) and (clock, odom) == ([b"clock0"] * 2, [b"odom0"] * 2)
    assert not resend.due(103.0) and len(odom) == 2  # the next one 2 s after the first resend
    assert resend.due(104.1) and len(odom) == 3 and resend.sent == 2
    resend.publish([(clock, b"clock1"), (odom, b"odom1")], now=105.0)  # the command came: step 1
    assert not resend.due(106.0) and odom[-1] == b"odom1" and len(odom) == 4 and resend.sent == 0
    assert resend.due(107.0) and odom[-1] == b"odom1"
    assert (resend.steps, resend.count) == (2, 6)


def test_step_0_goes_out_again_sooner_then_at_the_usual_interval_and_later_steps_as_before():
    """step0_resend_after_s: the first step published is the one a reader that matched late misses."""
    odom = Publisher()
    resend = StepResend(2.0, 0.25)
    resend.publish([(odom, b"odom0")], now=10.0)
    assert not resend.due(10.2) and resend.due(10.25) and odom == [b"odom0"] * 2
    assert not resend.due(12.0) and resend.due(12.25) and len(odom) == 3  # then every 2 s
    resend.publish([(odom, b"odom1")], now=13.0)  # step 1: 2 s before its first resend
    assert not resend.due(14.0) and resend.due(15.0) and odom[-1] == b"odom1"
    never = StepResend(0.0, 0.25)  # resend_after_s 0 turns both off
    never.publish([(odom, b"odom0")], now=0.0)
    assert not never.due(1e9)
    with pytest.raises(ValueError, match="step0_resend_after_s"):
        StepResend(2.0, -1.0)


def test_zero_never_publishes_again_and_nothing_goes_out_before_a_step():
    odom = Publisher()
    assert not StepResend(1.0).due(1e9)
    never = StepResend(0.0)
    never.publish([(odom, b"odom0")], now=0.0)
    assert not never.due(1e9) and odom == [b"odom0"]


@pytest.mark.parametrize("bad", [-1.0, float("nan"), float("inf"), "2"])
def test_a_bad_interval_is_refused_naming_the_parameter(bad):
    with pytest.raises(ValueError, match="resend_after_s"):
        StepResend(bad)
