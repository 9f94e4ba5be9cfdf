"""Managed nodes over DDS: a small ManagedNode process (test/peers/managed_peer.py) driven transition by
transition with LifecycleClient, as run_mission and a lifecycle manager would."""

from __future__ import annotations

import os
import resource
import sys
import threading
from pathlib import Path

import pytest
from lifecycle_msgs.srv import ChangeState
from ros_client import client_nodes
from std_msgs.msg import Float64

from auv_msgs_py import topics
from auv_msgs_py.lifecycle import ACTIVE, FINALIZED, INACTIVE, UNCONFIGURED, LifecycleClient, LifecycleError

PEER = Path(__file__).resolve().parents[1] / "peers" / "managed_peer.py"
TIMEOUT_S = 30.0
#: How long "nothing arrives" is watched for: 10 periods of the peer's 20 Hz timer.
QUIET_S = 0.5


class Commands:
    """The values received on ``command``, with a wait for a condition on them."""

    def __init__(self):
        self.values: list[float] = []
        self._changed = threading.Condition()

    def __call__(self, msg):
        with self._changed:
            self.values.append(msg.data)
            self._changed.notify_all()

    def wait_for(self, predicate, timeout=TIMEOUT_S) -> bool:
        with self._changed:
            return self._changed.wait_for(lambda: predicate(self.values), timeout)


@pytest.fixture
def observer(ros_domain):
    """(client node, Commands) on the test's domain, spun by one executor thread."""
    commands = Commands()

    def readers(nodes):
        nodes[0].create_subscription(Float64, "/command", commands, topics.INPUT_QOS)

    with client_nodes(ros_domain, "lifecycle_test", setup=readers) as (node,):
        yield node, commands


@pytest.mark.ros
def test_every_transition_in_turn(launch, observer):
    node, commands = observer
    peer = launch([sys.executable, PEER, "--ros-args", "-p", "autostart:=false", "-p", "gain:=2.5"], "peer")
    client = LifecycleClient(node, "/managed_peer", timeout=TIMEOUT_S)
    assert client.state() == UNCONFIGURED
    assert client.configure() == INACTIVE
    assert client.activate() == ACTIVE
    assert commands.wait_for(lambda v: 2.5 in v), "no command while active"
    assert client.deactivate() == INACTIVE
    assert commands.wait_for(lambda v: v[-1] == 0.0), "no zero command on deactivate"
    settled = len(commands.values)
    assert not commands.wait_for(lambda v: len(v) > settled, timeout=QUIET_S), "published while inactive"
    assert client.cleanup() == UNCONFIGURED
    assert client.configure() == INACTIVE  # configurable again after a cleanup
    assert client.activate() == ACTIVE
    assert commands.wait_for(lambda v: len(v) > settled and v[-1] == 2.5), "not publishing again"
    assert client.shutdown() == FINALIZED
    assert commands.wait_for(lambda v: v[-1] == 0.0), "no zero command on shutdown from active"
    with pytest.raises(LifecycleError, match="/managed_peer: activate refused"):
        client.activate()
    assert peer.alive()
    client.close()


@pytest.mark.ros
def test_a_refused_configure_keeps_the_node_unconfigured(launch, observer):
    node, _ = observer
    launch([sys.executable, PEER, "--ros-args", "-p", "autostart:=false", "-p", "gain:=-1.0"], "peer")
    client = LifecycleClient(node, "/managed_peer", timeout=TIMEOUT_S)
    with pytest.raises(LifecycleError, match="configure refused or failed"):
        client.configure()
    assert client.state() == UNCONFIGURED
    with pytest.raises(ValueError, match="transition must be one of"):
        client.transition("start")


