"""Managed (lifecycle) nodes: the base class a node derives from, and a client that drives transitions.

:class:`ManagedNode` is an ``rclpy.lifecycle.LifecycleNode`` whose transitions call the node's own
hooks, each optional, in the order the REP-2002 state machine runs them:

- ``configure_node()``: unconfigured → inactive. Read the (validated) parameters, build the solvers,
  create the publishers (``create_lifecycle_publisher``: they publish only while active). A
  ``ValueError`` (e.g. ``params.ParameterError``) or rclpy ``ParameterException`` refuses the transition:
  logged, kept in ``last_error``, the node stays unconfigured. Any other exception is an error (the
  node goes through on_error back to unconfigured).
- ``activate_node()``: inactive → active, after the lifecycle publishers are activated (it may
  publish).
- ``deactivate_node()``: active → inactive, *before* the publishers are deactivated, so it can publish
  a last message (zero thrust, a station-keeping plan) that still goes out.
- ``cleanup_node()``: inactive → unconfigured (drop the solvers and publishers).
- ``shutdown_node()``: any primary state → finalized (release what the node holds).

``autostart`` (a read-only bool parameter, default true): the node configures and activates itself
when its constructor calls :meth:`ManagedNode.start` (last line of the constructor), so ``ros2 run``
alone still gives a working node; a refused configure then raises ``ValueError`` from the constructor,
which ``node_runtime.run_node`` reports as a bad configuration (exit 2), as today. With
``autostart:=false`` the node waits unconfigured for a lifecycle manager (``ros2 lifecycle set``,
nav2_lifecycle_manager, :class:`LifecycleClient`).

``thread_priority`` (a read-only int parameter, 0..99, default 0): from its first activation on, every
thread of the node's process runs under SCHED_FIFO at that priority (``realtime``; ros2_control_node's
parameter of the same name). At activation, not at start: the solvers are built at normal priority.

:class:`LifecycleClient` drives another node's transitions over its ``<node>/change_state`` and
``<node>/get_state`` services (run_mission, tests).
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable

import rclpy
from lifecycle_msgs.msg import Transition, TransitionEvent
from lifecycle_msgs.srv import ChangeState, GetState
from rcl_interfaces.msg import IntegerRange, ParameterDescriptor
from rclpy.exceptions import ParameterException
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn

from . import realtime

#: The parameter that makes a managed node bring itself up.
AUTOSTART = "autostart"
#: Transition labels a client may ask for (REP-2002).
TRANSITIONS = ("configure", "activate", "deactivate", "cleanup", "shutdown")
#: Primary state labels.
UNCONFIGURED, INACTIVE, ACTIVE, FINALIZED = "unconfigured", "inactive", "active", "finalized"
#: The state each transition reaches when it succeeds.
GOAL_STATE = {"configure": INACTIVE, "activate": ACTIVE, "deactivate": INACTIVE, "cleanup": UNCONFIGURED,
              "shutdown": FINALIZED}
#: The transition state each transition passes through (REP-2002): the node's transition event out of it
#: names the state the transition ended in, whether it succeeded or not.
TRANSITION_STATE = {"configure": "configuring", "activate": "activating", "deactivate": "deactivating",
                    "cleanup": "cleaningup", "shutdown": "shuttingdown"}
#: The primary states each transition starts from (REP-2002): a node found there after the transition
#: was asked has either not received the request or refused it.
START_STATES = {"configure": (UNCONFIGURED,), "activate": (INACTIVE,), "deactivate": (ACTIVE,),
                "cleanup": (INACTIVE,), "shutdown": (UNCONFIGURED, INACTIVE, ACTIVE)}
#: A get_state not answered within this [s] is asked again: Fast DDS drops a service response sent
#: before the server has matched the client's response reader ("failed to send response (timeout)"),
#: which wait_for_service does not rule out, so a first request just after discovery can go unanswered.
#: A transition's answer is waited for in slices of this too: after each, the node's transition event
#: (or without one its state) says how a transition whose answer was lost ended, and a node still in
#: the transition's start state is asked again. Before a transition is asked, the client's reader of
#: the target's transition events is given up to this long to match (an event sent before the match
#: is lost, as CI once saw for a refusal whose answer was lost too).
STATE_RETRY_S = 2.0
#: [s] how often the match of the event reader is looked at
MATCH_POLL_S = 0.01
#: [s] how often a wait checks that the target process still runs (LifecycleClient ``alive``)
ALIVE_POLL_S = 0.25


class _NotYet(Exception):
    """A slice of a wait for an answer ended without it (the request still pending)."""


class LifecycleError(RuntimeError):
    """A transition that was refused, failed or not answered; the message names node and transition."""


class ManagedNode(LifecycleNode):
    """A lifecycle node calling ``configure_node`` … ``shutdown_node`` (module docstring)."""

    def __init__(self, node_name: str, **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        self.autostart: bool = self.declare_parameter(AUTOSTART, True, ParameterDescriptor(
            description="configure and activate at start-up (false: wait for a lifecycle manager)",
            read_only=True)).value
        if not isinstance(self.autostart, bool):
            raise ValueError(f"parameter {AUTOSTART} must be true or false, got {self.autostart!r}")
        self.thread_priority: int = realtime.check_priority(self.declare_parameter(
            realtime.PARAMETER, 0, ParameterDescriptor(
                description=realtime.DESCRIPTION, read_only=True,
                integer_range=[IntegerRange(from_value=0, to_value=realtime.MAX_PRIORITY, step=1)])).value)
        #: whether ``thread_priority`` was applied (at the first activation; false when 0 or refused)
        self.realtime_applied = False
        self._priority_tried = False
        #: why the last transition was refused ("" when it succeeded)
        self.last_error = ""

    # hooks a node overrides (each optional)
    def configure_node(self) -> None:
        """unconfigured → inactive: parameters, solvers, publishers."""

    def activate_node(self) -> None:
        """inactive → active (the lifecycle publishers are already active)."""

    def deactivate_node(self) -> None:
        """active → inactive (the lifecycle publishers are still active)."""

    def cleanup_node(self) -> None:
        """inactive → unconfigured."""

    def shutdown_node(self) -> None:
        """→ finalized."""

    def start(self) -> None:
        """With ``autostart``: configure and activate now; a refused configure raises ``ValueError``
        naming why. Call it as the last line of the subclass's constructor."""
        if not self.autostart:
            self.get_logger().info("autostart false: unconfigured, waiting for a lifecycle manager")
            return
        for name, trigger in (("configure", self.trigger_configure), ("activate", self.trigger_activate)):
            if trigger() != TransitionCallbackReturn.SUCCESS:
                raise ValueError(f"{name} refused: {self.last_error or 'see the log'}")

    @property
    def lifecycle_state(self) -> str:
        """The current state's label (``unconfigured``, ``inactive``, ``active``, ``finalized``, ...)."""
        return self._state_machine.current_state[1]

    # rclpy's transition callbacks
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        result = self._run("configure", self.configure_node)
        return result if result != TransitionCallbackReturn.SUCCESS else super().on_configure(state)

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        result = super().on_activate(state)  # activates the lifecycle publishers
        if result != TransitionCallbackReturn.SUCCESS:
            return result
        result = self._run("activate", self.activate_node)
        if result == TransitionCallbackReturn.SUCCESS:
            self._apply_thread_priority()
        return result

    def _apply_thread_priority(self) -> None:
        """``thread_priority`` for the whole process, once (a later activation finds it applied)."""
        if self._priority_tried or self.thread_priority == 0:
            return
        self._priority_tried = True
        refused = realtime.apply_thread_priority(self.thread_priority)
        if refused is not None:
            self.get_logger().warning(refused)
            return
        self.realtime_applied = True
        self.get_logger().info(f"every thread under SCHED_FIFO at priority {self.thread_priority}")

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        result = self._run("deactivate", self.deactivate_node)
        if result != TransitionCallbackReturn.SUCCESS:
            return result
        return super().on_deactivate(state)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        result = self._run("cleanup", self.cleanup_node)
        return result if result != TransitionCallbackReturn.SUCCESS else super().on_cleanup(state)

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        if state.label == ACTIVE:  # shutting down from active: deactivate first (zero thrust goes out)
            self._run("deactivate", self.deactivate_node)
        result = self._run("shutdown", self.shutdown_node)
        return result if result != TransitionCallbackReturn.SUCCESS else super().on_shutdown(state)

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.get_logger().error(f"lifecycle error while {state.label}: {self.last_error}")
        return TransitionCallbackReturn.SUCCESS  # back to unconfigured

    def _run(self, name: str, hook: Callable[[], None]) -> TransitionCallbackReturn:
        try:
            hook()
        except (ValueError, ParameterException) as err:
            self.last_error = f"{err}"
            self.get_logger().error(f"{name} refused: {err}")
            return TransitionCallbackReturn.FAILURE
        except Exception as err:  # noqa: BLE001 - reported, and the state machine's error path taken
            self.last_error = f"{type(err).__name__}: {err}"
            self.get_logger().error(f"{name} failed: {self.last_error}")
            return TransitionCallbackReturn.ERROR
        self.last_error = ""
        return TransitionCallbackReturn.SUCCESS


