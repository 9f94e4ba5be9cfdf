"""Process plumbing shared by every node executable: init, spin, clean shutdown, exit status.

Exit status: 0 after Ctrl-C / SIGTERM, 2 when start-up validation fails (a bad parameter or scene
file: one line naming the field and value, before anything moves), 3 when the node gives up at run
time (``FatalNodeError``, e.g. the lock-step simulator's command timeout).
"""

from __future__ import annotations

import gc
import math
import re
import sys
import threading
import time
from collections import OrderedDict
from collections.abc import Callable, Hashable

import rclpy
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.exceptions import NameValidationException, ParameterException
from rclpy.executors import Executor, ExternalShutdownException, MultiThreadedExecutor

from .executor import GroupExecutor, exclusive_lock, group_thread_name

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
    try:
        choice = _executor_choice()
    except ValueError as err:
        return _bad_config(err)
    refused = _init_ros(args)
    if refused is not None:
        return refused
    node = None
    status = EXIT_OK
    profiler = ThreadProfiles.from_env()
    tracer = StepTrace.from_env()
    try:
        try:
            node = make_node()
        except (ValueError, ParameterException, NameValidationException) as err:
            return _bad_config(err)
        except Exception:
            if not rclpy.ok():
                return EXIT_OK  # stopped (SIGINT/SIGTERM) while still building its solvers
            raise
        executor = node_executor(node, choice)
        _spin_guarded(executor, node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except FatalNodeError as err:
        print(f"[fatal] {err}", file=sys.stderr, flush=True)
        status = EXIT_FATAL
    finally:
        if profiler is not None:
            profiler.dump(node.get_name() if node is not None else "node")
        if tracer is not None:
            tracer.dump(node.get_name() if node is not None else "node")
        if node is not None:
            close = getattr(node, "close", None)
            if close is not None:
                close()
            node.destroy_node()
        # rclpy's SIGINT handler shuts the context from C, outside rclpy's lock, so even try_shutdown can
        # find it ok() and then fail: a node stopped by Ctrl-C exited 1 (seen on a fresh clone). Already
        # shut down is the state wanted.
        try:
            rclpy.try_shutdown()
        except RuntimeError as err:  # rclpy's RCLError
            if "already called" not in str(err):
                raise
    return status


#: Environment variable: a directory to write each node process's CPU profile to (scripts/profile_mission.py).
PROFILE_ENV = "AUV_PROFILE_DIR"


#: Environment variable: a directory to write each node process's step trace to (profile_mission --trace).
TRACE_ENV = "AUV_STEP_TRACE_DIR"


class StepTrace:
    """Timestamps (CLOCK_MONOTONIC [s], one clock for every process of the host) of what a node does
    with each message, to follow one lock-step step across processes: ``take <topic>`` when an Inbox
    starts checking a message and ``taken <topic>`` when it is done with it, ``post <topic>`` when it
    hands the accepted value to the control loop, ``run <function>`` when a posted call starts (in the
    control thread, or inline in the poster's), ``done <function>`` when it returns, ``pub <topic>``
    when a message is handed to rclpy, ``gc start <generation>`` / ``gc stop <generation>`` around each
    garbage collection (any thread's). Enabled by :data:`TRACE_ENV` (off by default: it wraps those
    four methods and adds a gc callback); ``dump(name)`` writes ``<dir>/<name>-<pid>.trace.json``: a
    list of [t, event]."""

    def __init__(self, directory: str) -> None:
        from rclpy.publisher import Publisher

        from .inbox import Inbox

        self.directory = directory
        self.events: list[tuple[float, str]] = []
        note = self.events.append  # list.append is atomic under the GIL: any thread may note
        clock = time.monotonic
        publish, handle, run_call = Publisher.publish, Inbox.handle, ControlLoop._call

        def traced_publish(pub, msg):
            note((clock(), f"pub {pub.topic_name}"))
            return publish(pub, msg)

        def traced_handle(inbox, data, size, gid):
            note((clock(), f"take {inbox.resolved}"))
            try:
                return handle(inbox, data, size, gid)
            finally:
                note((clock(), f"taken {inbox.resolved}"))

        def traced_call(loop, fn, args):
            name = getattr(fn, "__name__", str(fn))
            topic = getattr(getattr(fn, "__self__", None), "resolved", "")  # an Inbox's delivery
            name = f"{name} {topic}" if topic else name
            note((clock(), f"run {name}"))
            try:
                return run_call(fn, args)
            finally:
                note((clock(), f"done {name}"))

        post = ControlLoop.post

        def traced_post(loop, key, fn, *args, keep=1, inline=False):
            note((clock(), f"post {getattr(key, 'resolved', key)}"))
            return post(loop, key, fn, *args, keep=keep, inline=inline)

        ControlLoop.post = traced_post  # type: ignore[method-assign]

        def traced_gc(phase, info):
            note((clock(), f"gc {phase} {info['generation']}"))

        gc.callbacks.append(traced_gc)
        Publisher.publish = traced_publish  # type: ignore[method-assign]
        Inbox.handle = traced_handle  # type: ignore[method-assign]
        ControlLoop._call = traced_call  # type: ignore[method-assign, assignment]

    @classmethod
    def from_env(cls) -> StepTrace | None:
        import os

        directory = os.environ.get(TRACE_ENV, "")
        return cls(directory) if directory else None

    def dump(self, name: str) -> str:
        import json
        import os

        os.makedirs(self.directory, exist_ok=True)
        path = os.path.join(self.directory, f"{name}-{os.getpid()}.trace.json")
        with open(path, "w") as f:
            json.dump(self.events, f)
        return path


class ThreadProfiles:
    """cProfile of every thread of the process, timed in thread CPU time (``time.thread_time``), so the
    executor's idle waits do not count: where a node's CPU goes, per function, over all its threads.

    Enabled by :data:`PROFILE_ENV` (off by default: profiling slows every Python call); ``dump(name)``
    writes ``<dir>/<name>-<pid>.pstats`` (the threads' stats merged) for ``pstats``, once the other
    threads have stopped. A thread started after construction gets its own profiler on its first
    profiled event (``threading.setprofile``)."""

    def __init__(self, directory: str) -> None:
        import cProfile

        self.directory = directory
        self._make = lambda: cProfile.Profile(time.thread_time)
        self._lock = threading.Lock()
        self._profiles: list = []
        threading.setprofile(self._start_thread)
        self._add().enable()

    @classmethod
    def from_env(cls) -> ThreadProfiles | None:
        import os

        directory = os.environ.get(PROFILE_ENV, "")
        return cls(directory) if directory else None

    def _add(self):
        profile = self._make()
        with self._lock:
            self._profiles.append(profile)
        return profile

    def _start_thread(self, *_args) -> None:
        # Runs once per new thread (as its profile hook); enable() replaces the hook with cProfile's.
        self._add().enable()

    def dump(self, name: str) -> str:
        import os
        import pstats

        threading.setprofile(None)
        with self._lock:
            profiles = list(self._profiles)
        for profile in profiles:
            profile.disable()
        stats = pstats.Stats(profiles[0])
        for profile in profiles[1:]:
            try:
                stats.add(profile)
            except (TypeError, ValueError):  # a thread that never ran a profiled call
                continue
        os.makedirs(self.directory, exist_ok=True)
        path = os.path.join(self.directory, f"{name}-{os.getpid()}.pstats")
        stats.dump_stats(path)
        return path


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


def _executor_choice() -> str:
    """:data:`EXECUTOR_ENV`'s value, checked (before a node is built): ``group`` or ``multithreaded``."""
    import os

    choice = os.environ.get(EXECUTOR_ENV, "group")
    if choice not in ("group", "multithreaded"):
        raise ValueError(f"environment variable {EXECUTOR_ENV}={choice!r}: expected group or multithreaded")
    return choice


def node_executor(node, choice: str = "group"):
    """The executor every node spins in: one thread per callback group of :class:`NodeGroups` plus the
    default group (parameter and lifecycle services, rclpy's /clock), so validating a flood of inputs,
    the control step and the watchdog never wait for each other (each group is mutually exclusive in
    itself; an input's delivery runs in its own thread only while the control group is free).
    :class:`auv_msgs_py.executor.GroupExecutor`, or for ``choice`` ``multithreaded`` (see
    :data:`EXECUTOR_ENV`) rclpy's MultiThreadedExecutor, the one before it."""
    executor: Executor
    if choice == "multithreaded":
        executor = MultiThreadedExecutor(num_threads=EXECUTOR_THREADS)
    else:
        executor = GroupExecutor()
    executor.add_node(node)
    return executor


#: Environment variable choosing the nodes' executor: ``group`` (default) or ``multithreaded``.
EXECUTOR_ENV = "AUV_EXECUTOR"

#: Worker threads of the multi-threaded executor: inputs, control, watchdog, rclpy's default group.
EXECUTOR_THREADS = 4

#: How long [s] the control loop must have run nothing before it runs housekeeping
#: (``ControlLoop.post_idle``): longer than the gaps between one step's inputs (≤ 1-2 ms in lock-step, also
#: under load), shorter than a real-time period's pause (T = 0.2 s), so a lock-step mission logs a new
#: source when it pauses or ends instead of in the step that brought it.
IDLE_QUIET_S = 0.02

#: The longest [s] housekeeping waits for that pause: a lock-step mission steps without one until it
#: ends, and its new sources should still be logged while it runs (then inside one step, once).
IDLE_MAX_WAIT_S = 1.0

#: The GIL switch interval of node processes [s]: Python's default (5 ms) would let a thread that
#: validates a flood of messages hold the interpreter for 5 ms at a time against the control thread.
SWITCH_INTERVAL_S = 0.0005


def _spin_guarded(executor, node):
    """Spin until shutdown; a message rclpy itself cannot take (a RuntimeError inside
    ``take_message``) is logged, counted and skipped instead of ending the process. A callback's
    exception reaches here (both executors re-raise it from ``spin_once`` in this thread): FatalNodeError
    ends the node, anything else is logged and counted. The executor's workers are stopped on the way
    out, before the node is destroyed."""
    sys.setswitchinterval(SWITCH_INTERVAL_S)
    failures = 0
    try:
        while rclpy.ok():
            try:
                executor.spin_once(timeout_sec=0.1)
            except (FatalNodeError, KeyboardInterrupt, ExternalShutdownException):
                raise
            except Exception as err:  # a callback's bug must not end the node
                failures += 1
                node.get_logger().error(f"a callback raised {type(err).__name__}: {err} ({failures} so far)",
                                        throttle_duration_sec=5.0)
                if failures > 1000:
                    raise FatalNodeError(f"{failures} callbacks failed; giving up") from err
    finally:
        executor.shutdown(timeout_sec=5.0)
        # rclpy's Executor.shutdown does not wait for the worker threads: let running callbacks finish
        # before the node is destroyed under them (queued ones see the shutdown and return at once).
        pool = getattr(executor, "_executor", None)
        if pool is not None:
            pool.shutdown(wait=True)


class NodeGroups:
    """The callback groups of a node, one worker thread each (:func:`node_executor`):

    - ``inputs``: every subscription (:class:`auv_msgs_py.inbox.Inbox`): take, check, convert, and
      when the control group is free, deliver (:meth:`ControlLoop.post`, inline);
    - ``control``: what the node does with validated inputs (:class:`ControlLoop`) and its step timers;
    - ``watchdog``: timers that must fire while the control step runs or inputs flood in (odometry
      timeout, lock-step start-up and command timeouts, idle and input reports).
    """

    def __init__(self) -> None:
        self.inputs = MutuallyExclusiveCallbackGroup()
        self.control = MutuallyExclusiveCallbackGroup()
        self.watchdog = MutuallyExclusiveCallbackGroup()


class ControlLoop:
    """Runs the node's logic in its control group, fed from the other groups' threads.

    ``post(key, fn, *args)`` queues ``fn(*args)`` and wakes the control group (a guard condition); a
    queued call with the same ``key`` is replaced (only the newest value of an input matters), unless
    ``keep`` > 1 lets that many calls of one key wait. Calls run in the order they were (last) posted.
    ``post(..., inline=True)`` (an Inbox's delivery) runs the call at once in the caller's thread when
    nothing is queued and the control group is free, holding the group's
    :func:`~auv_msgs_py.executor.exclusive_lock` as its own thread would (so it excludes the group's
    timers too): waking the control thread for it cost 0.3-0.5 ms per input in a lock-step mission, and
    a quarter of the nodes' CPU (docs/PERFORMANCE.md "Inputs handed on without a thread switch"). Only
    under :class:`~auv_msgs_py.executor.GroupExecutor`, whose threads take that lock; never from the
    watchdog, which must stay free to see a step that hangs.
    ``post_idle(key, fn, *args)`` queues housekeeping that must not delay a step: it runs only when no
    posted call is waiting and none has run for :data:`IDLE_QUIET_S` since it was queued and since the
    last call (a pause between steps; a lock-step step's inputs come a fraction of a millisecond apart,
    so running at the first empty queue put it between a step's obstacles and its odometry), or once it
    has waited :data:`IDLE_MAX_WAIT_S`. ``run_and_wait(fn, *args)`` runs a call in the control thread and
    waits for it; its exception is raised in the caller (the threads that run posted calls:
    :func:`run_in_group` for an input group's).
    An exception in a call is logged, counted (``exceptions``, ``last_exception``) and handed to
    ``on_error`` (if any); ``FatalNodeError`` ends the node.
    """

    def __init__(self, node, group, on_error: Callable[[BaseException], None] | None = None):
        self._node = node
        self._lock = threading.Lock()
        self._queue: OrderedDict = OrderedDict()
        self._idle: OrderedDict = OrderedDict()
        self._serial = 0
        self._on_error = on_error
        self.exceptions = 0
        self.last_exception = ""
        self.superseded = 0  # queued calls replaced by a newer one of the same key before they ran
        self.busy_since: float | None = None  # steady time the running call started (None: idle)
        self._last_done = -math.inf  # steady time [s] the last call returned
        self._idle_posted = -math.inf  # steady time [s] of the last post_idle
        self._idle_since = math.inf  # steady time [s] the oldest waiting idle call was queued
        self._wake: threading.Timer | None = None  # brings the idle calls back after the quiet time
        self._thread: int | None = None  # ident of the control group's thread (once it ran a call)
        self._runner: int | None = None  # ident of the thread running a call now (None: none runs)
        self._group_lock = exclusive_lock(group)
        self._guard = node.create_guard_condition(self._run, callback_group=group)

    def post(self, key: Hashable, fn: Callable, *args, keep: int = 1, inline: bool = False) -> None:
        if inline and self._run_inline(fn, args):
            return
        with self._lock:
            if keep <= 1:
                if self._queue.pop((key, 0), None) is not None:
                    self.superseded += 1
                self._queue[(key, 0)] = (fn, args)
            else:
                self._serial += 1
                self._queue[(key, self._serial)] = (fn, args)
                mine = [k for k in self._queue if k[0] == key and k[1] != 0]
                for old in mine[:-keep]:
                    del self._queue[old]
                    self.superseded += 1
        self._guard.trigger()

    def _run_inline(self, fn: Callable, args: tuple) -> bool:
        """Run ``fn(*args)`` here if nothing is queued and the control group is free (False: not run)."""
        if not isinstance(self._node.executor, GroupExecutor):
            return False  # rclpy's executors do not take the group's lock: it would exclude nothing
        with self._lock:
            if self._queue or not self._group_lock.acquire(blocking=False):
                return False
        try:
            self._execute(fn, args)
        finally:
            self._group_lock.release()
        return True

    def post_idle(self, key: Hashable, fn: Callable, *args) -> None:
        with self._lock:
            self._idle.pop(key, None)
            self._idle[key] = (fn, args)
            self._idle_posted = time.monotonic()
            self._idle_since = min(self._idle_since, self._idle_posted)
        self._guard.trigger()

    def run_and_wait(self, fn: Callable, *args, timeout: float = 10.0) -> bool:
        """Run ``fn(*args)`` in the control thread and wait up to ``timeout`` [s] for it to return; True
        if it did (its exception is raised here). For a warm-up that must happen in the thread that will
        do the work: glibc gives each thread its own malloc arena, and a thread's first large allocations
        grow it page by page (the planner's first guide search, docs/PERFORMANCE.md "Step 0"). Called
        from the control thread itself, ``fn`` runs at once; before the node is in an executor (an
        autostart node's configure in its constructor), it is queued as the control thread's first call
        and not waited for (False)."""
        if threading.get_ident() in (self._thread, self._runner):
            fn(*args)
            return True
        if self._node.executor is None:
            # Not spun yet (an autostart node configures in its constructor): waiting would wait the
            # whole timeout. Queued, the call is the control thread's first, before any step's input.
            self.post(("run_and_wait", object()), fn, *args)  # a key of its own: never replaced
            return False
        done = threading.Event()
        failed: list[BaseException] = []

        def call() -> None:
            try:
                fn(*args)
            except Exception as err:  # noqa: BLE001 - the caller's to handle, not the loop's
                failed.append(err)
            finally:
                done.set()

        self.post(("run_and_wait", done), call)  # a key of its own: two callers never replace each other
        finished = done.wait(timeout)
        if failed:
            raise failed[0]
        return finished

    def pending(self) -> int:
        with self._lock:
            return len(self._queue) + len(self._idle)

    @staticmethod
    def _call(fn: Callable, args: tuple) -> None:
        fn(*args)

    def _run(self) -> None:
        self._thread = threading.get_ident()
        while True:
            with self._lock:
                now = time.monotonic()
                waited = now - self._idle_since  # -inf with nothing idle waiting
                overdue = waited >= IDLE_MAX_WAIT_S
                if self._queue and not overdue:
                    _key, (fn, args) = self._queue.popitem(last=False)
                elif self._idle:
                    quiet_for = now - max(self._last_done, self._idle_posted)
                    if quiet_for < IDLE_QUIET_S and not overdue:
                        self._wake_after(min(IDLE_QUIET_S - quiet_for, IDLE_MAX_WAIT_S - waited))
                        return
                    _key, (fn, args) = self._idle.popitem(last=False)
                    self._idle_since = now if self._idle else math.inf
                else:
                    return
            self._execute(fn, args)

    def _execute(self, fn: Callable, args: tuple) -> None:
        """Run one call (the control group's thread, or an inline post's) and account for it."""
        self._runner = threading.get_ident()
        self.busy_since = time.monotonic()
        try:
            self._call(fn, args)
        except FatalNodeError:
            raise
        except Exception as err:  # one bad call must not end the node
            self.exceptions += 1
            self.last_exception = f"{type(err).__name__}: {err}"
            self._node.get_logger().error(
                f"control: {getattr(fn, '__name__', fn)!s} raised {self.last_exception} "
                f"({self.exceptions} so far)", throttle_duration_sec=5.0)
            if self._on_error is not None:
                self._on_error(err)
        finally:
            self.busy_since = None
            self._runner = None
            self._last_done = time.monotonic()

    def _wake_after(self, delay: float) -> None:
        """Trigger the control group again in ``delay`` [s] (called with the lock held); one pending
        wake-up at a time, and any later call's end looks again."""
        if self._wake is not None and self._wake.is_alive():
            return

        def wake() -> None:
            try:
                self._guard.trigger()
            except Exception:  # noqa: BLE001 - the node was destroyed meanwhile: nothing left to run
                pass

        self._wake = threading.Timer(delay, wake)
        self._wake.daemon = True
        self._wake.start()


def run_in_group(node, group, fn: Callable, *args, timeout: float = 10.0) -> bool:
    """Run ``fn(*args)`` as a callback of ``group`` (in the thread that serves it) and wait up to
    ``timeout`` [s] for it to return; True if it did (its exception is raised here). For a warm-up in
    an input group's thread, which runs the control loop's calls inline (:meth:`ControlLoop.post`),
    as :meth:`ControlLoop.run_and_wait` is for the control thread. Before the node is in an executor
    (an autostart node's configure in its constructor) the call waits for the group's thread to start
    and is not waited for (False; its failure is logged); called from that thread, it runs at once."""
    if threading.current_thread().name == group_thread_name(group):
        fn(*args)
        return True
    waited = node.executor is not None
    done = threading.Event()
    failed: list[BaseException] = []

    def call() -> None:
        try:
            fn(*args)
        except Exception as err:  # noqa: BLE001 - the caller's to handle, or logged
            failed.append(err)
            if not waited:
                node.get_logger().warning(f"{getattr(fn, '__name__', fn)!s} in its group's thread: "
                                          f"{type(err).__name__}: {err}")
        finally:
            done.set()

    guard = node.create_guard_condition(call, callback_group=group)
    guard.trigger()
    if not waited:
        return False  # the guard stays (one idle entity): destroyed with the node
    finished = done.wait(timeout)
    node.destroy_guard_condition(guard)
    if failed:
        raise failed[0]
    return finished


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



#: Odometry intervals the period guard sees before it decides (on the shortest).
PERIOD_INTERVALS = 5


class LockstepPeriodGuard:
    """Every node steps once per simulator step, so its own control period must equal the simulator's:
    ``observe(t)`` on each accepted odometry stamp [s] raises FatalNodeError naming both values when
    they differ (a node started by hand with another period).

    It decides on the shortest of the first :data:`PERIOD_INTERVALS` intervals, not on the first: in real
    time a lost or rejected odometry makes one interval two periods long (a flood of forged odometry
    once made the tracker exit on "0.4 s"), while a node with another period sees that other period in
    every interval. A stamp that does not advance (the same odometry delivered twice, e.g. by both of
    the Inbox's readers under load) is no interval."""

    def __init__(self, node_name: str, parameter: str, period: float, enabled: bool = True):
        self._label = f"{node_name} (parameter {parameter})"
        self._period = period
        self._done = not enabled
        self._last: float | None = None
        self._intervals: list[float] = []

    def observe(self, t: float) -> None:
        if self._last is not None and t <= self._last:
            return
        if not self._done and self._last is not None:
            self._intervals.append(t - self._last)
            if len(self._intervals) >= PERIOD_INTERVALS:
                from auv_core.config import check_period

                self._done = True
                try:
                    check_period(self._label, self._period, "the simulator (odometry step)",
                                 round(min(self._intervals), 9), tol=1e-6)  # stamps are ns
                except ValueError as err:
                    raise FatalNodeError(str(err)) from None
        self._last = t