@pytest.mark.ros
def test_transitions_begun_together_each_get_their_own_answer(launch, observer):
    """run_mission's bring-up asks every node before waiting for any (begin): each wait gives that
    node's own outcome, a refusal included, as transition() would."""
    node, commands = observer
    for name, gain in (("good_peer", "2.5"), ("bad_peer", "-1.0")):
        launch([sys.executable, PEER, "--ros-args", "-r", f"__node:={name}", "-p", "autostart:=false",
                "-p", f"gain:={gain}"], name)
    good, bad = (LifecycleClient(node, f"/{name}", timeout=TIMEOUT_S) for name in ("good_peer", "bad_peer"))
    waits = [good.begin("configure"), bad.begin("configure")]
    assert waits[0]() == INACTIVE
    with pytest.raises(LifecycleError, match="/bad_peer: configure refused or failed"):
        waits[1]()
    assert bad.state() == UNCONFIGURED
    assert good.begin("activate")() == ACTIVE
    assert commands.wait_for(lambda v: 2.5 in v), "no command once active"
    with pytest.raises(ValueError, match="transition must be one of"):
        good.begin("start")


@pytest.mark.ros
def test_autostart_brings_the_node_up_alone_and_a_bad_value_stops_it(launch, observer):
    node, commands = observer
    launch([sys.executable, PEER], "peer")
    assert commands.wait_for(lambda v: 1.0 in v), "autostart: no command"
    assert LifecycleClient(node, "/managed_peer", timeout=TIMEOUT_S).state() == ACTIVE
    bad = launch([sys.executable, PEER, "--ros-args", "-r", "__node:=bad_peer", "-p", "gain:=0.0"], "bad")
    assert bad.wait(timeout=TIMEOUT_S) == 2
    assert "bad configuration: configure refused: gain must be > 0, got 0.0" in bad.output()


def test_an_unanswered_request_is_judged_by_the_state_or_asked_again():
    """Fast DDS can drop a service response sent just after discovery: get_state is asked again; a
    transition whose answer was lost is judged by the state reached; a node still in the start state
    (the request lost, or refused with its answer and event lost) is asked again, and a repeat refused
    because the first request did it after all counts as done."""
    from types import SimpleNamespace

    from auv_msgs_py import lifecycle as lc

    calls, lost = [], [True]
    state = [lc.INACTIVE]
    answers: list = []  # the responses that do arrive, one per request sent, in order (None: lost)

    def fake_call(client, request, what, timeout=None):
        calls.append(what)
        if what == "get_state" and lost:
            lost.pop()
            raise lc.LifecycleError("get_state not answered")  # the lost first answer
        return SimpleNamespace(current_state=SimpleNamespace(label=state[0]))

    def fake_answer(sent, what, timeout=None, give_up=True):
        response = sent[1]
        if response is not None:
            return response
        if not give_up:
            raise lc._NotYet
        raise lc.LifecycleError(f"{what} not answered")

    client = lc.LifecycleClient.__new__(lc.LifecycleClient)
    client.target, client.timeout, client._get, client._change, client.alive = "/n", 5.0, None, None, None
    client.lost_answers, client.asked_again, client._events, client._event_serial = 0, 0, [], 0  # no events
    client._events_lock = threading.Lock()
    client._call, client._answer = fake_call, fake_answer
    client._ask = lambda request, what: calls.append(what) or (SimpleNamespace(
        remove_pending_request=lambda future: calls.append("forgotten")), answers.pop(0) if answers else None)
    assert client.state() == lc.INACTIVE and calls == ["get_state", "get_state"]
    calls.clear()
    assert client.transition("configure") == lc.INACTIVE
    # configure asked once; its first slice of waiting ended, the state said inactive: the request is
    # forgotten, and the state read once more for the result
    assert calls == ["configure", "get_state", "forgotten", "get_state"] and client.lost_answers == 1
    calls.clear()

    # still unconfigured after the first slice: asked again, and the repeat's refusal is the answer
    state[0], answers[:] = lc.UNCONFIGURED, [None, ChangeState.Response(success=False)]
    with pytest.raises(lc.LifecycleError, match="/n: configure refused or failed"):
        client.transition("configure")
    assert calls[:5] == ["configure", "get_state", "forgotten", "configure", "get_state"]
    assert client.asked_again == 1 and client.lost_answers == 1
    calls.clear()

    # the repeat refused, but the node is in the goal state: the first request did it
    state_after = iter([lc.INACTIVE, lc.ACTIVE, lc.ACTIVE])
    state[0], answers[:] = lc.INACTIVE, [None, ChangeState.Response(success=False)]

    def moving_call(client_, request, what, timeout=None):
        calls.append(what)
        return SimpleNamespace(current_state=SimpleNamespace(label=next(state_after)))
    client._call = moving_call
    assert client.transition("activate") == lc.ACTIVE
    assert calls == ["activate", "get_state", "forgotten", "activate", "get_state", "get_state"]
    assert client.asked_again == 2
    calls.clear()

    client._call, state[0], answers[:] = fake_call, lc.ACTIVE, []
    client.timeout = 0.0  # the last slice at once: the state not the goal, the answer given up
    with pytest.raises(lc.LifecycleError, match="configure not answered within 0 s"):
        client.transition("configure")  # not inactive afterwards: the error stands, nothing asked again
    assert calls == ["configure", "get_state", "forgotten", "get_state"] and client.asked_again == 2


