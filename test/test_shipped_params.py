"""The shipped parameter files (auv_*/config/*.yaml) say "defaults shown": every value they set must be
the default the node declares, of the type rclpy accepts for it, and every name must be one the node
declares (rclpy ignores a misspelled name without a word).

Nothing is hard-coded: what a node declares is read at test time from its module, by running each
``declare_dataclass(self, Cls, prefix=...)`` call found in the module's source against a stand-in for
the rclpy node that records the declarations (the same flattening the node gets: nested dataclasses
as ``prefix.field``, tuples and arrays as double arrays). No ROS context is started.
"""

from __future__ import annotations

import ast
import importlib
import inspect
import math
from pathlib import Path
from types import ModuleType, SimpleNamespace

import pytest
import yaml
from rclpy.parameter import Parameter
from rclpy.time_source import USE_SIM_TIME_NAME
from rclpy.type_description_service import START_TYPE_DESCRIPTION_SERVICE_PARAM

from auv_msgs_py import frames, lifecycle

ROOT = Path(__file__).resolve().parents[1]

# Each shipped parameter file and the module of the node that reads it.
SHIPPED = {
    "auv_planner/config/empc_planner.yaml": "auv_planner.planner_node",
    "auv_sim/config/auv_sim.yaml": "auv_sim.sim_node",
    "auv_tracker/config/lmpc_tracker.yaml": "auv_tracker.tracker_node",
}

# Parameters every rclpy node declares itself, with their defaults.
RCLPY_BUILTINS = {USE_SIM_TIME_NAME: False, START_TYPE_DESCRIPTION_SERVICE_PARAM: True}


class _RecordingNode:
    """Stands in for an rclpy Node in ``declare_dataclass``: records each declared name and default."""

    def __init__(self):
        self.defaults: dict[str, object] = {}
        self.dynamic: set[str] = set()  # declared with dynamic typing (a None default): any type goes

    def declare_parameter(self, name, value=None, descriptor=None, ignore_override=False):
        # rclpy raises ParameterAlreadyDeclaredException: the node would not start.
        assert name not in self.defaults, f"parameter {name!r} is declared twice"
        self.defaults[name] = value
        if descriptor is not None and getattr(descriptor, "dynamic_typing", False):
            self.dynamic.add(name)
        return SimpleNamespace(name=name, value=value)

    def get_parameter(self, name):
        return SimpleNamespace(name=name, value=self.defaults[name])

    def describe_parameter(self, name):
        return SimpleNamespace(name=name, type=0, dynamic_typing=name in self.dynamic)

    def set_descriptor(self, name, descriptor):  # declare_dataclass adds ranges / read-only after validation
        assert name in self.defaults, f"descriptor for undeclared parameter {name!r}"


def _node_name(module: ModuleType) -> str:
    """The name the module's node passes to ``super().__init__(...)``."""
    for call in ast.walk(ast.parse(inspect.getsource(module))):
        if (
            isinstance(call, ast.Call)
            and isinstance(call.func, ast.Attribute)
            and call.func.attr == "__init__"
            and isinstance(call.func.value, ast.Call)
            and isinstance(call.func.value.func, ast.Name)
            and call.func.value.func.id == "super"
            and call.args
            and isinstance(call.args[0], ast.Constant)
        ):
            return call.args[0].value
    raise AssertionError(f"{module.__name__}: no super().__init__('<node name>') found")


def declared_parameters(module_name: str) -> _RecordingNode:
    """Every parameter the node in ``module_name`` declares, found from its declare_dataclass calls."""
    module = importlib.import_module(module_name)
    recorder = _RecordingNode()
    for k, v in RCLPY_BUILTINS.items():
        recorder.declare_parameter(k, v)
    tree = ast.parse(inspect.getsource(module))
    if any(isinstance(c, ast.ClassDef) and any(ast.unparse(b) == "ManagedNode" for b in c.bases)
           for c in ast.walk(tree)):
        recorder.declare_parameter(lifecycle.AUTOSTART, True)  # ManagedNode declares it
    if any(isinstance(c, ast.Call) and isinstance(c.func, ast.Name) and c.func.id == "declare_frames"
           for c in ast.walk(tree)):
        frames.declare_dataclass(recorder, frames.FrameParams)  # what declare_frames(node) declares
    for where_module, calls in _declaring_calls(module, tree):
        for call in calls:
            _declare_as_the_call_does(recorder, where_module, call)
    return recorder


def _declare_calls(tree) -> list:
    """declare_dataclass(node, Cls, prefix, overrides, ...) and LiveParameters.declare(key, Cls, prefix,
    overrides, ...) calls in ``tree``: the class is the second argument of both."""
    return [
        c for c in ast.walk(tree)
        if isinstance(c, ast.Call) and (
            (isinstance(c.func, ast.Name) and c.func.id == "declare_dataclass")
            or (isinstance(c.func, ast.Attribute) and c.func.attr == "declare"
                and ast.unparse(c.func.value).endswith("live")))
    ]


