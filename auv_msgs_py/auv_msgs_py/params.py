"""Typed parameters as ROS parameters: every field of a core dataclass becomes one ROS parameter.

``declare_dataclass(node, SomeParams)`` declares ``field`` (or ``prefix.field``) for each field with
the dataclass default, reads what the user set (command line or ``--params-file``), and builds the
dataclass, whose own validation names the field and the bad value. Nested dataclasses become
dotted names (``falcon.M_x``); tuples and arrays become double arrays (matrices flattened row-major).
"""

from __future__ import annotations

import dataclasses
import typing

import numpy as np
from rcl_interfaces.msg import ParameterDescriptor


class ParameterError(ValueError):
    """A parameter that cannot be used; the message names it and its value."""


def _flatten_default(value):
    if isinstance(value, np.ndarray):
        return value.astype(float).reshape(-1).tolist(), value.shape
    if isinstance(value, (tuple, list)) and value and isinstance(value[0], (tuple, list)):
        arr = np.asarray(value, dtype=float)
        return arr.reshape(-1).tolist(), arr.shape
    if isinstance(value, (tuple, list)):
        return [float(v) for v in value], None
    return value, None


def _restore(name, raw, default, shape):
    if isinstance(default, bool):
        if not isinstance(raw, bool):
            raise ParameterError(f"parameter {name} must be true or false, got {raw!r}")
        return raw
    if isinstance(default, int):
        if isinstance(raw, bool) or not isinstance(raw, int):
            raise ParameterError(f"parameter {name} must be an integer, got {raw!r}")
        return raw
    if isinstance(default, float):
        if isinstance(raw, bool) or not isinstance(raw, (int, float)):
            raise ParameterError(f"parameter {name} must be a number, got {raw!r}")
        return float(raw)
    if isinstance(default, str):
        if not isinstance(raw, str):
            raise ParameterError(f"parameter {name} must be a string, got {raw!r}")
        return raw
    if isinstance(default, (tuple, list, np.ndarray)):
        values = list(raw) if raw is not None else []
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
            raise ParameterError(f"parameter {name} must be a list of numbers, got {raw!r}")
        expected = int(np.prod(shape)) if shape is not None else len(default)
        if len(values) != expected:
            raise ParameterError(f"parameter {name} must have {expected} numbers, got {len(values)}: {raw!r}")
        if isinstance(default, np.ndarray):
            return np.asarray(values, dtype=float).reshape(shape)
        if shape is not None:
            arr = np.asarray(values, dtype=float).reshape(shape)
            return tuple(tuple(float(v) for v in row) for row in arr)
        return tuple(float(v) for v in values)
    return raw


def declare_dataclass(node, cls, prefix: str = "", overrides: dict | None = None):
    """Declare one ROS parameter per field of ``cls`` and return the validated instance.

    ``overrides`` replaces a field's default (e.g. a node-specific default) before declaring.
    Raises ``ParameterError`` (a ``ValueError``) naming the parameter on a bad value.
    """
    hints = typing.get_type_hints(cls)
    defaults = cls()
    kwargs = {}
    for f in dataclasses.fields(cls):
        if not f.init:
            continue
        name = f"{prefix}{f.name}"
        default = (overrides or {}).get(f.name, getattr(defaults, f.name))
        if dataclasses.is_dataclass(default):
            kwargs[f.name] = declare_dataclass(node, type(default), prefix=f"{name}.")
            continue
        if default is None:
            # Optional fields (e.g. "no fixed point: use the scene centre") take any type.
            node.declare_parameter(name, None, ParameterDescriptor(dynamic_typing=True))
            raw = node.get_parameter(name).value
            kwargs[f.name] = None if raw is None else (tuple(raw) if isinstance(raw, list) else raw)
            continue
        flat, shape = _flatten_default(default)
        descriptor = ParameterDescriptor(description=f"{cls.__name__}.{f.name} ({hints.get(f.name)})")
        node.declare_parameter(name, flat, descriptor)
        kwargs[f.name] = _restore(name, node.get_parameter(name).value, default, shape)
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as err:
        raise ParameterError(f"invalid parameters ({prefix or cls.__name__}): {err}") from None


def parameter_values(obj, prefix: str = "") -> dict:
    """The ROS parameters ``declare_dataclass`` declares for the dataclass instance ``obj``, with its
    values: {name: value} (nested dataclasses as ``prefix.field``, tuples and matrices as flat lists)."""
    out = {}
    for f in dataclasses.fields(obj):
        if not f.init:
            continue
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            out.update(parameter_values(value, prefix=f"{prefix}{f.name}."))
        else:
            out[f"{prefix}{f.name}"] = _flatten_default(value)[0]
    return out


#: Node name -> the parameters of that node which a Mission derives (auv_core.mission). A params file
#: handed to the mission must not set them: the mission's own value would silently win.
DERIVED_PARAMETERS = {
    "empc_planner": ("T", "N_p", "r_auv", "goal_tolerance", "fixed_point", "goal"),
    "lmpc_tracker": ("horizon", "sample_time", "plan_extension_s"),
    "auv_sim": ("dt", "substeps", "auv_radius", "scene"),
}


def mission_parameters(mission) -> dict[str, dict]:
    """What each node needs of ``mission`` (an auv_core.mission.Mission) as ROS parameters: the derived
    values and the method overrides the mission carries. The vehicle model (``falcon.*``) and the
    gains (``ismc.*``) are not among them: they are the nodes' own parameters, set for all of them by
    one params file."""
    planner = mission.planner_params
    tracker = mission.tracker_params
    sim = mission.sim_params

    def overrides(part):
        return {k: _flatten_default(v)[0] for k, v in part.items()}

    return {
        "empc_planner": {
            "T": planner.T, "N_p": planner.N_p, "r_auv": planner.r_auv,
            "goal_tolerance": planner.goal_tolerance,
            "goal": [float(v) for v in mission.scene.target],
            "fixed_point": [float(v) for v in mission.fixed_point],
            **overrides(mission.planner),
        },
        "lmpc_tracker": {
            "horizon": tracker.horizon, "sample_time": tracker.sample_time,
            "plan_extension_s": float(mission.plan_extension_s), **overrides(mission.tracker),
        },
        "auv_sim": {
            "dt": sim.dt, "substeps": sim.substeps, "auv_radius": sim.auv_radius, **overrides(mission.sim),
        },
    }


def params_file_text(parameters: dict) -> str:
    """A ROS 2 parameters YAML that applies ``parameters`` ({name: value}, dotted names nested) to any
    node under any namespace (the ``/**`` wildcard)."""
    import yaml

    nested: dict = {}
    for name, value in parameters.items():
        *parents, leaf = name.split(".")
        node = nested
        for p in parents:
            node = node.setdefault(p, {})
        node[leaf] = value
    return yaml.safe_dump({"/**": {"ros__parameters": nested}}, sort_keys=True)
