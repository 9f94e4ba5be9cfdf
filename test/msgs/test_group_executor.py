"""auv_msgs_py.executor.GroupExecutor, in process on a private domain: what the nodes rely on from their
executor (groups in parallel, one callback at a time per group, services and lifecycle answered,
entities made while spinning served, callback errors raised where the node decides, a clean stop)."""

from __future__ import annotations

import threading
import time

import pytest
import rclpy
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from rclpy.signals import SignalHandlerOptions
from ros_client import call, client_nodes, set_parameters
from std_msgs.msg import String

from auv_msgs_py.executor import GroupExecutor

WAIT_S = 10.0  # [s] a wait that fails only when the event does not come


class Spun:
    """A node on its own context, spun by a GroupExecutor in a thread as node_runtime spins it."""

    def __init__(self, domain_id: int, make_node):
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id, signal_handler_options=SignalHandlerOptions.NO)
        self.node = make_node(self.context)
        self.executor = GroupExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.errors: list[BaseException] = []
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self):
        while not self._stop.is_set():
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except Exception as err:  # a callback's, raised here as node_runtime expects
                self.errors.append(err)

    def close(self):
        self._stop.set()
        self.thread.join(WAIT_S)
        self.executor.shutdown(timeout_sec=WAIT_S)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture
def domain():
    from domain_coordinator import domain_id

    with domain_id() as did:
        yield did


@pytest.fixture
def spun(domain):
    made = []

    def _spun(make_node):
        made.append(Spun(domain, make_node))
        return made[-1]

    yield _spun
    for s in made:
        s.close()


def test_groups_run_in_parallel_while_a_group_runs_one_callback_at_a_time(spun):
    # Group A: a guard whose callback blocks until released, and a timer of the same group. Group B: a
    # timer that must run while A is blocked (the control step and the watchdog never wait for each other).
    state = {"active_a": 0, "max_a": 0, "b_runs_while_a_blocked": 0}
    lock = threading.Lock()
    a_blocked, b_ran, release = threading.Event(), threading.Event(), threading.Event()

    def enter_a():
        with lock:
            state["active_a"] += 1
            state["max_a"] = max(state["max_a"], state["active_a"])

    def leave_a():
        with lock:
            state["active_a"] -= 1

    def blocking_guard():
        enter_a()
        a_blocked.set()
        release.wait(WAIT_S)
        leave_a()

    def a_timer():
        enter_a()
        leave_a()

    def b_timer():
        if a_blocked.is_set() and not release.is_set():
            state["b_runs_while_a_blocked"] += 1
            b_ran.set()

    def make(context):
        node = rclpy.create_node("group_test", context=context)
        a, b = MutuallyExclusiveCallbackGroup(), MutuallyExclusiveCallbackGroup()
        node.guard = node.create_guard_condition(blocking_guard, callback_group=a)
        node.create_timer(0.01, a_timer, callback_group=a)
        node.create_timer(0.01, b_timer, callback_group=b)
        return node

    s = spun(make)
    s.node.guard.trigger()
    assert a_blocked.wait(WAIT_S), "group A's guard callback never ran"
    assert b_ran.wait(WAIT_S), "group B's timer did not run while group A was busy"
    release.set()
    assert state["max_a"] == 1, "two callbacks of one mutually exclusive group overlapped"
    assert not s.errors


class Managed(LifecycleNode):
    def __init__(self, context):
        super().__init__("managed_test", context=context)
        self.declare_parameter("gain", 1.0)
        self.configured = threading.Event()

    def on_configure(self, state):
        self.configured.set()
        return TransitionCallbackReturn.SUCCESS


def test_lifecycle_and_parameter_services_are_answered(spun, domain):
    # rclpy's C++ EventsExecutor did not answer get_state: a managed mission could not start with it.
    s = spun(Managed)
    with client_nodes(domain, "client") as (client,):
        assert call(client, GetState, "/managed_test/get_state", GetState.Request()).current_state.label \
            == "unconfigured"
        request = ChangeState.Request()
        request.transition.id = Transition.TRANSITION_CONFIGURE
        assert call(client, ChangeState, "/managed_test/change_state", request).success
        assert s.node.configured.is_set()
        assert call(client, GetState, "/managed_test/get_state", GetState.Request()).current_state.label \
            == "inactive"
        assert set_parameters(client, "/managed_test", ("gain", 2.5))[0].successful
        assert s.node.get_parameter("gain").value == 2.5


