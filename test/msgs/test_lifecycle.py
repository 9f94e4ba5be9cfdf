"""Managed nodes over DDS: a small ManagedNode process (test/peers/managed_peer.py) driven transition by
transition with LifecycleClient, as run_mission and a lifecycle manager would."""

from __future__ import annotations

import sys
import threading
from pathlib import Path

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions
from std_msgs.msg import Float64

from auv_msgs_py import topics
from auv_msgs_py.lifecycle import ACTIVE, FINALIZED, INACTIVE, UNCONFIGURED, LifecycleClient, LifecycleError

PEER = Path(__file__).resolve().parents[1] / "peers" / "managed_peer.py"
TIMEOUT_S = 30.0
#: How long "nothing arrives" is watched for: 10 periods of the peer's 20 Hz timer.
QUIET_S = 0.5


class Commands:
    """The values received on ``command``, with a wait for a condition on them."""

    def __init__(self):
        self.values: list[float] = []
        self._changed = threading.Condition()

    def __call__(self, msg):
        with self._changed:
            self.values.append(msg.data)
            self._changed.notify_all()

    def wait_for(self, predicate, timeout=TIMEOUT_S) -> bool:
        with self._changed:
            return self._changed.wait_for(lambda: predicate(self.values), timeout)


@pytest.fixture
def observer(ros_domain):
    """(client node, Commands) on the test's domain, spun by one executor thread."""
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=ros_domain, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("lifecycle_test", context=context)
    commands = Commands()
    node.create_subscription(Float64, "/command", commands, topics.INPUT_QOS)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    thread = threading.Thread(target=executor.spin, daemon=True)
    thread.start()
    yield node, commands
    executor.shutdown()
    thread.join(timeout=5.0)
    node.destroy_node()
    rclpy.try_shutdown(context=context)


@pytest.mark.ros
def test_every_transition_in_turn(launch, observer):
    node, commands = observer
    peer = launch([sys.executable, PEER, "--ros-args", "-p", "autostart:=false", "-p", "gain:=2.5"], "peer")
    client = LifecycleClient(node, "/managed_peer", timeout=TIMEOUT_S)
    assert client.state() == UNCONFIGURED
    assert client.configure() == INACTIVE
    assert client.activate() == ACTIVE
    assert commands.wait_for(lambda v: 2.5 in v), "no command while active"
    assert client.deactivate() == INACTIVE
    assert commands.wait_for(lambda v: v[-1] == 0.0), "no zero command on deactivate"
    settled = len(commands.values)
    assert not commands.wait_for(lambda v: len(v) > settled, timeout=QUIET_S), "published while inactive"
    assert client.cleanup() == UNCONFIGURED
    assert client.configure() == INACTIVE  # configurable again after a cleanup
    assert client.activate() == ACTIVE
    assert commands.wait_for(lambda v: len(v) > settled and v[-1] == 2.5), "not publishing again"
    assert client.shutdown() == FINALIZED
    assert commands.wait_for(lambda v: v[-1] == 0.0), "no zero command on shutdown from active"
    with pytest.raises(LifecycleError, match="/managed_peer: activate refused"):
        client.activate()
    assert peer.alive()
    client.close()


@pytest.mark.ros
def test_a_refused_configure_keeps_the_node_unconfigured(launch, observer):
    node, _ = observer
    launch([sys.executable, PEER, "--ros-args", "-p", "autostart:=false", "-p", "gain:=-1.0"], "peer")
    client = LifecycleClient(node, "/managed_peer", timeout=TIMEOUT_S)
    with pytest.raises(LifecycleError, match="configure refused or failed"):
        client.configure()
    assert client.state() == UNCONFIGURED
    with pytest.raises(ValueError, match="transition must be one of"):
        client.transition("start")


@pytest.mark.ros
def test_autostart_brings_the_node_up_alone_and_a_bad_value_stops_it(launch, observer):
    node, commands = observer
    launch([sys.executable, PEER], "peer")
    assert commands.wait_for(lambda v: 1.0 in v), "autostart: no command"
    assert LifecycleClient(node, "/managed_peer", timeout=TIMEOUT_S).state() == ACTIVE
    bad = launch([sys.executable, PEER, "--ros-args", "-r", "__node:=bad_peer", "-p", "gain:=0.0"], "bad")
    assert bad.wait(timeout=TIMEOUT_S) == 2
    assert "bad configuration: configure refused: gain must be > 0, got 0.0" in bad.output()