class LifecycleClient:
    """Drives the transitions of the managed node ``target`` (its fully qualified name, e.g.
    ``/falcon/lmpc_tracker``) from ``node``.

    ``spin=True``: each call spins ``node`` itself until the answer (a script's own node, not spun
    elsewhere; ``executor``: spin with that executor, e.g. the one of a node on its own Context, as
    ``processes.GraphProbe``'s); ``spin=False`` (default): ``node`` is spun by an executor in another
    thread and the call waits for the answer. Each call raises :class:`LifecycleError` naming the node
    and the transition when the service does not appear or answer within ``timeout`` [s], or the
    transition is refused. ``alive``: whether the target's process still runs (e.g.
    ``NodeProcess.alive``); every wait then ends within :data:`ALIVE_POLL_S` of its exit, with a
    LifecycleError saying so, instead of running out the whole ``timeout`` on a node that is gone."""

    def __init__(self, node, target: str, *, spin: bool = False, timeout: float = 10.0,
                 executor=None, alive: Callable[[], bool] | None = None) -> None:
        self.node = node
        self.alive = alive
        self.executor = executor
        self.target = target.rstrip("/")
        self.spin = spin
        self.timeout = timeout
        self.lost_answers = 0  # transitions judged by their event or the state reached (answer lost)
        self.asked_again = 0  # transition requests sent again (the node still in the start state)
        self._change = node.create_client(ChangeState, f"{self.target}/change_state")
        self._get = node.create_client(GetState, f"{self.target}/get_state")
        # (serial, start, goal state labels) of the target's latest transition events, in order
        self._events: deque[tuple[int, str, str]] = deque(maxlen=64)
        self._event_serial = 0
        self._events_lock = threading.Lock()
        self._event_sub = node.create_subscription(TransitionEvent, f"{self.target}/transition_event",
                                                   self._on_event, 10)
        self._match_waited = False  # the event reader's match waited for once (matched or not)

    def _on_event(self, msg) -> None:
        with self._events_lock:
            self._events.append((self._event_serial, msg.start_state.label, msg.goal_state.label))
            self._event_serial += 1

    def state(self) -> str:
        """The target's current state label (asked again every STATE_RETRY_S until ``timeout``)."""
        deadline = time.monotonic() + self.timeout
        while True:
            wait = min(STATE_RETRY_S, max(deadline - time.monotonic(), 0.0))
            try:
                return self._call(self._get, GetState.Request(), "get_state", wait).current_state.label
            except LifecycleError:
                if time.monotonic() >= deadline or (self.alive is not None and not self.alive()):
                    raise

    def transition(self, label: str) -> str:
        """Ask for the transition ``label`` (one of :data:`TRANSITIONS`); the state reached."""
        request = self._request(label)

        def answer():
            mark = self._event_mark()
            return self._transition_answer(self._ask(request, label), request, label, mark)
        return self._settle(label, answer)

    def begin(self, label: str) -> Callable[[], str]:
        """Ask for the transition ``label`` now and return the wait for its answer: calling it returns
        the state reached or raises :class:`LifecycleError` exactly as :meth:`transition` does. Several
        nodes' transitions run at once when all are begun before any is waited for (a script's
        bring-up; with ``spin``, waiting for one answer spins the node, which takes in the others')."""
        request = self._request(label)
        mark = self._event_mark()
        try:
            sent = self._ask(request, label)
        except LifecycleError as err:  # no service: raised by the wait, as transition() would
            failed = err

            def answer():
                raise failed
        else:
            def answer():
                return self._transition_answer(sent, request, label, mark)
        return lambda: self._settle(label, answer)

    @staticmethod
    def _request(label: str) -> ChangeState.Request:
        if label not in TRANSITIONS:
            raise ValueError(f"transition must be one of {', '.join(TRANSITIONS)}, got {label!r}")
        return ChangeState.Request(transition=Transition(label=label))

    def _settle(self, label: str, answer: Callable[[], ChangeState.Response]) -> str:
        """The state reached by the transition ``label`` whose response ``answer()`` waits for."""
        try:
            response = answer()
        except LifecycleError:
            # Not answered: its response may have been lost, so ask where the node is.
            if self.state() == GOAL_STATE[label]:
                return GOAL_STATE[label]
            raise
        if not response.success:
            raise LifecycleError(f"{self.target}: {label} refused or failed (now {self._state_now()})")
        return self.state()

    def configure(self) -> str:
        return self.transition("configure")

    def activate(self) -> str:
        return self.transition("activate")

    def deactivate(self) -> str:
        return self.transition("deactivate")

    def cleanup(self) -> str:
        return self.transition("cleanup")

    def shutdown(self) -> str:
        return self.transition("shutdown")

    def bring_up(self) -> str:
        """configure then activate, from unconfigured (or only activate from inactive)."""
        if self.state() == UNCONFIGURED:
            self.configure()
        return self.activate() if self.state() == INACTIVE else self.state()

    def _state_now(self) -> str:
        """The state for a message: one short ask (a node that refused may be exiting), else 'unknown'."""
        try:
            return self._call(self._get, GetState.Request(), "get_state", STATE_RETRY_S).current_state.label
        except LifecycleError:
            return "unknown"

    def close(self) -> None:
        self.node.destroy_client(self._change)
        self.node.destroy_client(self._get)
        self.node.destroy_subscription(self._event_sub)

    def _call(self, client, request, what: str, timeout: float | None = None):
        return self._answer(self._send(client, request, what), what, timeout)

    def _send(self, client, request, what: str):
        """(client, future) of ``request`` once the service is there."""
        self._await_service(client, what)
        return client, client.call_async(request)

    def _await_service(self, client, what: str) -> None:
        if not self._wait(lambda: client.wait_for_service(timeout_sec=self._slice(self.timeout)),
                          self.timeout):
            raise LifecycleError(f"{self.target}: no lifecycle service for {what} within {self.timeout:g} s "
                                 f"(not a managed node, or not running){self._gone()}")

    def _ask(self, request, label: str):
        """Send the transition ``request`` once the service is there and the event reader has matched
        the target's event writer, or (the first time only) STATE_RETRY_S have passed: then its event
        may be lost, and the wait relies on the answer or the state."""
        self._await_service(self._change, label)
        deadline = time.monotonic() + STATE_RETRY_S
        while (not self._match_waited and self._event_sub.get_publisher_count() < 1
               and time.monotonic() < deadline):
            time.sleep(MATCH_POLL_S)
        self._match_waited = True
        return self._change, self._change.call_async(request)

    @staticmethod
    def _forget(sent) -> None:
        """Drop the pending request ``sent`` (from :meth:`_send`): a late answer to it is ignored."""
        client, future = sent
        client.remove_pending_request(future)

    def _event_mark(self) -> int:
        """The serial the next transition event will have."""
        with self._events_lock:
            return self._event_serial

    def _event_outcome(self, label: str, mark: int) -> bool | None:
        """Whether the transition ``label`` asked at event ``mark`` reached its goal state, by the
        target's transition event out of its transition state; None before that event."""
        with self._events_lock:
            events = [(start, goal) for serial, start, goal in self._events if serial >= mark]
        for start, goal in events:
            if start == TRANSITION_STATE[label]:
                return goal == GOAL_STATE[label]
        return None

    def _transition_answer(self, sent, request, label: str, mark: int) -> ChangeState.Response:
        """The answer to the transition ``label`` ``sent`` (its events from ``mark`` on), waited for at
        most ``timeout``: in slices of STATE_RETRY_S. Its answer can be lost (see STATE_RETRY_S): after
        each slice the target's transition event out of the transition state says how it ended, and
        without one a node in the goal state has done it. A node still in a start state of the
        transition has not received the request, or has refused it and both its answer and its event
        were lost: ``request`` is sent again, which gets the answer in both cases (a node that refused
        runs its configure hook once more and refuses again). A configure may take the whole
        ``timeout`` (a solver compiled on a cold cache); a node busy in it is in the transition state,
        or does not answer get_state, and is not asked again."""
        deadline = time.monotonic() + self.timeout
        again = False
        while True:
            remaining = max(deadline - time.monotonic(), 0.0)
            try:
                response = self._answer(sent, label, min(STATE_RETRY_S, remaining), give_up=False)
            except _NotYet:
                pass
            else:
                if not response.success and again and self._state_now() == GOAL_STATE[label]:
                    # the first request did it after all: the repeat, asked in the goal state, was refused
                    response = ChangeState.Response(success=True)
                return response
            done = self._event_outcome(label, mark)
            now = self._state_now() if done is None else None
            if now == GOAL_STATE[label]:
                done = True
            if done is not None or remaining <= STATE_RETRY_S:
                self._forget(sent)
                if done is None:
                    raise LifecycleError(f"{self.target}: {label} not answered within {self.timeout:g} s"
                                         f"{self._gone()}")
                self.lost_answers += 1
                return ChangeState.Response(success=done)
            if now in START_STATES[label]:
                self._forget(sent)
                sent = self._ask(request, label)
                again = True
                self.asked_again += 1

    def _answer(self, sent, what: str, timeout: float | None = None, give_up: bool = True):
        """The response to ``sent`` (from :meth:`_send`), waited for at most ``timeout`` [s];
        ``give_up`` False: :class:`_NotYet` after the timeout, the request still pending."""
        timeout = self.timeout if timeout is None else timeout
        future = sent[1]
        done = threading.Event()
        future.add_done_callback(lambda _: done.set())

        def answered() -> bool:
            if self.spin:
                rclpy.spin_until_future_complete(self.node, future, executor=self.executor,
                                                 timeout_sec=self._slice(timeout))
            elif not future.done():  # begun earlier: its answer may be in already
                done.wait(self._slice(timeout))
            return future.done()

        if not self._wait(answered, timeout) or future.result() is None:
            if not give_up and (self.alive is None or self.alive()):
                raise _NotYet
            self._forget(sent)
            raise LifecycleError(f"{self.target}: {what} not answered within {timeout:g} s{self._gone()}")
        return future.result()

    def _slice(self, timeout: float) -> float:
        return timeout if self.alive is None else min(timeout, ALIVE_POLL_S)

    def _wait(self, attempt: Callable[[], bool], timeout: float) -> bool:
        """Repeat ``attempt`` (each waits at most ``_slice``) until it succeeds, ``timeout`` [s] pass or
        the target's process is gone."""
        deadline = time.monotonic() + timeout
        while True:
            if attempt():
                return True
            if time.monotonic() >= deadline or (self.alive is not None and not self.alive()):
                return False

    def _gone(self) -> str:
        return "" if self.alive is None or self.alive() else " (its process has exited)"