def test_a_transitions_event_is_found_after_many_earlier_ones():
    """The client keeps the latest 64 events: a long-lived one (a lifecycle manager cycling a node) still
    finds the event of the transition it just asked for, and only that one."""
    from collections import deque
    from types import SimpleNamespace

    from auv_msgs_py import lifecycle as lc

    def event(start, goal):
        return SimpleNamespace(start_state=SimpleNamespace(label=start),
                               goal_state=SimpleNamespace(label=goal))

    client = lc.LifecycleClient.__new__(lc.LifecycleClient)
    client._events, client._event_serial, client._events_lock = deque(maxlen=64), 0, threading.Lock()
    for _ in range(50):  # cycles of configure (refused and done) and cleanup before
        for start, goal in (("unconfigured", "configuring"), ("configuring", "unconfigured"),
                            ("unconfigured", "configuring"), ("configuring", "inactive"),
                            ("inactive", "cleaningup"), ("cleaningup", "unconfigured")):
            client._on_event(event(start, goal))
    mark = client._event_mark()
    assert client._event_outcome("configure", mark) is None  # nothing since the mark
    client._on_event(event("unconfigured", "configuring"))
    assert client._event_outcome("configure", mark) is None  # still configuring
    client._on_event(event("configuring", "unconfigured"))
    assert client._event_outcome("configure", mark) is False  # refused


@pytest.mark.ros
def test_a_target_whose_process_has_exited_ends_the_wait_at_once(observer):
    """run_mission's planner refusing its parameters exits while being configured: the client must say
    so at once, not wait out its whole configure timeout (it once ran past a test's 180 s)."""
    node, _ = observer
    gone = LifecycleClient(node, "/exited_peer", timeout=3600.0, alive=lambda: False)
    raised = []

    def configure():
        try:
            gone.configure()
        except LifecycleError as err:
            raised.append(str(err))

    thread = threading.Thread(target=configure, daemon=True)
    thread.start()
    thread.join(TIMEOUT_S)  # fails only if the wait ran on towards its hour
    assert raised and "its process has exited" in raised[0], raised


def _policies(pid: int) -> set[tuple[int, int]]:
    """{(policy, priority)} over the threads of process ``pid``."""
    out = set()
    for tid in os.listdir(f"/proc/{pid}/task"):
        try:
            out.add((os.sched_getscheduler(int(tid)), os.sched_getparam(int(tid)).sched_priority))
        except ProcessLookupError:
            continue
    return out


@pytest.mark.ros
def test_thread_priority_puts_every_thread_under_sched_fifo_from_activation(launch, observer):
    node, commands = observer
    peer = launch([sys.executable, PEER, "--ros-args", "-p", "autostart:=false", "-p", "thread_priority:=7"],
                  "peer")
    client = LifecycleClient(node, "/managed_peer", timeout=TIMEOUT_S)
    assert client.configure() == INACTIVE
    assert _policies(peer.pid) == {(os.SCHED_OTHER, 0)}, "real-time before activation (the solvers' build)"
    assert client.activate() == ACTIVE
    assert commands.wait_for(lambda v: 1.0 in v), "no command while active"
    allowed = os.geteuid() == 0 or resource.getrlimit(resource.RLIMIT_RTPRIO)[0] >= 7
    if allowed:
        assert _policies(peer.pid) == {(os.SCHED_FIFO, 7)}
    else:  # refused: said once, and the node runs on at normal priority
        assert _policies(peer.pid) == {(os.SCHED_OTHER, 0)}
        assert "thread_priority 7: SCHED_FIFO refused" in peer.output()
    client.close()
    bad = launch([sys.executable, PEER, "--ros-args", "-r", "__node:=bad_peer", "-p", "thread_priority:=100"],
                 "bad")
    assert bad.wait(timeout=TIMEOUT_S) == 2
    assert "thread_priority" in bad.output() and "100" in bad.output()


