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
