"""The core library imports without rclpy or any ROS message package (floor 1 of the design)."""

import pkgutil
import subprocess
import sys

import auv_core

BLOCK_ROS = """
import importlib.abc, sys
class BlockRos(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        root = name.split('.')[0]
        if root in ('rclpy', 'rosidl_runtime_py', 'ament_index_python') or root.endswith('_msgs'):
            raise ImportError('ROS import from the core: ' + name)
        return None
sys.meta_path.insert(0, BlockRos())
import importlib
for name in sys.argv[1:]:
    importlib.import_module(name)
print('ok')
"""


def test_every_core_module_imports_with_ros_blocked():
    modules = [f"auv_core.{m.name}" for m in pkgutil.iter_modules(auv_core.__path__)]
    assert "auv_core.tracker" in modules and "auv_core.planner" in modules
    proc = subprocess.run([sys.executable, "-c", BLOCK_ROS, *modules], capture_output=True, text=True,
                          timeout=120, check=False)
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stderr
