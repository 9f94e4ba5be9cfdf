"""Live parameter changes: a SetParameters on a declared dataclass field is validated by building the
new dataclass, and the accepted object is handed to the node to swap in at its next step.

    live = LiveParameters(node)
    self.tracker_params = live.declare("tracker", TrackerParams, read_only=READ_ONLY)  # at start-up
    ...
    for key, new in live.take().items():   # at the top of each step, in the step's thread
        if key == "tracker": self.tracker.update(new)

A change is checked in two places, both before anything changes: rclpy's descriptor (read-only, type,
range: auv_msgs_py.params.describe), then this module's on-set callback, which builds the dataclass
the node would hold with the change (the other fields at their current values) and refuses the change
with the dataclass's own error message as the reason when it is invalid. Once rclpy has set an
accepted change (its post-set callback: every other on-set callback accepted too), the new object is
queued; :meth:`LiveParameters.take` hands over what was queued since the last call, each object whole,
so a step sees either the old or the new settings, never a mix. Several parameters changed in one
``set_parameters_atomically`` call (e.g. two coupled fields) are validated and queued together.
"""

from __future__ import annotations

import threading
from collections.abc import Collection
from dataclasses import dataclass, field

from rcl_interfaces.msg import SetParametersResult

from .params import ParameterError, build_dataclass, declare_dataclass, parameter_values


@dataclass
class _Group:
    cls: type
    prefix: str
    overrides: dict | None
    names: set[str] = field(default_factory=set)


class LiveParameters:
    """The live dataclass parameters of one node (see the module docstring)."""

    def __init__(self, node) -> None:
        self._node = node
        self._groups: dict[str, _Group] = {}
        self._owner: dict[str, str] = {}  # parameter name -> group key
        self._pending: dict[str, object] = {}
        self._lock = threading.Lock()
        self.refused = 0  # changes this helper refused (the dataclass said no)
        node.add_on_set_parameters_callback(self._validate)
        node.add_post_set_parameters_callback(self._accepted)

    def declare(self, key: str, cls, prefix: str = "", overrides: dict | None = None,
                read_only: Collection[str] = ()):
        """``declare_dataclass(node, cls, prefix, overrides, read_only)``, registered under ``key`` for
        live changes; returns the validated start-up instance."""
        if key in self._groups:
            raise ValueError(f"LiveParameters: group {key!r} declared twice")
        obj = declare_dataclass(self._node, cls, prefix, overrides, read_only)
        group = _Group(cls, prefix, overrides, set(parameter_values(obj, prefix)))
        self._groups[key] = group
        for name in group.names:
            self._owner[name] = key
        return obj

    def take(self) -> dict[str, object]:
        """{group key: new instance} accepted since the last call (each key once, the latest), and
        forget them: call it at the start of a step and swap what it returns."""
        with self._lock:
            pending, self._pending = self._pending, {}
        return pending

    def _build(self, key: str, changes: dict[str, object]):
        group = self._groups[key]

        def value_of(name: str):
            return changes[name] if name in changes else self._node.get_parameter(name).value

        return build_dataclass(group.cls, value_of, group.prefix, group.overrides)

    def _by_group(self, parameters) -> dict[str, dict[str, object]]:
        touched: dict[str, dict[str, object]] = {}
        for p in parameters:
            key = self._owner.get(p.name)
            if key is not None:
                touched.setdefault(key, {})[p.name] = p.value
        return touched

    def _validate(self, parameters) -> SetParametersResult:
        for key, changes in self._by_group(parameters).items():
            try:
                self._build(key, changes)
            except ParameterError as err:
                self.refused += 1
                return SetParametersResult(successful=False, reason=str(err))
        return SetParametersResult(successful=True)

    def _accepted(self, parameters) -> None:
        # The values are set now: build from them (validated a moment ago by _validate).
        built = {}
        for key in self._by_group(parameters):
            try:
                built[key] = self._build(key, {})
            except ParameterError:  # not reachable unless another thread changed a value in between
                continue
        with self._lock:
            self._pending.update(built)