@pytest.mark.ros
@pytest.mark.parametrize(("event", "reached"), [(True, INACTIVE), (True, UNCONFIGURED), (False, INACTIVE),
                                               (False, UNCONFIGURED)])
def test_a_transition_whose_answer_never_comes_is_judged_by_its_event_or_the_state(ros_domain, event,
                                                                                     reached):
    """A target that configures (or refuses) but whose answer does not arrive (Fast DDS drops one sent
    before the server matched the client's reader; CI saw it twice for a refusal, once with the event
    lost too): the client takes the outcome from the target's transition event, or without one from the
    state reached, within a few seconds instead of waiting out its whole timeout (run_mission's 120 s).
    A refusal with neither (the node still unconfigured) is asked again, and the repeat's answer
    (given at once here) is the outcome."""
    import rclpy
    from lifecycle_msgs.msg import State, TransitionEvent
    from lifecycle_msgs.srv import GetState
    from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
    from rclpy.executors import MultiThreadedExecutor, SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=ros_domain, signal_handler_options=SignalHandlerOptions.NO)
    target = rclpy.create_node("withholding_target", context=context)
    driver = rclpy.create_node("driver", context=context)
    label, release, asked = ["unconfigured"], threading.Event(), []
    events = target.create_publisher(TransitionEvent, "~/transition_event", 10)

    def change_state(request, response):
        asked.append(request.transition.label)
        if len(asked) > 1:  # asked again: answered at once
            response.success = label[0] == UNCONFIGURED and reached == INACTIVE
            return response
        label[0] = reached  # configured, or refused ...
        if event:
            # the client's reader, made with the client, matched before the event goes out (bounded)
            tries = int(TIMEOUT_S / 0.01)
            while events.get_subscription_count() < 1 and tries > 0 and not release.wait(0.01):
                tries -= 1
            events.publish(TransitionEvent(start_state=State(label="configuring"),
                                           goal_state=State(label=reached)))
        release.wait(TIMEOUT_S)  # ... and the answer held back until the client has decided
        response.success = reached == INACTIVE
        return response

    def get_state(request, response):
        response.current_state = State(label=label[0])
        return response

    target.create_service(ChangeState, "~/change_state", change_state,
                          callback_group=ReentrantCallbackGroup())
    target.create_service(GetState, "~/get_state", get_state, callback_group=MutuallyExclusiveCallbackGroup())
    executor = MultiThreadedExecutor(num_threads=3, context=context)
    executor.add_node(target)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    outcome = []
    try:
        client = LifecycleClient(driver, "/withholding_target", spin=True, timeout=3600.0,
                                 executor=SingleThreadedExecutor(context=context))

        def configure():
            try:
                outcome.append(client.configure())
            except LifecycleError as err:
                outcome.append(str(err))

        waiter = threading.Thread(target=configure, daemon=True)
        waiter.start()
        waiter.join(TIMEOUT_S)  # fails only if the wait ran on towards its hour
        expected = INACTIVE if reached == INACTIVE else "/withholding_target: configure refused or failed"
        assert len(outcome) == 1 and outcome[0].startswith(expected), outcome
        again = not event and reached == UNCONFIGURED
        assert (client.lost_answers, client.asked_again) == ((0, 1) if again else (1, 0)), asked
        assert asked == ["configure"] * (1 + again)
    finally:
        release.set()
        executor.shutdown()
        # rclpy's shutdown does not wait for its worker threads: the withheld answer is sent before the
        # target is destroyed (as node_runtime does)
        executor._executor.shutdown(wait=True)
        spinner.join(timeout=5.0)
        target.destroy_node()
        driver.destroy_node()
        rclpy.try_shutdown(context=context)
