"""Test peer: a small managed node (auv_msgs_py.lifecycle.ManagedNode) run as the suite's nodes are
(``run_node``). Configured, it has a lifecycle publisher on ``command`` (std_msgs/Float64) and a 20 Hz
timer; active, it publishes ``gain``; on deactivate it publishes 0.0 once (a zero-thrust command) before
its publisher is deactivated. ``gain`` must be > 0 (checked at configure: a refusal).

    python managed_peer.py --ros-args [-p autostart:=false] [-p gain:=2.0]
"""

import sys

from std_msgs.msg import Float64

from auv_msgs_py import topics
from auv_msgs_py.lifecycle import ManagedNode
from auv_msgs_py.node_runtime import run_node


class ManagedPeer(ManagedNode):
    def __init__(self):
        super().__init__("managed_peer")
        self.declare_parameter("gain", 1.0)
        self.publisher = None
        self.timer = None
        self.start()

    def configure_node(self):
        gain = self.get_parameter("gain").value
        if not gain > 0:
            raise ValueError(f"gain must be > 0, got {gain!r}")
        self.gain = float(gain)
        self.publisher = self.create_lifecycle_publisher(Float64, "command", topics.CONTROL_QOS)
        self.timer = self.create_timer(0.05, self._tick)

    def _tick(self):
        self.publisher.publish(Float64(data=self.gain))  # dropped by rclpy unless active

    def deactivate_node(self):
        self.publisher.publish(Float64(data=0.0))

    def cleanup_node(self):
        self.destroy_timer(self.timer)
        self.destroy_lifecycle_publisher(self.publisher)
        self.publisher = self.timer = None


if __name__ == "__main__":
    sys.exit(run_node(ManagedPeer))
