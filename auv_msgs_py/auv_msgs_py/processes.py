"""Node processes and the graph they join: the one place the mission and the tests start and watch nodes.

``NODES`` is the registry of the suite's node executables (package, executable, default node name);
``resolve_executable`` finds an executable as ``ros2 run`` does; ``NodeProcess`` runs one (or any other
command) in its own session and process group with its output in a log file, dies with its parent (Linux
parent-death signal, so even a SIGKILLed parent leaves no orphan), and stops with SIGINT, then SIGKILL
of the whole group; ``GraphProbe`` is a small rclpy node on its own Context and domain that spins, lists
the nodes on the graph, waits for a node or a condition and listens to topics; ``shm_clean`` removes the
shared memory killed DDS processes leave behind; ``children_of``, ``wait_gone`` and ``read_json`` watch
processes and the status files they write.
"""

from __future__ import annotations

import ctypes
import json
import math
import os
import select
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions
from rclpy.subscription import Subscription

__all__ = [
    "NODES",
    "GraphProbe",
    "NodeProcess",
    "NodeSpec",
    "Received",
    "children_of",
    "node_argv",
    "read_json",
    "resolve_executable",
    "shm_clean",
    "strict_json",
    "write_json_atomic",
    "wait_gone",
]


@dataclass(frozen=True)
class NodeSpec:
    """One node executable of the suite: what ``ros2 run package executable`` starts, and the name
    its node has on the graph unless remapped (``--ros-args -r __node:=...``)."""

    package: str
    executable: str
    node_name: str

    def path(self) -> Path:
        return resolve_executable(self.package, self.executable)


#: role -> node executable; the one table of them (test_ros2_run checks it against the install).
NODES: dict[str, NodeSpec] = {
    "sim": NodeSpec("auv_sim", "auv_sim_node", "auv_sim"),
    "planner": NodeSpec("auv_planner", "empc_planner", "empc_planner"),
    "tracker": NodeSpec("auv_tracker", "lmpc_tracker", "lmpc_tracker"),
    "fleet_sim": NodeSpec("auv_sim", "auv_fleet_sim_node", "auv_fleet_sim"),  # docs/FLEETS.md
}


def controller_sources(sim: str, planner: str, *, sonar: bool) -> dict[str, dict[str, str]]:
    """Which node each input of one vehicle's planner and tracker comes from, {role: {input: node}}
    (their ``source_nodes``; full node names): odometry, obstacles (``sonar``: the scans) and the clock
    from the simulator ``sim``, the plan and the step note from the vehicle's planner ``planner``."""
    return {"planner": {"odom": sim, "clock": sim, ("sonar" if sonar else "obstacles"): sim},
            "tracker": {"odom": sim, "clock": sim, "path": planner, "planner_step": planner}}


def resolve_executable(package: str, executable: str) -> Path:
    """The file ``ros2 run package executable`` starts: ament index -> package prefix ->
    ``<prefix>/lib/<package>/<executable>``, which must be an executable file."""
    from ament_index_python.packages import get_package_prefix

    path = Path(get_package_prefix(package)) / "lib" / package / executable
    if not path.is_file():
        raise FileNotFoundError(f"no executable {executable!r} in {path.parent} (run `make build`)")
    if not os.access(path, os.X_OK):
        raise PermissionError(f"{path} is not executable")
    return path


def node_argv(role: str, *params: str) -> list:
    """argv of the ``role`` node (a key of NODES) with ``-p name:=value`` for each of ``params``."""
    argv: list = [NODES[role].path(), "--ros-args"]
    for param in params:
        argv += ["-p", param]
    return argv


def shm_clean() -> None:
    """``fastdds shm clean``: remove the shared-memory segments killed DDS participants left behind
    (they slow down or confuse later participants; live ones are left alone). No-op without fastdds."""
    fastdds = shutil.which("fastdds")
    if fastdds:
        subprocess.run([fastdds, "shm", "clean"], capture_output=True, timeout=30, check=False)


