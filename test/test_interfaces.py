"""interfaces/tf2_msgs: built by make only when no tf2_msgs is installed, and a package colcon builds as
ament_cmake (its manifest names what its CMakeLists finds)."""

from __future__ import annotations

import os
import re
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "interfaces" / "tf2_msgs"
SHOW = 'show:;@echo "skip=[$(COLCON_SKIP)] cmake=$(CMAKE_PACKAGES)"'


def _make_vars(prefix_path: str) -> str:
    env = {**os.environ, "AMENT_PREFIX_PATH": prefix_path}
    return subprocess.run(["make", "--no-print-directory", "-C", str(ROOT), "--eval", SHOW, "show"], env=env,
                          capture_output=True, text=True, check=True).stdout.strip()


@pytest.mark.parametrize(("prefixes", "expected"), [
    ([], "skip=[] cmake=1"),
    (["fake_ros"], "skip=[--packages-skip tf2_msgs] cmake=0"),
    (["other", "fake_ros"], "skip=[--packages-skip tf2_msgs] cmake=0"),
])
def test_built_only_when_no_tf2_msgs_is_installed(tmp_path, prefixes, expected):
    for name in prefixes:
        share = tmp_path / name / "share"
        share.mkdir(parents=True)
        if name == "fake_ros":
            (share / "tf2_msgs").mkdir()
            (share / "tf2_msgs" / "package.xml").write_text("<package/>")
    # this workspace's own install/ never counts as "installed"
    own = str(ROOT / "install" / "tf2_msgs")
    assert _make_vars(":".join([own, *(str(tmp_path / p) for p in prefixes)])) == expected


def test_manifest_declares_what_the_cmakelists_finds():
    root = ET.parse(PACKAGE / "package.xml").getroot()
    assert root.findtext("name") == "tf2_msgs"
    assert root.find("export/build_type").text == "ament_cmake"
    declared = {e.text for e in root if e.tag.endswith("depend")}
    cmake = (PACKAGE / "CMakeLists.txt").read_text()
    found = set(re.findall(r"find_package\((\w+) REQUIRED", cmake)) - {"Python3"}
    assert found <= declared, found - declared
    assert "rosidl_interface_packages" in {e.text for e in root.iter("member_of_group")}
    assert (PACKAGE / "msg" / "TFMessage.msg").read_text().split() == [
        "geometry_msgs/TransformStamped[]", "transforms"]
