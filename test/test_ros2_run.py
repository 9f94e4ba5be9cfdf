"""Every node executable resolves as `ros2 run` resolves it, starts, joins the graph and stops on SIGINT."""

import os
import signal

import pytest

from auv_msgs_py.processes import NODES, resolve_executable


@pytest.mark.parametrize("role", sorted(NODES))
def test_executable_resolves_like_ros2_run(role):
    spec = NODES[role]
    path = resolve_executable(spec.package, spec.executable)
    assert path == spec.path()
    assert path.parent.name == spec.package and path.parent.parent.name == "lib"
    assert os.access(path, os.X_OK)
    assert path.read_text().startswith("#!"), "console script without a shebang"


@pytest.mark.ros
@pytest.mark.parametrize("role", sorted(NODES))
def test_executable_joins_graph_and_stops_on_sigint(role, launch, graph_probe):
    spec = NODES[role]
    proc = launch([spec.path()], spec.executable)
    assert graph_probe.wait_for_node(spec.node_name, timeout=30, process=proc), (
        f"{spec.executable} (node {spec.node_name}) never appeared on the ROS graph"
    )
    assert proc.stop(signal.SIGINT) == 0