_PR_SET_PDEATHSIG = 1  # <linux/prctl.h>
# Resolved once, before any fork: the child only calls an already-built foreign function.
_prctl = ctypes.CDLL(None, use_errno=True).prctl if sys.platform.startswith("linux") else None


def _die_with_parent(sig: int) -> Callable[[], None]:
    """A ``preexec_fn``: the child gets ``sig`` when the thread that started it dies (PR_SET_PDEATHSIG,
    kept across exec), however that thread's process ends, SIGKILL included. If the parent is gone
    already (it died between fork and here), the child signals itself at once."""
    parent = os.getpid()

    def preexec() -> None:
        if _prctl is None:
            return
        if _prctl(_PR_SET_PDEATHSIG, int(sig), 0, 0, 0) != 0:
            os._exit(126)
        if os.getppid() != parent:
            os.kill(os.getpid(), int(sig))

    return preexec


class NodeProcess:
    """A command started as ``ros2 run`` starts a node: own session and process group, stdin closed,
    stdout and stderr together in a log file (``log_path``, or a new temporary file).

    ``die_signal`` (default SIGKILL; None: off) is sent to it by the kernel when the thread that created
    this object dies, so a parent killed by SIGKILL leaves no orphan. Create it from a thread that lives
    as long as the child should (the main thread): Linux ties the parent-death signal to that thread.
    """

    def __init__(self, argv: Iterable, env: dict[str, str] | None = None, name: str = "node",
                 log_path: Path | None = None, die_signal: int | None = signal.SIGKILL):
        self.name = name
        self.argv = [str(a) for a in argv]
        if log_path is None:
            fd, tmp = tempfile.mkstemp(prefix=f"{name}-", suffix=".log")
            os.close(fd)
            log_path = Path(tmp)
        self.log_path = Path(log_path)
        with open(self.log_path, "wb") as log:  # the child keeps its own copy of the descriptor
            self.proc = subprocess.Popen(
                self.argv, env=env, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                start_new_session=True,  # a Ctrl-C meant for us never reaches it, and its group can be killed
                preexec_fn=_die_with_parent(die_signal) if die_signal is not None else None,
            )
        self.pid = self.proc.pid

    @property
    def returncode(self) -> int | None:
        """The exit status, None while it runs."""
        return self.proc.poll()

    def alive(self) -> bool:
        return self.proc.poll() is None

    def wait(self, timeout: float | None = None) -> int | None:
        """Wait until it exits; its exit status, or None if it still runs after ``timeout`` s."""
        try:
            return self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            return None

    def output(self) -> str:
        """Everything it has written so far."""
        return self.log_path.read_text(errors="replace")

    def tail(self, lines: int = 15) -> str:
        """Its last ``lines`` lines of output, indented for an error report."""
        text = self.output().strip().splitlines()
        return "\n".join(f"    {line}" for line in text[-lines:])

    def send_signal(self, sig: int) -> None:
        """``sig`` to its process group (nothing if it has exited)."""
        if self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, sig)
            except ProcessLookupError:
                pass

    def stop(self, sig: int = signal.SIGINT, timeout: float = 15.0) -> int:
        """Send ``sig`` (Ctrl-C by default) to its group; SIGKILL the group if it is still there after
        ``timeout`` s. Returns the exit status (negative: killed by that signal)."""
        if self.proc.poll() is None:
            self.send_signal(sig)
            if self.wait(timeout) is None:
                self.kill()
        return self.proc.returncode

    def kill(self) -> int:
        """SIGKILL its process group at once (a crash, as far as the others can tell)."""
        if self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            self.proc.wait(timeout=5)
        return self.proc.returncode


