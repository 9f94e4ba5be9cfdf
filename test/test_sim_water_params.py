"""The simulator node's real-water parameters (issue 11): a bad value stops the node at start-up with
one line naming the parameter (exit 2), like every other setting (test_bad_config.py)."""

from __future__ import annotations

import pytest

from auv_msgs_py.processes import node_argv as argv

pytestmark = pytest.mark.ros

FATAL = "[fatal] bad configuration: "


@pytest.mark.parametrize(("param", "needle"), [
    ("current.velocity:=[1e300, 0.0]", "CurrentParams.velocity[0]"),
    ("current.time_constant:=-1.0", "CurrentParams.time_constant"),
    ("sensing.dropout_probability:=2.0", "SensingParams.dropout_probability"),
    ("sensing.pose_sigma:=[0.1, -0.1, 0.0]", "SensingParams.pose_sigma[1]"),
    ("thruster_time_constant:=-0.1", "SimParams.thruster_time_constant"),
])
def test_a_bad_water_setting_exits_2_naming_it(param, needle, launch):
    proc = launch(argv("sim", param), "sim")
    status = proc.wait(timeout=60)
    output = proc.output()
    assert status == 2, output
    lines = [line for line in output.splitlines() if line.startswith(FATAL)]
    assert len(lines) == 1 and needle in lines[0], output
    assert "Traceback" not in output
