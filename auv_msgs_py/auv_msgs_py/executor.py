"""The executor every node spins in: one thread per callback group, each waiting on its own entities.

rclpy's ``MultiThreadedExecutor`` waits on every entity of the node in one thread, rebuilding the
wait set in Python from all of them (≈ 25 here: parameter and lifecycle services, timers, inputs,
guard conditions) at every wake-up, then hands each ready callback to a worker thread through a
``Task`` and a thread pool; every callback then triggers the executor's guard twice, and each trigger
is one more rebuild. Profiled in a lock-step mission that was half of all the nodes' CPU, and two
such wake-ups per message (docs/PERFORMANCE.md).

:class:`GroupExecutor` gives each callback group its own thread that waits on that group's entities
alone and runs what is ready itself, so

- a group's callbacks never overlap (one thread: what a ``MutuallyExclusiveCallbackGroup`` asks), while
  different groups run in parallel as under the multi-threaded executor (a flood of inputs, the control
  step and the watchdog never wait for each other);
- a wake-up costs refilling one small wait set kept from the last (the entities only change when the
  node creates or destroys one: rclpy then calls :meth:`wake`), no Task, no pool, no guard trigger;
- the hop from an Inbox to the control loop is one guard trigger waking the control thread directly.

The QoS event handlers rclpy gives every publisher and subscription (incompatible QoS or type)
wait in their entity's group thread, as under rclpy: Fast DDS wakes one waiter per entity for its data
and its events alike, so a subscription's events waited on in another thread made that thread wake at
every message (tried: 15 000 empty wake-ups in one Fig. 4 mission) and could take the data's wake-up
from the subscription's own thread. For the same reason no entity is shared between two threads: each
group thread waits on its own guard condition, not on rclpy's SIGINT guard (a shutdown wakes them
through :meth:`GroupExecutor.wake`).

Each group's callbacks run holding the group's :func:`exclusive_lock`, so that code outside the
executor may run a call *as* the group, in its own thread, while the group's thread is idle: the
:class:`~auv_msgs_py.node_runtime.ControlLoop` does, for an input whose check ends with the control
group free (no second thread woken per input, docs/PERFORMANCE.md "Inputs handed on without a
thread switch").

A ``ReentrantCallbackGroup`` is served by one thread too (its callbacks run one after the other: a
stricter guarantee than it asks for; the nodes here use none). Callbacks may be coroutines that do
not wait (rclpy's waitables are ``async def``); a coroutine that waits on a future is driven again at
the next wake-ups of its thread. Exceptions from callbacks reach the spinning thread, which re-raises
them from :meth:`spin_once` (as rclpy's executors do), so ``node_runtime`` decides what ends the node.

``AUV_EXECUTOR=multithreaded`` in the environment makes :func:`auv_msgs_py.node_runtime.node_executor`
fall back to rclpy's ``MultiThreadedExecutor`` (for comparison, or should this one misbehave on an
install it was not tested on).
"""

from __future__ import annotations

import atexit
import inspect
import queue
import threading
import time
import weakref
from contextlib import ExitStack

from rclpy.exceptions import InvalidHandle
from rclpy.executors import Executor, ExternalShutdownException
from rclpy.guard_condition import GuardCondition
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.subscription import Subscription
from rclpy.waitable import NumberOfEntities

#: How long a group thread waits at most [ns] before it looks again: a bound for what rcl's wait does
#: not wake for by itself (a timer on ROS time when /clock jumps, a coroutine's future set elsewhere).
_WAIT_NS = 100_000_000

#: Messages a batching executor (``batch_s`` > 0) takes from one ready subscription per wake-up at
#: most: the bag recorder's reader depth (``--qos-depth``), so one wake-up empties a reader.
_BATCH_TAKES = 1000

#: How often a thread waiting for a future looks at it [s].
_FUTURE_POLL_S = 0.005

#: The Node properties listing each kind of entity.
_NODE_LISTS = {"sub": "subscriptions", "timer": "timers", "guard": "guards", "client": "clients",
               "service": "services", "waitable": "waitables"}


_LOCKS_LOCK = threading.Lock()


def exclusive_lock(group) -> threading.Lock:
    """The lock a :class:`GroupExecutor` thread holds while it runs a callback of ``group`` (one per
    group, made on first use). Whoever holds it may run code as one of the group's callbacks: nothing
    else of the group runs meanwhile. Only this executor takes it; under rclpy's executors it excludes
    nothing."""
    lock = getattr(group, "_auv_exclusive_lock", None)
    if lock is None:
        with _LOCKS_LOCK:
            lock = getattr(group, "_auv_exclusive_lock", None)
            if lock is None:
                lock = threading.Lock()
                group._auv_exclusive_lock = lock
    return lock


