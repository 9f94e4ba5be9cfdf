"""Test support shared by the DDS tests that talk to nodes themselves: client nodes on a private
context spun by one executor thread, and a service call that waits for its answer (an event, never a
sleep)."""

from __future__ import annotations

import contextlib
import threading

import rclpy
from rcl_interfaces.srv import SetParameters
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions

CALL_TIMEOUT_S = 30.0  # [s] a wait that fails only when the answer does not come


@contextlib.contextmanager
def client_nodes(domain_id: int, *names: str, spin: bool = True, setup=None):
    """Nodes ``names`` on one fresh context on ``domain_id``; yields them as a list. ``setup(nodes)``
    runs before spinning starts (subscriptions made there miss nothing the executor would deliver);
    with ``spin`` one executor thread spins them all until the block ends."""
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id, signal_handler_options=SignalHandlerOptions.NO)
    nodes = [rclpy.create_node(name, context=context) for name in names]
    if setup is not None:
        setup(nodes)
    executor = thread = None
    if spin:
        executor = SingleThreadedExecutor(context=context)
        for node in nodes:
            executor.add_node(node)
        thread = threading.Thread(target=executor.spin, daemon=True)
        thread.start()
    try:
        yield nodes
    finally:
        if executor is not None:
            executor.shutdown()
            thread.join(timeout=5.0)
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown(context=context)


def call(node, service_type, service: str, request, timeout: float = CALL_TIMEOUT_S):
    """Call ``service`` from ``node`` (spun elsewhere) and return the response; fails the test, naming
    the service, when it is not offered or does not answer within ``timeout`` [s]."""
    cli = node.create_client(service_type, service)
    try:
        assert cli.wait_for_service(timeout_sec=timeout), f"{service}: not available"
        future = cli.call_async(request)
        done = threading.Event()
        future.add_done_callback(lambda _: done.set())
        assert done.wait(timeout), f"{service}: no answer"
        return future.result()
    finally:
        node.destroy_client(cli)


def set_parameters(node, target: str, *pairs, timeout: float = CALL_TIMEOUT_S) -> list:
    """``ros2 param set`` of (name, value) ``pairs`` on node ``target`` (its full name); the
    SetParameters results, one per pair."""
    request = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()
                                                for name, value in pairs])
    return call(node, SetParameters, f"{target}/set_parameters", request, timeout).results