def test_a_subscription_made_while_spinning_is_served(spun, domain):
    s = spun(lambda context: rclpy.create_node("late_sub", context=context))
    got = threading.Event()
    received = []

    def on_msg(msg):
        received.append(msg.data)
        got.set()

    s.node.create_subscription(String, "chatter", on_msg, 10)  # after spinning started
    with client_nodes(domain, "talker") as (talker,):
        pub = talker.create_publisher(String, "chatter", 10)
        # Publish until it arrives: discovery of the late subscription takes a moment.
        for _ in range(int(WAIT_S / 0.05)):
            pub.publish(String(data="hello"))
            if got.wait(0.05):
                break
    assert received and received[0] == "hello"


def test_a_callback_error_reaches_the_spinning_thread_and_the_group_goes_on(spun):
    ran_after = threading.Event()
    calls = []

    def flaky():
        calls.append(1)
        if len(calls) == 1:
            raise ValueError("first call fails")
        ran_after.set()

    def make(context):
        node = rclpy.create_node("error_test", context=context)
        node.guard = node.create_guard_condition(flaky)
        return node

    s = spun(make)
    s.node.guard.trigger()
    s.node.guard.trigger()
    for _ in range(int(WAIT_S / 0.05)):
        if ran_after.wait(0.05):
            break
        s.node.guard.trigger()
    assert ran_after.is_set(), "the group stopped after its callback raised"
    assert [type(e).__name__ for e in s.errors][:1] == ["ValueError"]
    assert "first call fails" in str(s.errors[0])


def test_shutdown_waits_for_the_running_callback(domain):
    started, release = threading.Event(), threading.Event()
    order: list[str] = []

    def slow():
        started.set()
        release.wait(WAIT_S)
        order.append("callback finished")

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("shutdown_test", context=context)
    guard = node.create_guard_condition(slow)
    executor = GroupExecutor(context=context)
    executor.add_node(node)
    try:
        executor.spin_once(timeout_sec=0)  # starts the group threads
    except Exception:
        pass
    guard.trigger()
    assert started.wait(WAIT_S)

    # A short stop cannot finish while the callback runs, and says so; a patient one waits for it.
    assert executor.shutdown(timeout_sec=0.2) is False
    release.set()
    assert executor.shutdown(timeout_sec=WAIT_S) is True
    order.append("shutdown returned")
    node.destroy_node()
    rclpy.try_shutdown(context=context)
    assert order == ["callback finished", "shutdown returned"]


def test_spin_until_future_complete_returns_when_the_answer_comes(spun, domain):
    # rclpy.spin_until_future_complete(node, future, executor=...) as LifecycleClient(spin=True) uses it:
    # without a timeout it must return once the future is done (not wait for an error that never comes),
    # with one it must not wait out the whole timeout after the answer.
    s = spun(Managed)
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("future_client", context=context)
    executor = GroupExecutor(context=context)
    executor.add_node(node)
    try:
        client = node.create_client(GetState, "/managed_test/get_state")
        assert client.wait_for_service(timeout_sec=WAIT_S)
        # Answered once first: a service is "available" when its request reader matched, but its
        # response writer may not have matched this client yet (discovery is not symmetric), and a
        # request sent then is answered to nobody: a wait without a timeout would never end (seen
        # under load when this test ran after test_inbox.py).
        for _ in range(10):
            first = client.call_async(GetState.Request())
            rclpy.spin_until_future_complete(node, first, executor=executor, timeout_sec=1.0)
            if first.done():
                break
        assert first.done(), "the service never answered"
        for timeout in (None, WAIT_S):
            future = client.call_async(GetState.Request())
            finished = threading.Event()

            def wait(future=future, timeout=timeout, finished=finished):
                rclpy.spin_until_future_complete(node, future, executor=executor, timeout_sec=timeout)
                finished.set()

            waiter = threading.Thread(target=wait, daemon=True)
            waiter.start()
            assert finished.wait(WAIT_S), f"spin_until_future_complete (timeout {timeout}) never returned"
            assert future.done() and future.result().current_state.label == "unconfigured"
    finally:
        executor.shutdown(timeout_sec=WAIT_S)
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    assert not s.errors