def group_thread_name(group) -> str:
    """The name of the thread a :class:`GroupExecutor` serves ``group`` in."""
    return f"group-{id(group):x}"


def _ready(wait_set, kind: str, entities: list) -> list:
    """The ``entities`` (all of one ``kind`` of the wait set) that the last wait found ready."""
    if not entities:
        return entities
    ready = wait_set.get_ready_entities(kind)
    return [e for e in entities if e.handle.pointer in ready]


def _run_coroutine(coro) -> object | None:
    """Drive ``coro`` once: its result when it finishes, else the coroutine (it awaits something)."""
    try:
        coro.send(None)
    except StopIteration as done:
        return done.value
    return coro


class _GroupThread:
    """One callback group's thread: wait on the group's entities, run what is ready, repeat."""

    def __init__(self, executor: GroupExecutor, group) -> None:
        self.executor = executor
        self.group = group
        self._wake = GuardCondition(callback=None, callback_group=None, context=executor.context)
        self._dirty = True
        self._lock = exclusive_lock(group)
        self._pending: list = []  # coroutines of this group waiting on something
        self.thread = threading.Thread(target=self._main, name=group_thread_name(group),
                                       daemon=True)

    def start(self) -> None:
        self.thread.start()

    def wake(self, rebuild: bool = False) -> None:
        if rebuild:
            self._dirty = True
        try:
            self._wake.trigger()
        except InvalidHandle:  # destroyed on shutdown
            pass

    def destroy(self) -> None:
        self._wake.destroy()

    # -- the loop ---------------------------------------------------------------------------------

    def _main(self) -> None:
        executor = self.executor
        stack = ExitStack()
        try:
            while not executor.stopping():
                if self._dirty:
                    stack.close()
                    stack = ExitStack()
                    self._dirty = False
                    plan = self._collect(stack)
                if not self._wait_and_run(plan):
                    break
        except Exception as err:  # the loop itself failed (not a callback): the node cannot go on
            if not executor.stopping():
                executor.report(err)
        finally:
            stack.close()

    def _serves(self, entity) -> bool:
        return entity.callback_group is self.group and self.group.can_execute(entity)

    def _collect(self, stack: ExitStack):
        """The group's entities, their handles held (entered) until the next rebuild, and a wait set
        sized for them (refilled at every wake-up, rebuilt only when the entities change)."""
        subs: list = []
        timers: list = []
        guards: list = []
        clients: list = []
        services: list = []
        waitables: list = []
        for node in self.executor.get_nodes():
            for kind, out in (("sub", subs), ("timer", timers), ("guard", guards), ("client", clients),
                              ("service", services), ("waitable", waitables)):
                for entity in getattr(node, _NODE_LISTS[kind]):
                    if not self._serves(entity):
                        continue
                    try:
                        stack.enter_context(entity if kind == "waitable" else entity.handle)
                    except InvalidHandle:  # destroyed meanwhile
                        continue
                    out.append(entity)
        # Only this thread's own guard: an rmw entity wakes one wait at a time, so none is shared
        # between the group threads (rclpy's SIGINT guard neither: a shutdown wakes them via wake()).
        stack.enter_context(self._wake.handle)
        stack.enter_context(self.executor.context.handle)  # type: ignore[arg-type]
        count = NumberOfEntities(len(subs), len(guards) + 1, len(timers), len(clients), len(services))
        for waitable in waitables:
            count += waitable.get_num_entities()
        wait_set = _rclpy.WaitSet(count.num_subscriptions, count.num_guard_conditions, count.num_timers,
                                  count.num_clients, count.num_services, count.num_events,
                                  self.executor.context.handle)
        return wait_set, subs, timers, guards, clients, services, waitables, self._wake.handle

    def _wait_and_run(self, plan) -> bool:
        wait_set, subs, timers, guards, clients, services, waitables, own = plan
        wait_set.clear_entities()
        for sub in subs:
            wait_set.add_subscription(sub.handle)
        for tmr in timers:
            wait_set.add_timer(tmr.handle)
        for gc in guards:
            wait_set.add_guard_condition(gc.handle)
        wait_set.add_guard_condition(own)
        for cli in clients:
            wait_set.add_client(cli.handle)
        for srv in services:
            wait_set.add_service(srv.handle)
        for waitable in waitables:
            waitable.add_to_wait_set(wait_set)
        try:
            wait_set.wait(_WAIT_NS)
        except Exception:
            if not self.executor.context.ok():
                return False  # shut down while waiting
            raise
        if self.executor.stopping():
            return False
        run = self._run
        for tmr in _ready(wait_set, "timer", timers):
            if tmr.handle.is_timer_ready():
                tmr.handle.call_timer()
                run(tmr.callback)
        for sub in _ready(wait_set, "subscription", subs):
            for _ in range(self.executor.takes_per_wake):
                taken = sub.handle.take_message(sub.msg_type, sub.raw)
                if taken is None:
                    break
                if sub._callback_type is Subscription.CallbackType.MessageOnly:
                    run(sub.callback, taken[0])
                else:
                    run(sub.callback, *taken)
        for gc in _ready(wait_set, "guard_condition", guards):
            gc._executor_triggered = False
            run(gc.callback)
        for srv in _ready(wait_set, "service", services):
            request, header = srv.handle.service_take_request(srv.srv_type.Request)
            if header is not None:
                self._serve(srv, request, header)
        for cli in _ready(wait_set, "client", clients):
            header, response = cli.handle.take_response(cli.srv_type.Response)
            if header is not None:
                self._answer(cli, header, response)
        for waitable in waitables:
            if waitable.is_ready(wait_set):
                data = waitable.take_data()
                for future in waitable._futures:
                    future._set_executor(self.executor)
                run(waitable.execute, data)
        if self._pending:
            pending, self._pending = self._pending, []
            with self._lock:
                for coro in pending:
                    self._drive(coro)
        if self.executor.task_thread() is self:
            self.executor.run_tasks()
        if self.executor.batch_s > 0.0:
            time.sleep(self.executor.batch_s)  # shutdown() waits for it: at most batch_s
        return True

    def _run(self, callback, *args) -> None:
        with self._lock:
            try:
                result = callback(*args)
                if inspect.iscoroutine(result):
                    self._drive(result)
            except Exception as err:
                self.executor.report(err)

    def _drive(self, coro) -> None:
        try:
            if _run_coroutine(coro) is coro:
                self._pending.append(coro)
        except Exception as err:
            self.executor.report(err)

    def _serve(self, srv, request, header) -> None:
        with self._lock:
            try:
                response = srv.callback(request, srv.srv_type.Response())
                if inspect.iscoroutine(response):
                    response = _run_coroutine(response)
                    if inspect.iscoroutine(response):
                        response.close()
                        raise RuntimeError(f"service {srv.srv_name}: a callback that waits is not supported")
                srv.send_response(response, header)
            except Exception as err:
                self.executor.report(err)

    def _answer(self, cli, header, response) -> None:
        try:
            future = cli.get_pending_request(header.request_id.sequence_number)
        except KeyError:  # the request was cancelled
            return
        future._set_executor(self.executor)
        future.set_result(response)