def _declaring_calls(module: ModuleType, tree) -> list[tuple[ModuleType, list]]:
    """The node module's own declaring calls, and those of each auv_msgs_py class it constructs with
    itself as the node (e.g. ``PeerPlans(self, ...)`` declares ``plan_sharing.*`` for the planner)."""
    found = [(module, _declare_calls(tree))]
    assert found[0][1], f"{module.__name__}: no declare_dataclass(...) call found"
    # (a node declaring another way: teach this test how)
    for call in ast.walk(tree):
        if not (isinstance(call, ast.Call) and isinstance(call.func, ast.Name) and call.args
                and ast.unparse(call.args[0]) == "self"):
            continue
        cls = getattr(module, call.func.id, None)
        owner = inspect.getmodule(cls) if inspect.isclass(cls) else None
        if owner is None or owner is module or not owner.__name__.startswith("auv_msgs_py."):
            continue
        # Only calls naming a class of that module (LiveParameters declares whatever class it is given).
        calls = [c for c in _declare_calls(ast.parse(inspect.getsource(cls)))
                 if len(c.args) >= 2 and isinstance(c.args[1], ast.Name)
                 and inspect.isclass(getattr(owner, c.args[1].id, None))]
        if calls:
            found.append((owner, calls))
    return found


def _declare_as_the_call_does(recorder: _RecordingNode, module: ModuleType, call) -> None:
    where = f"{module.__name__}:{call.lineno}: {ast.unparse(call)}"
    assert len(call.args) >= 2 and isinstance(call.args[1], ast.Name), f"{where}: class not a plain name"
    cls = getattr(module, call.args[1].id)
    kwargs = {}
    for i, key in enumerate(("prefix", "overrides")):
        node = call.args[2 + i] if len(call.args) > 2 + i else None
        node = next((kw.value for kw in call.keywords if kw.arg == key), node)
        if node is not None:
            try:
                kwargs[key] = ast.literal_eval(node)
            except ValueError:
                raise AssertionError(f"{where}: {key} is not a literal; teach this test") from None
    module.declare_dataclass(recorder, cls, **kwargs)


def _flatten(tree: dict, prefix: str = "") -> dict[str, object]:
    """Nested YAML mappings as dotted names, as rcl reads a params file."""
    flat: dict[str, object] = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            flat.update(_flatten(value, f"{name}."))
        else:
            flat[name] = value
    return flat


def _ros_type(value):
    try:
        return Parameter.Type.from_parameter_value(value)
    except TypeError:
        return None


def _same(a, b) -> bool:
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return type(a) is type(b) and a == b


def problems(params: dict[str, object], declared: _RecordingNode) -> list[str]:
    """What is wrong with setting ``params`` on a node that declares ``declared``."""
    found = []
    for name, value in params.items():
        if name not in declared.defaults:
            found.append(f"{name}: {value!r} is not a parameter of the node (ROS would ignore it)")
            continue
        default = declared.defaults[name]
        if name in declared.dynamic:
            if not _same(value, default):
                found.append(f"{name}: {value!r} is not the default {default!r}")
            continue
        if _ros_type(value) != _ros_type(default):
            found.append(
                f"{name}: {value!r} is {_ros_type(value)}, the node declares {_ros_type(default)} "
                f"(rclpy refuses it at start-up); default {default!r}"
            )
        elif not _same(value, default):
            found.append(f"{name}: {value!r} is not the default {default!r}")
    return found


def test_every_shipped_params_file_is_checked():
    shipped = sorted(str(p.relative_to(ROOT)) for p in ROOT.glob("auv_*/config/*.yaml"))
    assert shipped == sorted(SHIPPED), "a shipped params file without a node here: add it to SHIPPED"


@pytest.mark.parametrize("path", sorted(SHIPPED))
def test_shipped_params_are_the_declared_defaults(path):
    module_name = SHIPPED[path]
    node_name = _node_name(importlib.import_module(module_name))
    content = yaml.safe_load((ROOT / path).read_text())
    assert isinstance(content, dict) and content, f"{path}: not a ROS parameter file"
    accepted = {node_name, f"/{node_name}", "/**"}
    assert set(content) <= accepted, (
        f"{path}: top-level keys {sorted(set(content) - accepted)} do not match node {node_name!r} "
        f"(accepted: {sorted(accepted)}); ROS would ignore the whole section"
    )
    declared = declared_parameters(module_name)
    found = []
    for key, section in content.items():
        assert isinstance(section, dict) and set(section) == {"ros__parameters"}, (
            f"{path}: {key!r} must hold exactly one mapping, ros__parameters"
        )
        params = section["ros__parameters"] or {}
        found += [f"{key}: {p}" for p in problems(_flatten(params), declared)]
    assert not found, f"{path} ({module_name}):\n  " + "\n  ".join(found)


def test_the_check_catches_a_misspelled_name_a_changed_value_and_a_wrong_type():
    declared = declared_parameters(SHIPPED["auv_planner/config/empc_planner.yaml"])
    params = {"v_maxx": 0.8, "T": 0.25, "N_p": 10.0, "event_triggered": True}
    found = problems(params, declared)
    assert [f.split(":")[0] for f in found] == ["v_maxx", "T", "N_p"], found

