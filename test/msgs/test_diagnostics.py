"""Diagnostics naming (auv_msgs_py.diagnostics): both status-name forms parsed alike, the vehicle as
hardware_id, a bounded publishing rate; scripts/attack.py reads either form."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from auv_msgs_py import diagnostics as diag

ROOT = Path(__file__).resolve().parents[2]


def fake_node(name="lmpc_tracker", namespace="/falcon"):
    fqn = f"{namespace.rstrip('/')}/{name}"
    clock = SimpleNamespace(now=lambda: SimpleNamespace(to_msg=lambda: None))
    return SimpleNamespace(get_fully_qualified_name=lambda: fqn, get_namespace=lambda: namespace,
                           get_clock=lambda: clock)


@pytest.mark.parametrize(("name", "owner"), [
    ("falcon/lmpc_tracker: inputs", ("falcon/lmpc_tracker", "inputs")),
    ("/falcon/lmpc_tracker/inputs", ("falcon/lmpc_tracker", "inputs")),
    ("/falcon/lmpc_tracker", ("falcon/lmpc_tracker", "")),
    ("lmpc_tracker: tracking", ("lmpc_tracker", "tracking")),
    ("/auv_sim", ("auv_sim", "")),
    ("/auv_sim/inputs", ("auv_sim", "inputs")),
])
def test_status_owner_parses_both_forms(name, owner):
    assert diag.status_owner(name) == owner
    assert diag.status_namespace(name) == ("/falcon" if "falcon" in name else "")


def test_status_name_is_node_colon_task_and_round_trips():
    node = fake_node()
    assert diag.status_name(node, "tracking") == "falcon/lmpc_tracker: tracking"
    assert diag.status_owner(diag.status_name(node, "inputs")) == ("falcon/lmpc_tracker", "inputs")
    with pytest.raises(ValueError, match="task"):
        diag.status_name(node, "")


def test_hardware_id_is_the_vehicle():
    assert diag.hardware_id(fake_node()) == "falcon"
    assert diag.hardware_id(fake_node(namespace="/")) == diag.DEFAULT_HARDWARE_ID == "auv-mpc"
    assert diag.hardware_id(fake_node(), "falcon-07") == "falcon-07"


def test_diagnostic_array_legacy_by_default_task_form_when_asked():
    node = fake_node()
    legacy = diag.diagnostic_array(node, diag.OK, "ok", {"a": 1.5}, stamp=None, part="inputs")
    assert legacy.status[0].name == "/falcon/lmpc_tracker/inputs"
    assert legacy.status[0].hardware_id == "auv-mpc"
    task = diag.diagnostic_array(node, diag.WARN, "slow", {"a": 1.5}, task="tracking",
                                 hardware=diag.hardware_id(node))
    assert (task.status[0].name, task.status[0].hardware_id) == ("falcon/lmpc_tracker: tracking", "falcon")


def test_rate_is_bounded_and_a_level_change_goes_out_at_once():
    rate = diag.DiagnosticsRate(1.0)
    sent = [t for t in (0.0, 0.2, 0.4, 0.9, 1.0, 1.2, 2.1) if rate.due(t, diag.OK)]
    assert sent == [0.0, 1.0, 2.1]
    assert rate.due(2.2, diag.ERROR)  # a fault at once
    assert not rate.due(2.3, diag.ERROR)
    every = diag.DiagnosticsRate(0.0)
    assert all(every.due(t * 0.01, diag.OK) for t in range(10))


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"period": -1.0}, "period"), ({"period": 1e9}, "period"), ({"naming": "fqn"}, "naming"),
    ({"hardware_id": 3}, "hardware_id")])
def test_params_validated_naming_the_field(kwargs, field):
    with pytest.raises(ValueError, match=f"DiagnosticsParams.{field}"):
        diag.DiagnosticsParams(**kwargs)


def _status(name, values):
    return DiagnosticStatus(name=name, values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])


@pytest.mark.parametrize("naming", ["legacy", "task"])
def test_attack_reads_the_input_counters_in_either_form(naming, tmp_path, monkeypatch):
    spec = importlib.util.spec_from_file_location("attack_under_test", ROOT / "scripts" / "attack.py")
    attack = importlib.util.module_from_spec(spec)
    sys.modules["attack_under_test"] = attack
    sys.path.insert(0, str(ROOT / "scripts"))
    try:
        spec.loader.exec_module(attack)
    finally:
        sys.path.remove(str(ROOT / "scripts"))
        del sys.modules["attack_under_test"]
    inputs = "lmpc_tracker: inputs" if naming == "task" else "/lmpc_tracker/inputs"
    own = "lmpc_tracker: tracking" if naming == "task" else "/lmpc_tracker"
    arrays = [DiagnosticArray(status=[_status(inputs, {"odom.rejected": k, "odom.foreign": 0}),
                                      _status(own, {"fallbacks": k})]) for k in range(3)]
    from auv_msgs_py import bag_io

    monkeypatch.setattr(bag_io, "iter_messages",
                        lambda bag, topics: ((topics[0], 1_000_000_000 * k, a) for k, a in enumerate(arrays)))
    (tmp_path / "metadata.yaml").write_text("{}")
    series, last = attack._input_series(tmp_path)
    assert [s[1] for s in series[("lmpc_tracker", "odom")]] == [0, 1, 2]
    assert last["lmpc_tracker"]["fallbacks"] == "2"
