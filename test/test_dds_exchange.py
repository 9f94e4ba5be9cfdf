"""Two processes exchange a nav_msgs/Path and a geometry_msgs/WrenchStamped over real DDS."""

import json
import sys
from pathlib import Path

import pytest

PEERS = Path(__file__).parent / "peers"


@pytest.mark.ros
def test_path_and_wrench_cross_process_boundary(launch):
    talker = launch([sys.executable, PEERS / "path_wrench_talker.py"], "talker")
    listener = launch([sys.executable, PEERS / "path_wrench_listener.py"], "listener")
    # The listener exits once it has received both messages.
    assert listener.wait(timeout=30) == 0, "listener did not receive both messages within 30 s"
    received = json.loads(listener.output().strip().splitlines()[-1])
    assert received["path"] == [[0.0, 0.0, 0], [0.5, -0.25, 1], [1.0, -0.5, 2]]
    assert received["wrench"] == [12.5, -3.0, 0.75, "base_link"]
    assert talker.returncode is None, "talker died during the exchange"
