"""Typed parameters as ROS parameters: every field of a core dataclass becomes one ROS parameter.

``declare_dataclass(node, SomeParams)`` declares ``field`` (or ``prefix.field``) for each field with
the dataclass default, reads what the user set (command line or ``--params-file``), and builds the
dataclass, whose own validation names the field and the bad value. Nested dataclasses become
dotted names (``falcon.M_x``); tuples and arrays become double arrays (matrices flattened row-major).
Each gets a descriptor (description with units, range where the dataclass bounds it, read-only when
the node says so: ``READ_ONLY_PARAMETERS``); ``build_dataclass`` rebuilds the instance from parameter
values (live changes: auv_msgs_py.live_params).

Bad configuration is refused before anything moves, naming the file or the parameter:
``check_params_file`` reads a ``--params-file`` the way rcl will and refuses what rcl accepts silently or
only with a traceback (not UTF-8, not YAML, a key given twice, a file that is not a mapping of node
sections, an integer beyond int64); ``refuse_undeclared(node)``, called at the end of a node's
constructor, refuses every parameter given to the node that none of its declarations consumed (rclpy
ignores a misspelled name without a word).
"""

from __future__ import annotations

import dataclasses
import difflib
import fnmatch
import sys
from collections.abc import Callable, Collection, Sequence
from pathlib import Path

import numpy as np
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType

from .param_docs import INT64_MAX, INT64_MIN, field_bounds, field_docs


class ParameterError(ValueError):
    """A parameter that cannot be used; the message names it and its value."""