#: Executors whose threads may still run: stopped at interpreter exit (a group thread still inside
#: rcl's wait when Python tears down aborts the process: "terminate called without an active exception").
_LIVE: weakref.WeakSet = weakref.WeakSet()


@atexit.register
def _stop_live_executors() -> None:
    for executor in list(_LIVE):
        executor.shutdown(timeout_sec=1.0)


class GroupExecutor(Executor):
    """An rclpy executor with one thread per callback group (module docstring). ``spin_once`` in the
    spinning thread starts the group threads (and any new group's), then waits up to ``timeout_sec``
    for a callback's exception and raises it."""

    def __init__(self, *, context=None, batch_s: float = 0.0) -> None:
        """``batch_s`` [s]: each group thread waits at least this long after running what was ready,
        and then takes every queued message of a ready subscription, not one: a wake-up per batch
        instead of per message, for a process whose latency does not matter (the bag recorder); the
        subscriptions' history depth must hold a batch. 0: one message per wake-up, at once."""
        super().__init__(context=context)
        self.batch_s = batch_s
        self.takes_per_wake = _BATCH_TAKES if batch_s > 0.0 else 1
        self._threads: dict[int, _GroupThread] = {}
        self._threads_lock = threading.Lock()
        # queue.Queue, not SimpleQueue: spin_once waits on it in the main thread, and a recorder whose
        # stop signal came during SimpleQueue's C-level timed wait (CPython 3.11) stayed in spin_once
        # past its 0.1 s timeout until its 20 s stop deadline, three times under load (2026-12-17;
        # no Python thread held the GIL). Queue waits on a threading lock, whose timed acquire
        # resumes a signal-interrupted wait against its deadline.
        self._errors: queue.Queue = queue.Queue()
        self._task_thread: _GroupThread | None = None
        _LIVE.add(self)

    # -- what rclpy's Node and Executor call -----------------------------------------------------

    def add_node(self, node) -> bool:
        added = super().add_node(node)
        self.wake()
        return added

    def remove_node(self, node) -> None:
        super().remove_node(node)
        self.wake()

    def wake(self) -> None:
        """An entity was created or destroyed (rclpy's Node calls this), or the context shut down:
        every group thread rebuilds its wait set; a new group gets its thread at the next spin."""
        super().wake()
        with self._threads_lock:
            threads = list(self._threads.values())
        for thread in threads:
            thread.wake(rebuild=True)

    def create_task(self, callback, *args, **kwargs):
        task = super().create_task(callback, *args, **kwargs)
        thread = self._task_thread
        if thread is not None:
            thread.wake()
        return task

    def spin_once(self, timeout_sec: float | None = None) -> None:
        if self.stopping():
            return
        self._start_groups()
        try:
            err = self._errors.get(timeout=timeout_sec if timeout_sec is None or timeout_sec > 0 else 0.0)
        except queue.Empty:
            if not self._context.ok():
                raise ExternalShutdownException() from None
            return
        raise err

    def spin_once_until_future_complete(self, future, timeout_sec=None) -> None:
        """Return once ``future`` is done or ``timeout_sec`` passed (the group threads do the work; this
        thread looks every 5 ms), raising a callback's exception as :meth:`spin_once` does."""
        timeout = timeout_sec if timeout_sec is None or isinstance(timeout_sec, (int, float)) \
            else timeout_sec.timeout
        if self.stopping():
            return
        self._start_groups()
        end = None if timeout is None or timeout < 0 else time.monotonic() + timeout
        while not future.done():
            left = _FUTURE_POLL_S if end is None else min(_FUTURE_POLL_S, end - time.monotonic())
            if left <= 0.0:
                return
            try:
                err = self._errors.get(timeout=left)
            except queue.Empty:
                if not self._context.ok():
                    raise ExternalShutdownException() from None
                continue
            raise err

    def shutdown(self, timeout_sec: float | None = None) -> bool:
        """Stop the group threads and wait for them (a running callback finishes first)."""
        with self._shutdown_lock:
            self._is_shutdown = True
        with self._threads_lock:
            threads = list(self._threads.values())
        for thread in threads:
            thread.wake()
        finished = True
        for thread in threads:
            if thread.thread.is_alive() and thread.thread is not threading.current_thread():
                thread.thread.join(timeout_sec)
                finished = finished and not thread.thread.is_alive()
        if finished:
            for thread in threads:
                thread.destroy()
        return super().shutdown(timeout_sec=0) and finished

    # -- for the group threads -------------------------------------------------------------------

    def stopping(self) -> bool:
        return self._is_shutdown or not self._context.ok()

    def report(self, err: BaseException) -> None:
        self._errors.put(err)

    def task_thread(self) -> _GroupThread | None:
        return self._task_thread

    def run_tasks(self) -> None:
        """Run the tasks given to :meth:`create_task` (futures' done callbacks: rclpy's Future hands
        them to its executor) in the default group's thread, again each wake-up until they finish."""
        with self._tasks_lock:
            tasks = [entry[0] for entry in self._tasks]
        if not tasks:
            return
        for task in tasks:
            if not task.done() and not task.executing():
                try:
                    task()
                except Exception as err:
                    self.report(err)
        with self._tasks_lock:
            self._tasks = [entry for entry in self._tasks if not entry[0].done()]

    def _start_groups(self) -> None:
        """Give every callback group of the nodes its thread (once per group)."""
        groups = {}
        for node in self.get_nodes():
            groups[id(node.default_callback_group)] = node.default_callback_group
            for listing in _NODE_LISTS.values():
                for entity in getattr(node, listing):
                    group = entity.callback_group
                    if group is not None and id(group) not in groups and group.can_execute(entity):
                        groups[id(group)] = group
        started = []
        with self._threads_lock:
            for key, group in groups.items():
                if key not in self._threads:
                    self._threads[key] = thread = _GroupThread(self, group)
                    started.append(thread)
            if self._task_thread is None:
                nodes = self.get_nodes()
                if nodes:
                    self._task_thread = self._threads.get(id(nodes[0].default_callback_group))
        for thread in started:
            thread.start()