def _with_control_loop(name: str):
    """A Spun factory: a bare node with a node_runtime.ControlLoop in a group of its own (``node.loop``)."""
    from auv_msgs_py.node_runtime import ControlLoop

    def make(context):
        node = rclpy.create_node(name, context=context)
        node.loop = ControlLoop(node, MutuallyExclusiveCallbackGroup())
        return node

    return make


def test_the_control_loop_runs_idle_housekeeping_only_in_a_pause(domain):
    """node_runtime.ControlLoop: a call queued with post_idle (a new source's log line) waits until no
    posted call (a step's input) is queued, whatever the order they were queued in, and then until the
    loop has run nothing for IDLE_QUIET_S since it was queued: inputs arriving one after the other, as
    one lock-step step's do, all run first."""
    from auv_msgs_py.node_runtime import IDLE_QUIET_S

    ran: list[tuple[str, float, float]] = []  # (name, start, end) [s, monotonic]
    done = threading.Event()
    changed = threading.Condition()

    def note(name: str) -> None:
        start = time.monotonic()
        with changed:
            ran.append((name, start, time.monotonic()))
            changed.notify_all()

    spun = Spun(domain, _with_control_loop("control_loop_test"))
    try:
        loop = spun.node.loop

        posted: list[float] = []

        def first():
            note("first")
            posted.append(time.monotonic())
            loop.post_idle("announce", lambda: (note("idle"), done.set()))
            loop.post("odom", note, "odom")
            loop.post("obstacles", note, "obstacles")

        loop.post("first", first)
        # Inputs that come one after the other, each once the queue was empty again: the housekeeping
        # must wait for them all.
        for k in range(5):
            with changed:
                assert changed.wait_for(lambda k=k: len(ran) >= 3 + k, WAIT_S), ran
            loop.post(("late", k), note, f"late{k}")
        assert done.wait(WAIT_S), ran
        names = [name for name, _, _ in ran]
        assert names[-1] == "idle" and names.count("idle") == 1, names
        assert names[:3] == ["first", "odom", "obstacles"]
        idle_start = ran[-1][1]
        last_end = max(end for name, _, end in ran[:-1])
        assert idle_start - last_end >= IDLE_QUIET_S, (idle_start - last_end, ran)
        assert idle_start - posted[0] >= IDLE_QUIET_S
    finally:
        spun.close()


def test_run_and_wait_runs_in_the_control_thread_and_waits_for_it(domain):
    """node_runtime.ControlLoop.run_and_wait (the planner's warm-up search at configure): the call runs
    in the thread that runs the posted calls, the caller gets control back once it returned, and from
    the control thread itself it runs at once instead of waiting for itself."""
    threads: dict[str, int] = {}

    spun = Spun(domain, _with_control_loop("run_and_wait_test"))
    try:
        loop = spun.node.loop
        step_ran = threading.Event()
        loop.post("step", lambda: (threads.setdefault("step", threading.get_ident()), step_ran.set()))
        assert step_ran.wait(WAIT_S)

        def warm_up():
            time.sleep(0.05)  # a warm-up's work: the caller must not get control back before it is done
            threads["warm_up"] = threading.get_ident()

        assert loop.run_and_wait(warm_up, timeout=WAIT_S)
        assert threads["warm_up"] == threads["step"] != threading.get_ident()

        nested: list[bool] = []
        inner_done = threading.Event()
        loop.post("outer", lambda: (nested.append(loop.run_and_wait(lambda: threads.setdefault(
            "inner", threading.get_ident()), timeout=WAIT_S)), inner_done.set()))
        assert inner_done.wait(WAIT_S)
        assert nested == [True] and threads["inner"] == threads["step"]

        def refuse():
            raise ValueError("warm-up refused")

        with pytest.raises(ValueError, match="warm-up refused"):
            loop.run_and_wait(refuse, timeout=WAIT_S)
        assert loop.exceptions == 0  # the caller's error, not the loop's
    finally:
        spun.close()