#: A params file is at most this large [bytes] (rcl's integers are int64: param_docs.INT64_MIN/MAX).
MAX_PARAMS_FILE_BYTES = 1 << 20
#: The key under a node section that holds its parameters (rcl's params-file format).
PARAMS_KEY = "ros__parameters"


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
        if shape is not None and len(shape) == 2:
            # A matrix keeps its rows and takes as many columns as the list gives (the thrust matrix:
            # 3 rows, one column per thruster); the dataclass checks the column count.
            if len(values) == 0 or len(values) % shape[0]:
                raise ParameterError(f"parameter {name} must be a {shape[0]} x n matrix, row-major: a "
                                     f"multiple of {shape[0]} numbers, got {len(values)}: {raw!r}")
            shape = (shape[0], len(values) // shape[0])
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


def declare_dataclass(node, cls, prefix: str = "", overrides: dict | None = None,
                      read_only: Collection[str] = ()):
    """Declare one ROS parameter per field of ``cls`` and return the validated instance.

    ``overrides`` replaces a field's default (e.g. a node-specific default) before declaring.
    Raises ``ParameterError`` (a ``ValueError``) naming the parameter on a bad value.

    Every parameter gets a descriptor (:func:`describe`): the field's description with its units, a
    numeric range where the dataclass bounds it, and ``read_only`` when its full name matches one of the
    ``read_only`` patterns (fnmatch, e.g. ``"horizon"``, ``"falcon.*"``). The range and read-only flag
    are set once the values are validated, so a bad start-up value is refused by the dataclass's own
    message, not rclpy's range check.
    """
    names = _declare(node, cls, prefix, overrides)
    obj = build_dataclass(cls, lambda name: node.get_parameter(name).value, prefix, overrides)
    for name, (owner, field_name) in names.items():
        node.set_descriptor(name, describe(owner, field_name, name, node.describe_parameter(name).type,
                                           read_only=any(fnmatch.fnmatchcase(name, p) for p in read_only),
                                           dynamic=node.describe_parameter(name).dynamic_typing))
    return obj


def _parameter_fields(cls, prefix: str, overrides: dict | None):
    """(field, parameter name, default) of each constructor field of ``cls``: the one walk that declaring
    and building share, so a parameter is declared exactly where it is read back. ``overrides``
    replaces defaults by field name (a node's own defaults, e.g. the sim's scene-derived radius)."""
    defaults = cls()
    for f in dataclasses.fields(cls):
        if f.init:
            yield f, f"{prefix}{f.name}", (overrides or {}).get(f.name, getattr(defaults, f.name))


def _declare(node, cls, prefix: str, overrides: dict | None) -> dict[str, tuple[type, str]]:
    """Declare the parameters of ``cls`` (nested dataclasses as dotted names); {name: (class, field)}."""
    names: dict[str, tuple[type, str]] = {}
    docs = field_docs(cls)
    for f, name, default in _parameter_fields(cls, prefix, overrides):
        if dataclasses.is_dataclass(default):
            names.update(_declare(node, type(default), f"{name}.", None))
            continue
        description = docs.get(f.name, f"{cls.__name__}.{f.name}")
        if default is None:
            # Optional fields (e.g. "no fixed point: use the scene centre") take any type.
            node.declare_parameter(name, None, ParameterDescriptor(description=description,
                                                                    dynamic_typing=True))
        else:
            node.declare_parameter(name, _flatten_default(default)[0],
                                   ParameterDescriptor(description=description))
        names[name] = (cls, f.name)
    return names


def build_dataclass(cls, value_of: Callable[[str], object], prefix: str = "", overrides: dict | None = None):
    """The ``cls`` instance the parameter values give (``value_of(name)``: the raw ROS value of the
    parameter ``name``, as ``declare_dataclass`` declared it): what a node holds at start-up, and what a
    live change would make it (:class:`auv_msgs_py.live_params.LiveParameters`). Raises
    ``ParameterError`` with the dataclass's own message."""
    kwargs = {}
    for f, name, default in _parameter_fields(cls, prefix, overrides):
        if dataclasses.is_dataclass(default):
            kwargs[f.name] = build_dataclass(type(default), value_of, f"{name}.")
            continue
        raw = value_of(name)
        if default is None:
            kwargs[f.name] = None if raw is None else (tuple(raw) if isinstance(raw, list) else raw)
            continue
        kwargs[f.name] = _restore(name, raw, default, _flatten_default(default)[1])
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as err:
        raise ParameterError(f"invalid parameters ({prefix or cls.__name__}): {err}") from None


def describe(cls, field_name: str, name: str, parameter_type: int, *, read_only: bool = False,
             dynamic: bool = False) -> ParameterDescriptor:
    """The descriptor of parameter ``name`` (field ``field_name`` of ``cls``, ROS type
    ``parameter_type``): description with units and, for a scalar the dataclass bounds, its range
    (auv_msgs_py.param_docs)."""
    description = field_docs(cls).get(field_name, f"{cls.__name__}.{field_name}")
    descriptor = ParameterDescriptor(name=name, type=parameter_type, read_only=read_only,
                                     dynamic_typing=dynamic, description=description)
    bounds = field_bounds(cls).get(field_name)
    if bounds is not None and not dynamic:
        low, high = bounds
        if parameter_type == ParameterType.PARAMETER_DOUBLE:
            descriptor.floating_point_range = [FloatingPointRange(
                from_value=-sys.float_info.max if low is None else float(low),
                to_value=sys.float_info.max if high is None else float(high), step=0.0)]
        elif parameter_type == ParameterType.PARAMETER_INTEGER:
            descriptor.integer_range = [IntegerRange(
                from_value=INT64_MIN if low is None else int(low),
                to_value=INT64_MAX if high is None else int(high), step=1)]
    return descriptor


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


#: Node name -> the parameters (fnmatch patterns) that cannot change while the node runs: what its
#: solvers are built around (horizon, sample time, solver, sizes, compiled code), the vehicle model's
#: structure and the frames. A node passes its set as ``read_only=`` to ``declare_dataclass`` /
#: ``LiveParameters.declare``; the others (weights, ρ, τ_max, v_max, ω_max, gains, margins, tolerances,
#: input limits) are live (auv_msgs_py.live_params).
READ_ONLY_PARAMETERS: dict[str, tuple[str, ...]] = {
    "empc_planner": ("T", "N_p", "solver", "n_obstacle_slots", "qp_sizes", "check_substeps", "jit",
                     "world_frame", "body_frame", "frame_prefix", "frames_follow_namespace"),
    "lmpc_tracker": ("horizon", "sample_time", "solver", "compile", "cache_dir", "use_contraction",
                     "disturbance_estimation", "thruster_time_constant", "rti_split", "falcon.*",
                     "plan_extension_s",
                     "allocation.priority", "world_frame", "body_frame", "frame_prefix",
                     "frames_follow_namespace"),
    "auv_sim": ("dt", "substeps", "scene", "falcon.*", "world_frame", "body_frame", "frame_prefix",
                "frames_follow_namespace"),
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
        out = {}
        for k, v in part.items():  # a dataclass override (the sim's current, sensing) as its dotted names
            out.update(parameter_values(v, prefix=f"{k}.") if dataclasses.is_dataclass(v)
                       else {k: _flatten_default(v)[0]})
        return out

    # A mismatched plant (Mission.plant_model) is the simulator's falcon.*; the controllers keep theirs.
    plant = {} if mission.plant_model is None else parameter_values(mission.plant_model, prefix="falcon.")
    # Obstacles from the sonar (docs/SENSING.md): the simulator's sonar on, the planner tracking its scans.
    sonar_sim, sonar_planner = {}, {}
    # Obstacles from the markers: the planner knows the plant's obstacle noise (a marker carries no σ),
    # as the ROS-free loop's measured obstacles carry it.
    sensing = sim.sensing
    noise = {"obstacle_position_sigma": float(sensing.obstacle_position_sigma),
             "obstacle_velocity_sigma": float(sensing.obstacle_velocity_sigma)}
    if not any(noise.values()):
        noise = {}
    if mission.obstacle_source == "sonar":
        sonar_sim = parameter_values(sim.sonar, prefix="sonar.")
        sonar_planner = {"obstacle_source": "sonar", "sonar_steps": sim.sonar.steps_per_scan(sim.dt),
                         **parameter_values(mission.obstacle_tracking, prefix="tracking.")}

    return {
        "empc_planner": {
            "T": planner.T, "N_p": planner.N_p, "r_auv": planner.r_auv,
            "goal_tolerance": planner.goal_tolerance,
            "goal": [float(v) for v in mission.scene.target],
            "fixed_point": [float(v) for v in mission.fixed_point],
            **overrides(mission.planner), **sonar_planner, **(noise if not sonar_planner else {}),
        },
        "lmpc_tracker": {
            "horizon": tracker.horizon, "sample_time": tracker.sample_time,
            "plan_extension_s": float(mission.plan_extension_s),
            # the plant's thruster lag, which the tracker predicts with unless its override says otherwise
            "thruster_time_constant": tracker.thruster_time_constant, **overrides(mission.tracker),
        },
        "auv_sim": {
            "dt": sim.dt, "substeps": sim.substeps, "auv_radius": sim.auv_radius, **overrides(mission.sim),
            **plant, **sonar_sim,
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


# --- params files and undeclared parameters -------------------------------------------------------


def ros_arguments(argv: Sequence[str]) -> tuple[list[str], list[str]]:
    """(params files, ``-p`` assignments) among the ROS arguments of ``argv`` (between ``--ros-args``
    and ``--`` or the end), in order."""
    files: list[str] = []
    assignments: list[str] = []
    inside = False
    items = [str(a) for a in argv]
    i = 0
    while i < len(items):
        arg = items[i]
        if arg == "--ros-args":
            inside = True
        elif arg == "--":
            inside = False
        elif inside and arg in ("--params-file", "-p", "--param") and i + 1 < len(items):
            (files if arg == "--params-file" else assignments).append(items[i + 1])
            i += 1
        i += 1
    return files, assignments


def check_params_file(path: str | Path) -> dict[str, dict]:
    """Read a ROS 2 parameters file and return {node section: {dotted parameter name: value}}, or raise
    ``ParameterError`` naming the file (and the section, parameter or line): missing, a directory,
    unreadable, larger than 1 MiB, not UTF-8, not YAML, a key given twice, not a mapping of node
    sections each holding ``ros__parameters`` (a bare string, a list, an empty file), an integer beyond
    int64. Sections may nest namespaces (``ns: {node: {ros__parameters: ...}}``: section ``ns/node``)."""
    from auv_core.scene import load_yaml, read_text_file

    where = f"params file {path}"
    text = read_text_file(Path(path), where, "params file", MAX_PARAMS_FILE_BYTES, ParameterError)
    data = load_yaml(text, where, error=ParameterError)
    if not isinstance(data, dict) or not data:
        got = "an empty file" if data is None or data == {} else f"a {type(data).__name__} ({data!r:.60})"
        raise ParameterError(f"{where}: must be a mapping of node names to {{{PARAMS_KEY}: ...}}, got {got}")
    sections: dict[str, dict] = {}
    _collect_sections(where, data, [], sections)
    return sections


def _collect_sections(where: str, mapping: dict, path: list[str], out: dict[str, dict]) -> None:
    for key, value in mapping.items():
        if not isinstance(key, str) or not key:
            raise ParameterError(f"{where}: node name {key!r} must be a non-empty string")
        here = [*path, key]
        name = "/".join(here)
        if key == PARAMS_KEY:
            if not path:
                raise ParameterError(f"{where}: {PARAMS_KEY} must be under a node name (e.g. '/**:')")
            if value is not None and not isinstance(value, dict):
                raise ParameterError(f"{where}: {'/'.join(path)}.{PARAMS_KEY} must be a mapping of "
                                     f"parameters, got {value!r:.60}")
            params: dict[str, object] = {}
            _flatten_params(where, value or {}, "", params)
            out["/".join(path)] = params
        elif isinstance(value, dict):
            _collect_sections(where, value, here, out)
        else:
            raise ParameterError(f"{where}: section {name!r} must be a mapping holding {PARAMS_KEY} "
                                 f"(a node name or namespace), got {value!r:.60}")


def _flatten_params(where: str, tree: dict, prefix: str, out: dict[str, object]) -> None:
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            _flatten_params(where, value, f"{name}.", out)
            continue
        for item in value if isinstance(value, list) else [value]:
            if isinstance(item, int) and not isinstance(item, bool) and not INT64_MIN <= item <= INT64_MAX:
                text = str(item)
                shown = text if len(text) <= 30 else f"{text[:12]}... (an integer of {len(text)} digits)"
                raise ParameterError(f"{where}: parameter {name} = {shown}: beyond int64")
        out[name] = value


def _is_wildcard(section: str) -> bool:
    return "*" in section


def _targets(section: str, fqn: str) -> bool:
    """Whether the non-wildcard node section ``section`` names the node ``fqn`` (``/ns/name``)."""
    return ("/" + section.strip("/")) == fqn


def refuse_undeclared(node, argv: Sequence[str] | None = None) -> None:
    """Raise ``ParameterError`` naming every parameter given to ``node`` that it has not declared:
    call it at the end of the node's constructor, after every ``declare_dataclass``.

    rclpy keeps the overrides a node was given (``-p name:=value`` and the params files' sections that
    match it) and silently ignores those never declared, so a misspelled ``substepz: 4`` would run with
    the default. A name set only in a wildcard section (``/**:``) that no node-specific section or ``-p``
    sets is not refused: a wildcard file configures several nodes at once (the vehicle model for the
    simulator and the tracker), so a name this node lacks may be another node's; those are logged.
    ``argv`` are the process's arguments (default ``sys.argv``), read for that provenance."""
    overrides = getattr(node, "_parameter_overrides", {}) or {}
    undeclared = sorted(name for name in overrides if not node.has_parameter(name))
    if not undeclared:
        return
    files, assignments = ros_arguments(sys.argv if argv is None else argv)
    fqn = node.get_fully_qualified_name()
    targeted: set[str] = {a.split(":=", 1)[0].rsplit(":", 1)[-1] for a in assignments}
    wildcard: set[str] = set()
    for file in files:
        try:
            sections = check_params_file(file)
        except ParameterError:
            continue  # the start-up check (node_runtime.run_node) reports it
        for section, params in sections.items():
            if _is_wildcard(section):
                wildcard.update(params)
            elif _targets(section, fqn):
                targeted.update(params)
    refused = [n for n in undeclared if n in targeted or n not in wildcard]
    tolerated = [n for n in undeclared if n not in refused]
    if tolerated:
        node.get_logger().info(f"set for all nodes (wildcard section) but not parameters of {fqn}, "
                               f"ignored: {', '.join(tolerated)}")
    if refused:
        declared = sorted(node._parameters) if hasattr(node, "_parameters") else []
        described = []
        for name in refused:
            close = difflib.get_close_matches(name, declared, n=1)
            hint = f"; did you mean {close[0]}?" if close else ""
            described.append(f"{name} (set to {_shown(overrides[name])}{hint})")
        word, it = ("parameter", "it") if len(refused) == 1 else ("parameters", "them")
        raise ParameterError(f"node {fqn} has no {word} {', '.join(described)}: refused, rclpy would "
                             f"silently ignore {it}")


def _shown(parameter) -> str:
    value = getattr(parameter, "value", parameter)
    text = repr(value)
    return text if len(text) <= 60 else f"{text[:60]}..."
