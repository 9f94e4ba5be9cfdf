"""Helpers for tests that run real node processes over DDS.

``resolve_executable`` finds an executable exactly as ``ros2 run`` does; ``NodeProcess`` starts one
in its own process group, waits until its node is on the graph, stops it with SIGINT and keeps its
output for the failure report; ``GraphProbe`` is a small rclpy node that looks at the graph.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
#: package -> {executable: default node name}
NODE_PACKAGES = {
    "auv_sim": {"auv_sim_node": "auv_sim"},
    "auv_planner": {"empc_planner": "empc_planner"},
    "auv_tracker": {"lmpc_tracker": "lmpc_tracker"},
}


def resolve_executable(package: str, executable: str) -> Path:
    """Path of ``executable`` of ``package``, resolved as ``ros2 run`` resolves it."""
    from auv_msgs_py.node_runtime import resolve_executable as resolve

    return resolve(package, executable)


class NodeProcess:
    """One node executable in a subprocess, with its combined output kept in a temp file."""

    def __init__(self, argv: list[str], env: dict[str, str], label: str):
        self.argv = [str(a) for a in argv]
        self.label = label
        self._log = tempfile.NamedTemporaryFile(prefix=f"{label}-", suffix=".log", delete=False)
        self.proc = subprocess.Popen(
            self.argv,
            env=env,
            stdout=self._log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            start_new_session=True,  # a test's SIGINT never reaches pytest, and we can kill the group
        )

    @property
    def returncode(self):
        return self.proc.poll()

    def output(self) -> str:
        self._log.flush()
        return Path(self._log.name).read_text(errors="replace")

    def stop(self, sig: int = signal.SIGINT, timeout: float = 15.0) -> int:
        """Send ``sig``; if the process is still there after ``timeout`` s, kill its group."""
        if self.proc.poll() is None:
            try:
                self.proc.send_signal(sig)
                self.proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait(timeout=5)
        return self.proc.returncode

    def kill(self):
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait(timeout=5)


class GraphProbe:
    """An rclpy node on a private context and domain, for looking at the graph from a test."""

    def __init__(self, domain_id: int, name: str = "test_probe"):
        import rclpy

        self._rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node(name, context=self.context)
        from rclpy.executors import SingleThreadedExecutor

        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_for(self, seconds: float):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=min(0.05, max(0.0, end - time.monotonic())))

    def node_names(self) -> set[str]:
        return {name for name, _ns in self.node.get_node_names_and_namespaces()}

    def wait_for_node(self, name: str, timeout: float, process: NodeProcess | None = None) -> bool:
        """True once a node called ``name`` is on the graph; False on timeout or process exit."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if name in self.node_names():
                return True
            if process is not None and process.returncode is not None:
                return False
            self.spin_for(0.1)
        return False

    def listen(self, msg_type, topic: str, qos=10) -> list:
        """Keep every message on ``topic`` in the returned list (appended as they arrive)."""
        received: list = []
        self.node.create_subscription(msg_type, topic, received.append, qos)
        return received

    def publisher(self, msg_type, topic: str, qos=10):
        return self.node.create_publisher(msg_type, topic, qos)

    def wait_until(self, predicate, timeout: float, processes=()) -> bool:
        """Spin until ``predicate()`` is true; False on timeout or if one of ``processes`` exits."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if predicate():
                return True
            if any(p.returncode is not None for p in processes):
                return False
            self.spin_for(0.05)
        return predicate()

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        self._rclpy.shutdown(context=self.context)


def python_cmd(*args) -> list[str]:
    """argv running a Python file or module with the venv interpreter (never system python)."""
    return [sys.executable, *map(str, args)]