def test_idle_housekeeping_runs_within_its_longest_wait_while_the_loop_never_pauses(domain):
    """A lock-step mission steps without a pause until it ends: its new sources are still logged while
    it runs, once IDLE_MAX_WAIT_S has passed, between two of its calls."""
    from auv_msgs_py.node_runtime import IDLE_MAX_WAIT_S, IDLE_QUIET_S

    spun = Spun(domain, _with_control_loop("never_idle_test"))
    done = threading.Event()
    stop = threading.Event()
    calls = [0]
    try:
        loop = spun.node.loop

        def step():  # a step that brings the next one, IDLE_QUIET_S / 4 apart, until told to stop
            calls[0] += 1
            time.sleep(IDLE_QUIET_S / 4)  # the step's own work, not a synchronisation
            if not stop.is_set():
                loop.post("step", step)

        posted = time.monotonic()
        loop.post("step", step)
        loop.post_idle("announce", lambda: done.set())
        assert done.wait(WAIT_S)
        ran_after = time.monotonic() - posted
        steps_before = calls[0]
        stop.set()
        assert ran_after >= IDLE_MAX_WAIT_S
        assert steps_before > IDLE_MAX_WAIT_S / IDLE_QUIET_S  # the loop was stepping all along
    finally:
        stop.set()
        spun.close()


def test_run_and_wait_before_the_node_is_spun_queues_the_call_first_and_does_not_wait(domain):
    """An autostart node configures in its constructor, before any executor spins it: run_and_wait must
    not sit out its timeout there (a fleet's planners did, 10 s each), and the call still runs in the
    control thread, before the inputs posted after it."""
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = _with_control_loop("unspun_test")(context)
        ran: list[tuple[str, int]] = []
        started = time.monotonic()
        warm_up = lambda: ran.append(("warm_up", threading.get_ident()))  # noqa: E731
        assert node.loop.run_and_wait(warm_up, timeout=WAIT_S) is False
        assert time.monotonic() - started < 1.0 and ran == []
        done = threading.Event()
        node.loop.post("odom", lambda: (ran.append(("odom", threading.get_ident())), done.set()))
        executor = GroupExecutor(context=context)
        executor.add_node(node)
        stop = threading.Event()

        def spin():
            while not stop.is_set():
                executor.spin_once(timeout_sec=0.05)

        spinner = threading.Thread(target=spin, daemon=True)
        spinner.start()
        try:
            assert done.wait(WAIT_S)
            assert [name for name, _ in ran] == ["warm_up", "odom"] and ran[0][1] == ran[1][1]
            assert ran[0][1] != threading.get_ident()
        finally:
            stop.set()
            spinner.join(WAIT_S)
            executor.shutdown(timeout_sec=WAIT_S)
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def _intervals_overlap(a: list[tuple[float, float]], b: list[tuple[float, float]]) -> list:
    return [(x, y) for x in a for y in b if x[0] < y[1] and y[0] < x[1]]


def test_an_input_runs_inline_when_the_control_group_is_free_and_never_beside_the_groups_timers(domain):
    """ControlLoop.post(inline=True), an Inbox's delivery: with nothing queued and the control group
    free the call runs at once in the poster's thread (no second thread woken per input), holding the
    group's lock, so it never overlaps the group's own callbacks (a timer here; the simulator's
    lock-step watch and its outcome file were the race a lock-free version had); with a call running
    or queued it waits its turn in the control thread, in the order posted."""
    from auv_msgs_py.node_runtime import ControlLoop

    group = MutuallyExclusiveCallbackGroup()
    timer_runs: list[tuple[float, float]] = []
    posted_runs: list[tuple[float, float]] = []
    where: list[tuple[str, int]] = []

    def make(context):
        node = rclpy.create_node("inline_test", context=context)
        node.loop = ControlLoop(node, group)

        def tick():
            start = time.monotonic()
            time.sleep(0.002)  # the timer's own work
            timer_runs.append((start, time.monotonic()))

        node.create_timer(0.003, tick, callback_group=group)
        return node

    spun = Spun(domain, make)
    try:
        loop = spun.node.loop
        here = threading.get_ident()

        def call(name: str, done: threading.Event | None = None) -> None:
            start = time.monotonic()
            where.append((name, threading.get_ident()))
            time.sleep(0.001)  # the step's own work
            posted_runs.append((start, time.monotonic()))
            if done is not None:
                done.set()

        for k in range(200):
            done = threading.Event()
            loop.post("odom", call, f"odom{k}", done, inline=True)
            assert done.wait(WAIT_S)
        assert len(timer_runs) > 20, timer_runs
        assert _intervals_overlap(timer_runs, posted_runs) == []
        inline_runs = sum(ident == here for _name, ident in where)
        assert 0 < inline_runs <= 200, where  # inline whenever the timer was not running
        # Behind a running call, in order, in the control thread.
        release, started = threading.Event(), threading.Event()
        loop.post("slow", lambda: (started.set(), release.wait(WAIT_S)))
        assert started.wait(WAIT_S)
        where.clear()
        last = threading.Event()
        loop.post("a", call, "a", inline=True)
        loop.post("b", call, "b", last, inline=True)
        assert where == []  # not run here while the group is busy
        release.set()
        assert last.wait(WAIT_S)
        assert [name for name, _ in where] == ["a", "b"]
        assert all(ident != here for _name, ident in where)
        assert spun.errors == [] and loop.exceptions == 0
    finally:
        spun.close()


