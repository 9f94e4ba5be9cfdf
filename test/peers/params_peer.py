"""Test peer: a node that declares its parameters like the suite's nodes do (``declare_dataclass``),
then calls ``refuse_undeclared`` at the end of its constructor, and runs through ``run_node`` (the
nodes' start-up and exit codes). Once built it logs ``params peer up`` and shuts itself down (exit 0).

    python params_peer.py --ros-args [-p name:=value] [--params-file FILE]
"""

import sys

import rclpy
from rclpy.node import Node

from auv_core.simulator import SimParams
from auv_msgs_py.conversions import InputLimits
from auv_msgs_py.node_runtime import run_node
from auv_msgs_py.params import declare_dataclass, refuse_undeclared


class ParamsPeer(Node):
    def __init__(self):
        super().__init__("params_peer")
        self.sim = declare_dataclass(self, SimParams)
        self.limits = declare_dataclass(self, InputLimits, prefix="input_limits.")
        refuse_undeclared(self)
        self.get_logger().info(f"params peer up: substeps {self.sim.substeps}, "
                               f"work area {list(self.limits.work_area)}")
        self.create_timer(0.05, rclpy.try_shutdown)


if __name__ == "__main__":
    sys.exit(run_node(ParamsPeer))
