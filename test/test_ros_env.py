"""scripts/ros_env.sh gives every process the suite's Fast DDS profile (scripts/fastdds_profile.xml:
participants announce every 0.25 s, so a node that starts after the others is on the graph at once
instead of 2-3 s later, docs/PERFORMANCE.md "Start-up to step 0"), keeps a profile the user chose, and
Fast DDS reads it without a parser error (a bad profile is ignored with only an error line)."""

from __future__ import annotations

import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PROFILE = REPO / "scripts" / "fastdds_profile.xml"
NS = {"dds": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}
NODE = "import rclpy; rclpy.init(); rclpy.create_node('profile_probe'); import os; " \
       "print(os.environ['FASTRTPS_DEFAULT_PROFILES_FILE'])"


def _run(env: dict[str, str]) -> subprocess.CompletedProcess:
    python = REPO / ".venv" / "bin" / "python"
    return subprocess.run([str(REPO / "scripts" / "ros_env.sh"), str(python), "-c", NODE],
                          env=env, capture_output=True, text=True, timeout=120, check=False)


def test_the_profile_announces_every_quarter_second_and_is_read_without_error(ros_env, tmp_path):
    announce = ET.parse(PROFILE).getroot().find(
        "dds:profiles/dds:participant[@is_default_profile='true']/dds:rtps/dds:builtin/dds:discovery_config/"
        "dds:leaseAnnouncement", NS)
    assert announce is not None, "no leaseAnnouncement in the default participant profile"
    period = (int(announce.find("dds:sec", NS).text), int(announce.find("dds:nanosec", NS).text))
    assert period == (0, 250_000_000)
    env = {k: v for k, v in ros_env.items() if k != "FASTRTPS_DEFAULT_PROFILES_FILE"}
    proc = _run(env)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.strip() == str(PROFILE)
    assert "XMLPARSER" not in proc.stderr, proc.stderr[-2000:]
    mine = tmp_path / "mine.xml"
    mine.write_text(PROFILE.read_text())
    assert _run({**env, "FASTRTPS_DEFAULT_PROFILES_FILE": str(mine)}).stdout.strip() == str(mine)