def test_run_and_wait_from_an_inline_call_runs_at_once(domain):
    """A call run inline in an input's thread may itself ask run_and_wait: it runs at once there, as
    from the control thread, instead of waiting for a control thread it keeps from running."""
    spun = Spun(domain, _with_control_loop("inline_nested_test"))
    try:
        loop = spun.node.loop
        here = threading.get_ident()
        ran: list[tuple[bool, int]] = []
        for _attempt in range(20):  # until one ran inline (the group can be busy finishing a call)
            done = threading.Event()
            started = time.monotonic()
            def outer(done=done):
                ran.append((loop.run_and_wait(lambda: None, timeout=WAIT_S), threading.get_ident()))
                done.set()

            loop.post("outer", outer, inline=True)
            assert done.wait(WAIT_S)
            assert ran[-1][0] is True
            assert time.monotonic() - started < WAIT_S / 2  # not a timed-out wait
            if ran[-1][1] == here:
                break
        assert ran[-1][1] == here, ran
    finally:
        spun.close()


def test_inline_posts_run_in_the_control_thread_under_rclpys_executor(domain):
    """Under rclpy's MultiThreadedExecutor (AUV_EXECUTOR=multithreaded) nothing takes the group's lock,
    so an inline post would exclude nothing: it goes to the control thread as before."""
    from rclpy.executors import MultiThreadedExecutor

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
    node = _with_control_loop("inline_mt_test")(context)
    executor = MultiThreadedExecutor(num_threads=2, context=context)
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    try:
        ran: list[int] = []
        done = threading.Event()
        node.loop.post("odom", lambda: (ran.append(threading.get_ident()), done.set()), inline=True)
        assert done.wait(WAIT_S)
        assert ran[0] != threading.get_ident()
    finally:
        executor.shutdown(timeout_sec=WAIT_S)
        spinner.join(WAIT_S)
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def test_run_in_group_runs_in_that_groups_thread_and_waits_for_it(domain):
    """node_runtime.run_in_group (the planner's warm-up in its input thread): the call runs in the
    thread serving the group, the caller gets control back once it returned and gets its exception;
    before the node is spun it is left for the group's thread and not waited for."""
    from auv_msgs_py.node_runtime import run_in_group

    group = MutuallyExclusiveCallbackGroup()
    threads: dict[str, int] = {}
    sub_ran = threading.Event()

    def make(context):
        node = rclpy.create_node("run_in_group_test", context=context)
        node.create_subscription(String, "run_in_group_probe", lambda _m: (
            threads.setdefault("sub", threading.get_ident()), sub_ran.set()), 10, callback_group=group)
        node.early = run_in_group(node, group, lambda: threads.setdefault("early", threading.get_ident()))
        return node

    spun = Spun(domain, make)
    try:
        assert spun.node.early is False
        pub = spun.node.create_publisher(String, "run_in_group_probe", 10)
        deadline = time.monotonic() + WAIT_S
        while not sub_ran.is_set() and time.monotonic() < deadline:
            pub.publish(String(data="x"))
            sub_ran.wait(0.05)
        assert sub_ran.is_set()

        def warm_up():
            time.sleep(0.05)  # a warm-up's work: the caller must not get control back before it is done
            threads["warm_up"] = threading.get_ident()

        assert run_in_group(spun.node, group, warm_up, timeout=WAIT_S)
        assert threads["warm_up"] == threads["sub"] == threads["early"] != threading.get_ident()

        def refuse():
            raise ValueError("warm-up refused")

        with pytest.raises(ValueError, match="warm-up refused"):
            run_in_group(spun.node, group, refuse, timeout=WAIT_S)
        assert spun.errors == []
    finally:
        spun.close()