def children_of(pid: int) -> list[int]:
    """Pids of the live (not zombie) processes whose parent is ``pid``, from /proc."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:
            continue
        # "pid (comm) state ppid ...": comm may hold spaces and parentheses, so split after the last ')'.
        fields = stat[stat.rindex(")") + 2:].split()
        if fields[0] != "Z" and int(fields[1]) == pid:
            found.append(int(entry.name))
    return found


def pids_in_domain(domain_id: int) -> list[int]:
    """Live processes (not zombies, not this one) whose environment says ROS_DOMAIN_ID=domain_id: what
    a run on that domain left behind (Linux /proc)."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            env = (entry / "environ").read_bytes().split(b"\0")
            state = (entry / "stat").read_text().rsplit(")", 1)[1].split()[0]
        except (OSError, IndexError):
            continue
        if state != "Z" and f"ROS_DOMAIN_ID={domain_id}".encode() in env:
            found.append(int(entry.name))
    return found


def cpu_seconds(pid: int) -> float | None:
    """CPU time [s], user and system, of all threads, that ``pid`` has used so far (/proc/<pid>/stat);
    None once it is gone or without /proc. Unlike a profile it costs the process nothing."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")  # utime, stime [ticks]


def _alive(pid: int) -> bool:
    """True while ``pid`` exists and is not a zombie (a dead process its new parent has not reaped)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat[stat.rindex(")") + 2] != "Z"


def wait_gone(pids: Iterable[int], timeout: float) -> list[int]:
    """Wait until every process of ``pids`` has exited (event-driven: pidfd readiness, not polling where
    the kernel has pidfds); the pids still alive after ``timeout`` s (empty: all gone)."""
    pending = {pid for pid in pids if _alive(pid)}
    end = time.monotonic() + timeout
    fds: dict[int, int] = {}
    try:
        for pid in list(pending):
            try:
                fds[os.pidfd_open(pid)] = pid
            except (AttributeError, OSError):
                if not _alive(pid):
                    pending.discard(pid)
        poller = select.poll()
        for fd in fds:
            poller.register(fd, select.POLLIN)
        while pending and time.monotonic() < end:
            # Without a pidfd (old kernel) a pid is re-checked every 50 ms.
            wait_ms = 50 if len(fds) < len(pending) else max(1, int((end - time.monotonic()) * 1000))
            for fd, _ev in poller.poll(wait_ms):
                poller.unregister(fd)
                pending.discard(fds[fd])
            pending = {pid for pid in pending if _alive(pid)}
    finally:
        for fd in fds:
            os.close(fd)
    return sorted(pending)


def read_json(path: Path) -> dict | None:
    """A status file written atomically (temp + rename) by another process: its JSON object, or None
    while it does not exist (or is not an object)."""
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def write_json_atomic(path, data) -> None:
    """Write ``data`` as JSON to ``path`` so a reader (:func:`read_json`, in another process) never sees
    half a file: a temporary file beside it, then a rename. Raises OSError."""
    tmp = f"{path}.tmp"
    with open(tmp, "w") as f:
        f.write(json.dumps(data))
    os.replace(tmp, path)


class StatusFile:
    """A status file another process polls (:func:`read_json`), rewritten atomically
    (:func:`write_json_atomic`) at most every ``min_interval_s`` wall seconds.

    On a journaling file system the temp-and-rename costs 0.1–1 ms (more with ``discard``): written
    after every step of a lock-step run of ≈ 3 ms, it takes a core while the controllers compute that
    step. ``offer(record)`` writes at once when the interval has passed since the last write or when
    ``force`` (a record a reader must not miss), else keeps it; ``flush_due()`` (from a periodic timer)
    writes a kept one whose interval has passed, ``flush()`` any kept one. So the file is at most
    ``min_interval_s`` (plus the timer's period while no record comes) behind the last offer, and its
    content is always one whole offered record. ``min_interval_s`` 0: every record is written."""

    def __init__(self, path, min_interval_s: float, clock: Callable[[], float] = time.monotonic) -> None:
        if not (isinstance(min_interval_s, (int, float)) and 0.0 <= min_interval_s < math.inf):
            raise ValueError(f"min_interval_s must be a finite number >= 0, got {min_interval_s!r}")
        self.path, self.min_interval_s, self._clock = path, float(min_interval_s), clock
        self._kept: dict | None = None
        self._written_at = -math.inf
        self.writes = 0

    def offer(self, record: dict, force: bool = False) -> None:
        """The newest record (OSError from the write)."""
        self._kept = record
        if force or self._clock() - self._written_at >= self.min_interval_s:
            self.flush()

    def flush_due(self) -> None:
        if self._kept is not None and self._clock() - self._written_at >= self.min_interval_s:
            self.flush()

    def flush(self) -> None:
        record, self._kept = self._kept, None
        if record is None:
            return
        write_json_atomic(self.path, record)
        self._written_at = self._clock()
        self.writes += 1


