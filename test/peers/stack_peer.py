"""Test peer: the phase-1 pieces of issue 12 composed the way a node of the suite will use them — a
managed node (lifecycle) with configured frames, live parameters, the constrained allocation on
``thrust_cmd`` and ``node: task`` diagnostics. It reads ``cmd_wrench`` (checked against its body frame),
allocates it to the thrusters and publishes the forces; on deactivate it publishes zero thrust.

    python stack_peer.py --ros-args [-r __ns:=/falcon] [-p frames_follow_namespace:=true] ...
"""

import sys

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from std_msgs.msg import Float64MultiArray

from auv_core.allocation import AllocationParams, ThrustAllocator
from auv_core.models import FalconParams
from auv_msgs_py import conversions as cv
from auv_msgs_py import diagnostics, topics
from auv_msgs_py.frames import declare_frames
from auv_msgs_py.lifecycle import ManagedNode
from auv_msgs_py.live_params import LiveParameters
from auv_msgs_py.node_runtime import run_node
from auv_msgs_py.params import declare_dataclass, refuse_undeclared

READ_ONLY = ("falcon.*", "allocation.priority", "diagnostics.*")
TASK = "allocation"


class StackPeer(ManagedNode):
    def __init__(self):
        super().__init__("stack_peer")
        self.frames = declare_frames(self)
        self.live = LiveParameters(self)
        self.falcon = self.live.declare("falcon", FalconParams, prefix="falcon.", read_only=READ_ONLY)
        self.allocation = self.live.declare("allocation", AllocationParams, prefix="allocation.",
                                            read_only=READ_ONLY)
        cfg = declare_dataclass(self, diagnostics.DiagnosticsParams, prefix="diagnostics.",
                                read_only=READ_ONLY)
        self.hardware = diagnostics.hardware_id(self, cfg.hardware_id)
        self.rate = diagnostics.DiagnosticsRate(cfg.period)
        refuse_undeclared(self)
        self.allocator = None
        self.start()

    def configure_node(self):
        self.allocator = ThrustAllocator(self.falcon, self.allocation)
        self.thrust_pub = self.create_lifecycle_publisher(Float64MultiArray, topics.THRUST_CMD,
                                                          topics.CONTROL_QOS)
        self.diag_pub = self.create_lifecycle_publisher(DiagnosticArray, topics.DIAGNOSTICS,
                                                        topics.DIAGNOSTICS_QOS)
        self.wrench_sub = self.create_subscription(WrenchStamped, topics.WRENCH, self._on_wrench,
                                                   topics.INPUT_QOS)

    def _on_wrench(self, msg):
        if self.allocator is None:
            return
        for key, new in self.live.take().items():  # live changes, swapped whole at this step
            if key == "allocation":
                self.allocation = new
                self.allocator = ThrustAllocator(self.falcon, new)
        t = cv.time_to_sec(msg.header.stamp)
        try:
            tau = cv.tau_from_wrench(msg, self.frames.body)
        except cv.MessageRejected as err:
            self._report(t, diagnostics.WARN, f"rejected: {err}", {})
            return
        result = self.allocator.allocate(tau)
        self.thrust_pub.publish(cv.thrust_to_msg(result.forces))
        self._report(t, diagnostics.OK, result.status, {"status": result.status,
                                                        "fallbacks": self.allocator.fallbacks})

    def _report(self, t, level, message, values):
        if self.rate.due(t, level):
            self.diag_pub.publish(diagnostics.diagnostic_array(self, level, message, values, task=TASK,
                                                               hardware=self.hardware))

    def deactivate_node(self):
        self.thrust_pub.publish(cv.thrust_to_msg([0.0] * self.allocator.n_thrusters))

    def cleanup_node(self):
        self.destroy_subscription(self.wrench_sub)
        self.destroy_lifecycle_publisher(self.thrust_pub)
        self.destroy_lifecycle_publisher(self.diag_pub)
        self.allocator = None


if __name__ == "__main__":
    sys.exit(run_node(StackPeer))
