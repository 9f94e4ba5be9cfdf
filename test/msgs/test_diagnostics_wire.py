"""The per-step own status as bytes (diagnostics.OwnStatusWire): a subscriber gets exactly the
DiagnosticArray ``own_status`` builds, for every naming, level, message and kind of value."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.serialization import deserialize_message, serialize_message

from auv_msgs_py import diagnostics as diag

NOW = Time(sec=3, nanosec=5)


def node(name="empc_planner", namespace="/falcon", now=NOW):
    fqn = f"{namespace.rstrip('/')}/{name}"
    clock = SimpleNamespace(now=lambda: SimpleNamespace(to_msg=lambda: now))
    return SimpleNamespace(get_fully_qualified_name=lambda: fqn, get_namespace=lambda: namespace,
                           get_clock=lambda: clock)


def received(data: bytes) -> DiagnosticArray:
    return deserialize_message(data, DiagnosticArray)


@pytest.mark.parametrize("naming", ["task", "legacy"])
def test_same_status_as_own_status_for_any_values(naming):
    rng = np.random.default_rng(7)
    n = node()
    stream = diag.OwnStatusWire(n, "planning", naming, "falcon-1")
    texts = ["", "a", "ab", "abc", "abcd", "κ hazard ≥ 0.5", "cause=initial,sequence_exhausted=3"]
    for step in range(60):
        values = {}
        for k in range(int(rng.integers(0, 40))):
            kind = k % 5
            values[f"key_{k}" * int(rng.integers(1, 3))] = (
                float(rng.normal(0.0, 1e3)) if kind == 0 else int(rng.integers(-5, 10**6)) if kind == 1
                else bool(k % 2) if kind == 2 else texts[int(rng.integers(len(texts)))] if kind == 3
                else math.inf)
        level = (diag.OK, diag.WARN, diag.ERROR, diag.STALE)[step % 4]
        message = texts[step % len(texts)]
        stamp = Time(sec=int(rng.integers(0, 2**31 - 1)), nanosec=int(rng.integers(0, 10**9)))
        data = stream.serialized(level, message, values, stamp)
        usual = serialize_message(diag.own_status(n, level, message, values, "planning", naming, "falcon-1",
                                                  stamp))
        assert len(data) == len(usual)
        assert received(data) == deserialize_message(usual, DiagnosticArray)


def test_stamp_from_the_node_clock_when_none_and_names_as_configured():
    got = received(diag.OwnStatusWire(node(), "tracking", "task").serialized(diag.WARN, "coasting",
                                                                            {"t": 1.25}))
    assert got.header.stamp == Time(sec=3, nanosec=5)
    (status,) = got.status
    assert (status.name, status.level, status.message, status.hardware_id) == (
        "falcon/empc_planner: tracking", diag.WARN, "coasting", diag.DEFAULT_HARDWARE_ID)
    assert [(kv.key, kv.value) for kv in status.values] == [("t", "1.25")]
    legacy = received(diag.OwnStatusWire(node(), "tracking", "legacy").serialized(diag.OK, "", {}))
    assert legacy.status[0].name == "/falcon/empc_planner"


def test_a_level_that_is_not_one_byte_is_refused():
    with pytest.raises(ValueError, match="one byte"):
        diag.OwnStatusWire(node(), "planning", "task").serialized(b"\x00\x01", "", {}, Time())


def test_a_kept_value_is_re_encoded_when_it_changes_value_or_type():
    n = node()
    stream = diag.OwnStatusWire(n, "planning", "task")
    for value in (1, True, 1.0, "1", 1, math.nan, math.nan, np.float64(2.5), 2.5, ""):
        for extra in ({}, {"last": ""}, {"last": "x"}):
            values = {"v": value, "steps": 3, **extra}
            data = stream.serialized(diag.OK, "running", values, NOW)
            usual = serialize_message(diag.own_status(n, diag.OK, "running", values, "planning", "task",
                                                      stamp=NOW))
            assert len(data) == len(usual)
            got = received(data).status[0].values
            assert [(kv.key, kv.value) for kv in got] == [(k, diag._text(v)) for k, v in values.items()]