def strict_json(data) -> str:
    """``data`` as standard JSON (indented, sorted keys, a final newline) with every non-finite float
    written as null: Python's NaN/Infinity tokens are not JSON, and jq or a browser refuse the whole
    file (a summary field nobody measured, e.g. the tracking RMSE of a vehicle that never moved)."""

    def clean(value):
        if isinstance(value, float) and not math.isfinite(value):
            return None
        if isinstance(value, dict):
            return {k: clean(v) for k, v in value.items()}
        if isinstance(value, (list, tuple)):
            return [clean(v) for v in value]
        return value

    return json.dumps(clean(data), indent=2, sort_keys=True, allow_nan=False) + "\n"


class Received(list):
    """The messages a GraphProbe subscription received, in arrival order; ``subscription`` is the
    rclpy Subscription (``received.subscription.get_publisher_count()``: publishers matched)."""

    subscription: Subscription | None = None


class GraphProbe:
    """An rclpy node on a private Context and ``domain_id``, for watching the graph and its topics.

    It installs no signal handlers: Ctrl-C stays with the program (or pytest) that made it.
    """

    def __init__(self, domain_id: int, name: str = "graph_probe"):
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id, signal_handler_options=SignalHandlerOptions.NO)
        try:
            self.node = rclpy.create_node(name, context=self.context)
        except Exception:
            rclpy.shutdown(context=self.context)
            raise
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def __enter__(self) -> GraphProbe:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def spin_for(self, seconds: float) -> None:
        """Run callbacks for ``seconds`` of wall time."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=min(0.05, max(0.0, end - time.monotonic())))

    def node_names(self) -> set[str]:
        """Names of the nodes on the graph (this one included)."""
        return {name for name, _ns in self.node.get_node_names_and_namespaces()}

    def wait_until(self, predicate: Callable[[], object], timeout: float,
                   processes: Iterable[NodeProcess] = ()) -> bool:
        """Spin until ``predicate()`` is true; False on timeout or as soon as one of ``processes`` exits."""
        processes = list(processes)
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if predicate():
                return True
            if any(p.returncode is not None for p in processes):
                return bool(predicate())
            self.spin_for(0.05)
        return bool(predicate())

    def wait_for_node(self, name: str, timeout: float, process: NodeProcess | None = None) -> bool:
        """True once a node called ``name`` is on the graph; False on timeout or if ``process`` exits."""
        return self.wait_until(lambda: name in self.node_names(), timeout,
                               [process] if process is not None else [])

    def wait_for_nodes(self, names: Iterable[str], timeout: float,
                       processes: Iterable[NodeProcess] = (),
                       stop: Callable[[], object] = lambda: False) -> set[str]:
        """Spin until every node of ``names`` is on the graph, one of ``processes`` exits, ``stop()`` is
        true or ``timeout`` s pass; the names still missing (empty: all there)."""
        names = set(names)
        self.wait_until(lambda: stop() or names <= self.node_names(), timeout, processes)
        return names - self.node_names()

    def listen(self, msg_type, topic: str, qos=10) -> Received:
        """Keep every message on ``topic`` in the returned list (appended as they arrive while spinning)."""
        received = Received()
        received.subscription = self.node.create_subscription(msg_type, topic, received.append, qos)
        return received

    def publisher(self, msg_type, topic: str, qos=10):
        return self.node.create_publisher(msg_type, topic, qos)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
