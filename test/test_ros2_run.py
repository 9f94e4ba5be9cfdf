"""Every node executable resolves as `ros2 run` resolves it, starts, joins the graph and stops on SIGINT."""

import os
import signal

import pytest

from ros_harness import NODE_PACKAGES, resolve_executable

EXECUTABLES = [(pkg, exe) for pkg, exes in NODE_PACKAGES.items() for exe in exes]
NODE_NAME = {exe: name for exes in NODE_PACKAGES.values() for exe, name in exes.items()}


@pytest.mark.parametrize(("package", "executable"), EXECUTABLES)
def test_executable_resolves_like_ros2_run(package, executable):
    path = resolve_executable(package, executable)
    assert path.parent.name == package and path.parent.parent.name == "lib"
    assert os.access(path, os.X_OK)
    assert path.read_text().startswith("#!"), "console script without a shebang"


@pytest.mark.ros
@pytest.mark.parametrize(("package", "executable"), EXECUTABLES)
def test_executable_joins_graph_and_stops_on_sigint(package, executable, launch, graph_probe):
    proc = launch([resolve_executable(package, executable)], executable)
    assert graph_probe.wait_for_node(NODE_NAME[executable], timeout=30, process=proc), (
        f"{executable} (node {NODE_NAME[executable]}) never appeared on the ROS graph"
    )
    assert proc.stop(signal.SIGINT) == 0
