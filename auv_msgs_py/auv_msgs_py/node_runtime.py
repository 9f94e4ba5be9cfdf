"""Process plumbing shared by every node executable: init, spin, clean shutdown, exit status.

Exit status: 0 after Ctrl-C / SIGTERM, 2 when start-up validation fails (a bad parameter or scene
file: one line naming the field and value, before anything moves), 3 when the node gives up at run
time (``FatalNodeError``, e.g. the lock-step simulator's command timeout).
"""

from __future__ import annotations

import re
import sys

import rclpy
from rclpy.exceptions import NameValidationException, ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

EXIT_OK, EXIT_BAD_CONFIG, EXIT_FATAL = 0, 2, 3


class FatalNodeError(RuntimeError):
    """Raised from a callback when the node cannot go on; ends the process with EXIT_FATAL."""


def run_node(make_node, args=None) -> int:
    """Create the node with ``make_node()`` and spin it until shutdown; return the exit status.

    Every start-up refusal is exit 2 with one line ``[fatal] bad configuration: ...`` naming the file or
    parameter, never a traceback: a ``--params-file`` that ``params.check_params_file`` refuses (read
    before rclpy.init: not UTF-8 or YAML, a duplicate key, not a mapping of node sections, ...), ROS
    arguments rcl cannot parse (its RCLError from rclpy.init), and, from the node's constructor, a bad
    value or an undeclared name (``ValueError``, e.g. ``params.ParameterError`` from
    ``refuse_undeclared``), rclpy's ``ParameterException`` or an invalid node, namespace or topic name."""
    refused = _init_ros(args)
    if refused is not None:
        return refused
    node = None
    status = EXIT_OK
    try:
        try:
            node = make_node()
        except (ValueError, ParameterException, NameValidationException) as err:
            return _bad_config(err)
        except Exception:
            if not rclpy.ok():
                return EXIT_OK  # stopped (SIGINT/SIGTERM) while still building its solvers
            raise
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        _spin_guarded(executor, node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except FatalNodeError as err:
        print(f"[fatal] {err}", file=sys.stderr, flush=True)
        status = EXIT_FATAL
    finally:
        if node is not None:
            close = getattr(node, "close", None)
            if close is not None:
                close()
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return status


def _bad_config(err: object) -> int:
    print(f"[fatal] bad configuration: {err}", file=sys.stderr, flush=True)
    return EXIT_BAD_CONFIG


def _init_ros(args) -> int | None:
    """Check the params files, then rclpy.init; EXIT_BAD_CONFIG (said in one line) if either refuses."""
    from rclpy.impl.implementation_singleton import rclpy_implementation

    from .params import ParameterError, check_params_file, ros_arguments

    try:
        for path in ros_arguments(sys.argv if args is None else args)[0]:
            check_params_file(path)
        rclpy.init(args=args)
    except ParameterError as err:
        return _bad_config(err)
    except rclpy_implementation.RCLError as err:
        # rcl's message ends in source locations ("..., at /project/src/rcl/arguments.c:415"): drop them.
        return _bad_config(re.sub(r",? at \S+\.c:\d+", "", str(err)).strip())
    return None


def _spin_guarded(executor, node):
    """Spin until shutdown; a message rclpy itself cannot take (a RuntimeError inside
    ``take_message``) is logged, counted and skipped instead of ending the process."""
    failures = 0
    while rclpy.ok():
        try:
            executor.spin_once(timeout_sec=0.1)
        except (FatalNodeError, KeyboardInterrupt, ExternalShutdownException):
            raise
        except RuntimeError as err:
            failures += 1
            node.get_logger().error(f"dropped an incoming message rclpy could not take: {err} "
                                    f"({failures} so far)", throttle_duration_sec=5.0)
            if failures > 1000:
                raise FatalNodeError(f"{failures} messages could not be taken; giving up") from err


def main_for(make_node):
    """A console-script ``main`` for a node class: ``main = main_for(MyNode)``."""

    def main(args=None):
        sys.exit(run_node(make_node, args))

    return main


def steady_clock():
    """A clock for timers that must run on wall time even under ``use_sim_time`` (watchdogs,
    timeouts): when the simulator stalls or dies, /clock stops, and these must still fire."""
    from rclpy.clock import Clock, ClockType

    return Clock(clock_type=ClockType.STEADY_TIME)



class LockstepPeriodGuard:
    """In lock-step every node steps once per simulator step, so its own control period must equal the
    simulator's: ``observe(t)`` on each accepted odometry stamp [s] checks the first interval and raises
    FatalNodeError naming both values when they differ (a node started by hand with another period)."""

    def __init__(self, node_name: str, parameter: str, period: float, enabled: bool = True):
        self._label = f"{node_name} (parameter {parameter})"
        self._period = period
        self._done = not enabled
        self._last: float | None = None

    def observe(self, t: float) -> None:
        if not self._done and self._last is not None:
            from auv_core.config import check_period

            try:
                check_period(self._label, self._period, "the simulator (odometry step)", t - self._last,
                             tol=1e-6)
            except ValueError as err:
                raise FatalNodeError(str(err)) from None
            self._done = True
        self._last = t
