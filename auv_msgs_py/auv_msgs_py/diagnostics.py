"""diagnostic_msgs helpers: every node reports its state on /diagnostics, the ROS convention."""

from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

OK, WARN, ERROR, STALE = (DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR,
                          DiagnosticStatus.STALE)


def _text(value) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


def diagnostic_array(node, level: int, message: str, values: dict, stamp=None,
                     part: str = "") -> DiagnosticArray:
    """One DiagnosticArray with one status named after ``node`` (``<node>/<part>`` for a part of it,
    e.g. its inputs) carrying ``values`` as key/values."""
    name = node.get_fully_qualified_name()
    status = DiagnosticStatus(
        level=level,
        name=f"{name}/{part}" if part else name,
        message=message,
        hardware_id="auv-mpc",
        values=[KeyValue(key=k, value=_text(v)) for k, v in values.items()],
    )
    array = DiagnosticArray(status=[status])
    array.header.stamp = stamp if stamp is not None else node.get_clock().now().to_msg()
    return array


def input_status(node, inputs) -> DiagnosticArray:
    """The node's input status (``<node>/inputs``, see ``auv_msgs_py.inbox.Inputs.status``): per topic
    accepted, rejected (count, rate, by field), its publishers and source; ERROR while a control topic
    has a second publisher, naming it."""
    level, message, values = inputs.status()
    return diagnostic_array(node, level, message, values, part="inputs")


def publisher(node):
    """The node's /diagnostics publisher (the topic and QoS diagnostic_updater uses)."""
    from . import topics

    return node.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, topics.DIAGNOSTICS_QOS)
