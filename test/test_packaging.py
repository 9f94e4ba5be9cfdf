"""Every package.xml declares what its package imports, by rosdep key, and nothing it does not.

rosdep installs from package.xml alone: a module imported but not declared is missing on a real
install (casadi was), a key declared but never imported is a dependency nobody can remove safely.
The keys without an entry in rosdistro are resolved by the repository's own rosdep source
(docs/rosdep.yaml), which this test also checks.
"""

from __future__ import annotations

import ast
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import yaml

REPO = Path(__file__).resolve().parents[1]
#: package directory -> its Python package (the code rosdep must satisfy; tests are not shipped)
PACKAGES = {"src": "auv_core", "auv_msgs_py": "auv_msgs_py", "auv_sim": "auv_sim",
            "auv_planner": "auv_planner", "auv_tracker": "auv_tracker"}
#: third-party import name -> rosdep key (ROS packages are imported under their own name)
PYTHON_KEYS = {"numpy": "python3-numpy", "yaml": "python3-yaml", "scipy": "python3-scipy",
               "casadi": "python3-casadi", "rosbags": "python3-rosbags"}
ROS_PACKAGES = {"rclpy", "ament_index_python", "builtin_interfaces", "std_msgs", "geometry_msgs",
                "nav_msgs", "sensor_msgs", "visualization_msgs", "diagnostic_msgs", "rosgraph_msgs",
                "rcl_interfaces", "tf2_msgs", "lifecycle_msgs"}


def imported_keys(package_dir: Path, name: str) -> dict[str, str]:
    """rosdep key -> one file that needs it, for every non-stdlib top-level import of the package."""
    keys: dict[str, str] = {}
    for path in sorted((package_dir / name).rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                modules = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                modules = [node.module]
            else:
                continue
            for module in modules:
                top = module.split(".")[0]
                if top in sys.stdlib_module_names or top == name or top == "__future__":
                    continue
                key = PYTHON_KEYS.get(top, top)
                assert key in PYTHON_KEYS.values() or key in ROS_PACKAGES or key in PACKAGES.values(), (
                    f"{path.relative_to(REPO)} imports {top!r}: add its rosdep key to this test's map")
                keys.setdefault(key, str(path.relative_to(REPO)))
    return keys


def declared(package_dir: Path) -> set[str]:
    root = ET.parse(package_dir / "package.xml").getroot()
    return {e.text.strip() for tag in ("exec_depend", "depend") for e in root.iter(tag) if e.text}


@pytest.mark.parametrize("package_dir", sorted(PACKAGES))
def test_package_xml_declares_exactly_what_the_package_imports(package_dir):
    directory = REPO / package_dir
    needed = imported_keys(directory, PACKAGES[package_dir])
    have = declared(directory)
    missing = {key: where for key, where in needed.items() if key not in have}
    unused = have - set(needed)
    assert not missing, f"{package_dir}/package.xml lacks exec_depend for {missing} (key: a file using it)"
    assert not unused, f"{package_dir}/package.xml declares {sorted(unused)}, which the package never imports"


def test_keys_missing_from_rosdistro_have_a_rosdep_source_entry():
    source = yaml.safe_load((REPO / "docs" / "rosdep.yaml").read_text())
    for key in ("python3-casadi", "python3-rosbags"):
        pip = source[key]["ubuntu"]["pip"]["packages"]
        pinned = (REPO / "requirements" / "requirements.txt").read_text()
        assert all(f"{p}==" in pinned for p in pip), f"{key}: {pip} not pinned in requirements.txt"
