"""Scenes as data: the YAML scene format, its validation, and obstacle motion at time t (SPEC §9).

One scene file describes the start, the target and the obstacles of a planning run. World frame ENU
(REP-103): x east [m], y north [m], heading psi counter-clockwise from +x [rad]; times [s] from the
start of the run; velocities [m/s]. The format::

    name: fig4
    start: [x, y, psi]          # m, m, rad (ENU)
    target: [x, y, psi]
    fixed_point: [x, y]         # optional: the point A of the trigger; default the scene centre
    duration: 60.0              # s, give up after this much sim time
    auv_radius: 0.1             # optional (m): overrides the vehicle's radius (config.Vehicle)
    current:                    # optional: the ocean current (docs/WATER.md); default still water
      velocity: [vx, vy]        # m/s, ENU, the mean
      gauss_markov: {sigma: 0.05, time_constant: 60.0}  # optional: speed σ [m/s], T_c [s]; also
                                # direction_sigma [rad], speed_min, speed_max [m/s]
      seed: 0                   # optional: the current's random stream
    obstacles:
      - id: 1
        center: [x, y]          # position at t = 0
        radius: 0.25
        velocity: [vx, vy]      # optional, default [0, 0]
        moves_at: 5.0           # optional: at rest until then (default 0)
        changes: [{at: 12.0, velocity: [vx, vy]}]   # optional later changes of velocity
        appears_at: 0.0         # optional (default 0)
        disappears_at: null     # optional (default never)

A *fleet* scene (docs/FLEETS.md) gives a ``vehicles:`` list instead of ``start`` / ``target``::

    vehicles:
      - name: alpha             # the ROS namespace: [a-z][a-z0-9_]*, at most 32 characters, unique
        start: [x, y, psi]
        target: [x, y, psi]
        radius: 0.1             # optional (m): this vehicle's hull; default auv_radius, else the vehicle's

The single-vehicle form stays valid and means a fleet of one without a namespace
(:attr:`Scene.fleet`). In a fleet scene no two starts and no two targets may overlap (hull circles),
at most :attr:`SceneLimits.max_vehicles` vehicles, and obstacle ids stay below
:data:`VEHICLE_OBSTACLE_ID_BASE` (the ids the vehicles get as each other's obstacles).
:func:`vehicle_scene` is vehicle i's own single-vehicle scene (its start, target and radius, the
same obstacles), from which its :class:`auv_core.mission.Mission` is derived.

Motion: an obstacle rests at ``center`` until ``moves_at``, then moves at ``velocity``; at each entry
of ``changes`` (times strictly increasing, each after ``moves_at``) its velocity becomes the new one.
Its position is the integral of that piecewise-constant velocity from t = 0, whether or not it is
present; it is present (sensed) on ``appears_at <= t < disappears_at``. ``obstacles_at(scene, t)`` is
the ONE definition of this motion: the planner's tests, the reproduction and the simulator all call it.

"Scene centre" (the default fixed point A) is the centre of the bounding box of start, target and
the obstacles' initial centres.

The scene's ``current`` is the water of that scene: it wins over a current given as simulator
parameters or by a profile (those apply to scenes without one; :class:`auv_core.mission.Mission`).

Every validation error names the file, the field (e.g. ``obstacles[2].radius``) and the bad value.
Magnitudes are bounded (:data:`SCENE_LIMITS`): coordinates within ±1000 m of the origin (the messages'
default work area, ``auv_msgs_py.conversions.InputLimits``) at every instant an obstacle is present,
headings within ±100 rad, radii ≤ 100 m (vehicle ≤ 10 m), obstacle speeds ≤ 10 m/s, times ≤ 86 400 s,
ids within int32 (the ``visualization_msgs/Marker`` id), at most 1000 obstacles of at most 100 velocity
changes each. A file must be UTF-8 YAML of at most 1 MiB with no key given twice (PyYAML would
silently keep the last); ``1e300`` is read as the number it is (YAML 1.2), not as a string.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, NamedTuple, overload

import numpy as np
import yaml

from .config import Vehicle
from .obstacles import ObstacleState
from .validation import shorten as _short
from .water import MAX_CURRENT_SPEED, CurrentParams

SCENE_DIR = Path(__file__).resolve().parent / "scenes"

_SCENE_KEYS = {"name", "start", "target", "fixed_point", "duration", "auv_radius", "obstacles", "notes",
               "current", "vehicles"}
_VEHICLE_KEYS = {"name", "start", "target", "radius"}
_VEHICLE_NAME = re.compile(r"^[a-z][a-z0-9_]{0,31}$")
_CURRENT_KEYS = {"velocity", "gauss_markov", "seed"}
_GAUSS_MARKOV_KEYS = {"sigma", "time_constant", "direction_sigma", "speed_min", "speed_max"}
_OBSTACLE_KEYS = {"id", "center", "radius", "velocity", "moves_at", "changes", "appears_at", "disappears_at"}


class SceneError(ValueError):
    """A scene file or dict that does not follow the format; the message names file, field, value."""


@dataclass(frozen=True)
class SceneLimits:
    """Sane bounds on every scene value (refused beyond them, naming the field), SI units.

    ``coordinate`` [m] bounds |x| and |y| of start, target, fixed point and every obstacle centre while
    the obstacle is present (its motion included); ``heading`` [rad] |psi| of start and target (any
    angle is wrapped, but 1e300 rad is no heading); ``radius`` [m] an obstacle's, ``auv_radius`` [m] the
    vehicle override's; ``speed`` [m/s] an obstacle's ‖w‖; ``time`` [s] the duration and every event
    time; ``max_obstacles`` and ``max_changes`` (per obstacle) counts; ids lie in [id_min, id_max]
    (int32); a file has at most ``max_file_bytes``.
    """

    coordinate: float = 1000.0
    heading: float = 100.0
    radius: float = 100.0
    auv_radius: float = 10.0
    speed: float = 10.0
    time: float = 86_400.0
    max_obstacles: int = 1000
    max_changes: int = 100
    id_min: int = -(2**31)
    id_max: int = 2**31 - 1
    max_file_bytes: int = 1 << 20
    max_vehicles: int = 16


#: The bounds :func:`parse_scene` and :func:`load_scene` apply.
SCENE_LIMITS = SceneLimits()

#: Vehicle i of a fleet is obstacle ``VEHICLE_OBSTACLE_ID_BASE + i`` in the others' obstacle pictures;
#: a fleet scene's obstacle ids must stay below it.
VEHICLE_OBSTACLE_ID_BASE = SCENE_LIMITS.id_max - SCENE_LIMITS.max_vehicles + 1


@dataclass(frozen=True)
class VehicleSpec:
    """One vehicle of a fleet: ``name`` (its ROS namespace; "" for the single-vehicle form), start and
    target poses (x [m], y [m], psi [rad], ENU), ``radius`` [m] its hull (None: the scene's
    ``auv_radius``, else :attr:`auv_core.config.Vehicle.radius`)."""

    name: str
    start: tuple[float, float, float]
    target: tuple[float, float, float]
    radius: float | None = None


class _Schedule(NamedTuple):
    """An obstacle's motion as data: segment k starts at ``starts[k]`` [s] from (``base_x[k]``,
    ``base_y[k]``) [m] and moves at (``vx[k]``, ``vy[k]``) [m/s] (ENU)."""

    starts: tuple[float, ...]
    base_x: tuple[float, ...]
    base_y: tuple[float, ...]
    vx: tuple[float, ...]
    vy: tuple[float, ...]


def _along(base: Any, velocity: Any, start: Any, t: Any) -> Any:
    """base + velocity·(t − start): a position [m] moving at ``velocity`` [m/s] from ``base`` at
    ``start`` [s]; floats or arrays (the one formula of the scene's motion)."""
    return base + velocity * (t - start)


def _moving_segments(t: float, starts: Sequence[float]) -> int:
    """How many segments have begun at t [s]: they are taken in order up to the first start ≥ t, so
    t = start is still at rest in it (the position is continuous there either way)."""
    for k, start in enumerate(starts):
        if t <= start:
            return k
    return len(starts)


def _present(t: Any, appears: Any, disappears: Any, never_disappears: Any) -> Any:
    """appears ≤ t < disappears (or no end): floats or arrays (the one presence formula)."""
    return (t >= appears) & ((t < disappears) | never_disappears)


def _end_or_inf(disappears_at: float | None) -> float:
    return math.inf if disappears_at is None else disappears_at


@dataclass(frozen=True)
class VelocityChange:
    """From time ``at`` [s] on, the obstacle moves at ``velocity`` [m/s] (ENU)."""

    at: float
    velocity: tuple[float, float]


@dataclass(frozen=True)
class ObstacleSpec:
    """One obstacle of a scene over the whole run (its motion schedule), SPEC §9."""

    id: int
    center: tuple[float, float]
    radius: float
    velocity: tuple[float, float] = (0.0, 0.0)
    moves_at: float = 0.0
    changes: tuple[VelocityChange, ...] = ()
    appears_at: float = 0.0
    disappears_at: float | None = None

    def segments(self) -> list[tuple[float, tuple[float, float]]]:
        """Piecewise-constant velocity as (start time [s], velocity [m/s]); before the first, at rest."""
        return [(self.moves_at, self.velocity)] + [(c.at, c.velocity) for c in self.changes]

    def velocity_at(self, t: float) -> tuple[float, float]:
        """Velocity [m/s] at time t [s] (the segment containing t; at rest before ``moves_at``)."""
        current = (0.0, 0.0)
        for start, vel in self.segments():
            if t >= start:
                current = vel
        return current

    def center_at(self, t: float) -> tuple[float, float]:
        """Position [m] at time t [s]: the integral of the velocity schedule from t = 0 (the position
        where the segment containing t began, plus its velocity times the time since,
        :func:`_along`; :class:`ObstacleMotion` evaluates the same on arrays)."""
        s = self._schedule
        k = _moving_segments(t, s.starts)
        if k == 0:
            x, y = self.center
            return (x, y)
        j = k - 1
        return (_along(s.base_x[j], s.vx[j], s.starts[j], t), _along(s.base_y[j], s.vy[j], s.starts[j], t))

    @functools.cached_property
    def _schedule(self) -> _Schedule:
        """The velocity schedule with the position where each segment begins (built once)."""
        segs = self.segments()
        base_x, base_y = [self.center[0]], [self.center[1]]
        for (start, vel), (end, _) in zip(segs[:-1], segs[1:], strict=True):  # whole: t past its end
            base_x.append(_along(base_x[-1], vel[0], start, end))
            base_y.append(_along(base_y[-1], vel[1], start, end))
        return _Schedule(tuple(start for start, _ in segs), tuple(base_x), tuple(base_y),
                         tuple(vel[0] for _, vel in segs), tuple(vel[1] for _, vel in segs))

    def present_at(self, t: float) -> bool:
        """Whether the obstacle exists (is sensed) at time t [s]."""
        return bool(_present(t, self.appears_at, _end_or_inf(self.disappears_at), self.disappears_at is None))

    def state_at(self, t: float) -> ObstacleState:
        return ObstacleState(self.id, self.center_at(t), self.radius, self.velocity_at(t))


@dataclass(frozen=True)
class Scene:
    """A planning scene (SPEC §9): start/target poses (x, y, psi) [m, m, rad], obstacles, A, duration."""

    name: str
    start: tuple[float, float, float]
    target: tuple[float, float, float]
    obstacles: tuple[ObstacleSpec, ...]
    duration: float = 60.0
    auv_radius: float | None = None  # [m] the vehicle radius for this scene; None: the vehicle's own
    fixed_point: tuple[float, float] | None = None
    source: str = "<dict>"
    notes: str = ""
    current: CurrentParams | None = None  # the scene's water; None: none given (still, or the sim's)
    vehicles: tuple[VehicleSpec, ...] = ()  # a fleet scene's vehicles; () the single-vehicle form

    @property
    def fleet(self) -> tuple[VehicleSpec, ...]:
        """The vehicles: the ``vehicles`` list, or the single vehicle (no name) of the classic form."""
        if self.vehicles:
            return self.vehicles
        return (VehicleSpec("", self.start, self.target, self.auv_radius),)

    @property
    def is_fleet(self) -> bool:
        """Whether the scene gives a ``vehicles`` list (even of one): its vehicles are namespaced."""
        return bool(self.vehicles)

    @property
    def fixed_point_or_centre(self) -> tuple[float, float]:
        """The trigger's fixed point A [m]: as given, else the scene centre (see module docstring)."""
        if self.fixed_point is not None:
            return self.fixed_point
        pts = [self.start[:2], self.target[:2]] + [o.center for o in self.obstacles]
        arr = np.asarray(pts, dtype=float)
        lo, hi = arr.min(axis=0), arr.max(axis=0)
        return (float(0.5 * (lo[0] + hi[0])), float(0.5 * (lo[1] + hi[1])))


def vehicle_scene(scene: Scene, index: int) -> Scene:
    """Vehicle ``index``'s own single-vehicle scene: its start, target and radius, the scene's obstacles,
    duration, water and fixed point; named ``<scene>:<vehicle>``. The single-vehicle form: the scene."""
    if not scene.vehicles:
        if index != 0:
            raise IndexError(f"scene {scene.name!r} has one vehicle, asked for vehicle {index}")
        return scene
    v = scene.vehicles[index]
    radius = v.radius if v.radius is not None else scene.auv_radius
    return dataclasses.replace(scene, name=f"{scene.name}:{v.name}", start=v.start, target=v.target,
                               auv_radius=radius, vehicles=())


class ObstacleMotion:
    """The motion of ``specs`` (:meth:`ObstacleSpec.present_at`, :meth:`ObstacleSpec.center_at`, the
    same schedules and formulas) at many times for all obstacles at once: the plant's substeps.

    ``ids`` and ``radius`` [m] (M,) are the obstacles' in the order of ``specs``."""

    def __init__(self, specs: Sequence[ObstacleSpec]) -> None:
        self.specs = specs
        schedules = [o._schedule for o in self.specs]
        m, n = len(schedules), max((len(s.starts) for s in schedules), default=1)
        self.ids = [o.id for o in self.specs]
        self.radius = np.array([o.radius for o in self.specs], dtype=float)
        self._center = np.array([o.center for o in self.specs], dtype=float).reshape(m, 2)
        self._appears = np.array([o.appears_at for o in self.specs], dtype=float)
        self._disappears = np.array([_end_or_inf(o.disappears_at) for o in self.specs], dtype=float)
        self._never = np.array([o.disappears_at is None for o in self.specs], dtype=bool)
        # Obstacle i's rows of the table (start, base_x, base_y, vx, vy) are i·(n + 1) + begun, for the
        # number of its segments begun at t (row 0, none begun, is not read: the centre is); past its
        # last segment the rows repeat it, with a lookup bound of +inf (never begun, but where a NaN
        # time ends up, as in center_at).
        self._table = np.zeros((m * (n + 1), 5))
        bounds = np.full((m, n), math.inf)
        for i, s in enumerate(schedules):
            segments = np.column_stack([s.starts, s.base_x, s.base_y, s.vx, s.vy])
            repeated = segments[np.minimum(np.arange(n), len(segments) - 1)]
            self._table[i * (n + 1) + 1:(i + 1) * (n + 1)] = repeated
            # _moving_segments takes the segments in order up to the first start ≥ t: with the running
            # maximum of the starts that is a count (the same for increasing starts, as parse_scene
            # requires).
            bounds[i, :len(s.starts)] = np.maximum.accumulate(np.asarray(s.starts, dtype=float))
        self._bounds, self._offsets = bounds, np.arange(m) * (n + 1)

    def at(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """At times (K,) [s]: whether each obstacle is present, and its centre x, y [m]: three (K, M)."""
        t = np.asarray(times, dtype=float).reshape(-1, 1)
        present = _present(t, self._appears, self._disappears, self._never)
        begun = np.add.reduce(~(t[:, :, None] <= self._bounds), axis=2)  # (K, M), as _moving_segments
        seg = self._table[begun + self._offsets]  # (K, M, 5)
        moving = begun > 0
        x = np.where(moving, _along(seg[..., 1], seg[..., 3], seg[..., 0], t), self._center[:, 0])
        y = np.where(moving, _along(seg[..., 2], seg[..., 4], seg[..., 0], t), self._center[:, 1])
        return present, x, y


def obstacles_at(scene: Scene | Sequence[ObstacleSpec], t: float) -> list[ObstacleState]:
    """The obstacles present at time t [s], each with its position and current velocity (ENU).

    The one definition of obstacle motion (SPEC §9), shared by the planner's runs and the simulator.
    """
    specs = scene.obstacles if isinstance(scene, Scene) else scene
    return [o.state_at(t) for o in specs if o.present_at(t)]


# ---------------------------------------------------------------------------------------------------
# Loading and validation


def load_scene(name_or_path: str | Path) -> Scene:
    """Load a shipped scene by name (``fig4``, ``fig6``, ``fig7``) or a YAML file by path.

    Every problem with the file itself (missing, a directory, unreadable, too large, not UTF-8, not
    YAML, a key given twice) is a :class:`SceneError` naming the file, like every bad value in it."""
    path = Path(name_or_path)
    if not path.suffix and not path.exists():
        path = SCENE_DIR / f"{name_or_path}.yaml"
        if not path.exists():
            shipped = sorted(p.stem for p in SCENE_DIR.glob("*.yaml"))
            raise SceneError(f"no shipped scene named {str(name_or_path)!r}; shipped: {shipped}")
    text = read_text_file(path, str(path), "scene file", SCENE_LIMITS.max_file_bytes, SceneError)
    return parse_scene(load_yaml(text, str(path)), source=str(path))


def read_text_file(path: Path, where: str, kind: str, max_bytes: int,
                   error: type[ValueError] = ValueError) -> str:
    """The UTF-8 text of a configuration file (a scene, a params file), or ``error`` naming ``where``:
    missing, a directory, unreadable, larger than ``max_bytes``, not UTF-8 (with the byte and line)."""
    if not path.exists():
        raise error(f"{where}: no such file ({kind} not found)")
    if path.is_dir():
        raise error(f"{where}: is a directory, not a {kind}")
    try:
        size = path.stat().st_size
        if size > max_bytes:
            raise error(f"{where}: {size} bytes, larger than a {kind} may be ({max_bytes} bytes)")
        raw = path.read_bytes()
    except OSError as exc:
        raise error(f"{where}: cannot read the {kind}: {exc.strerror or exc}") from None
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw.count(b"\n", 0, exc.start) + 1
        raise error(f"{where}: not UTF-8 text (byte 0x{raw[exc.start]:02x} at line {line}, "
                    f"offset {exc.start})") from None


class _UniqueKeyLoader(yaml.SafeLoader):
    """PyYAML's safe loader, refusing a mapping that gives one key twice (SafeLoader keeps the last)."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        lines: dict[Any, int] = {}
        for key_node, _value in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                continue  # "<<: *anchor" merges a mapping in (its keys may be overridden here)
            key = self.construct_object(key_node, deep=True)
            line = key_node.start_mark.line + 1
            try:
                if key in lines:
                    raise yaml.constructor.ConstructorError(
                        None, None, f"key {key!r} given twice, at lines {lines[key]} and {line}")
                lines[key] = line
            except TypeError:
                continue  # an unhashable key: the base class refuses it with its own message
        mapping: dict[Any, Any] = super().construct_mapping(node, deep=deep)
        return mapping


# YAML 1.1 (PyYAML) reads 1e300 or 1e-3 (no dot) as a string; YAML 1.2, rcl and every scene author read
# a number. Resolve them as floats, so the bounds judge the number ("must be within ±1000") instead of
# its type ("must be a number, got '1e-3'").
_UniqueKeyLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float", re.compile(r"^[-+]?[0-9][0-9_]*[eE][-+]?[0-9]+$"), list("-+0123456789"))


def load_yaml(text: str, source: str = "<text>", error: type[ValueError] = SceneError) -> Any:
    """Parse YAML ``text`` like ``yaml.safe_load`` but refuse a key given twice in one mapping;
    every error is an ``error`` (default :class:`SceneError`) naming ``source`` and the line."""
    try:
        return yaml.load(text, Loader=_UniqueKeyLoader)  # a SafeLoader subclass: no arbitrary objects
    except yaml.YAMLError as exc:
        raise error(f"{source}: not valid YAML: {_one_line(exc)}") from None


def _one_line(exc: yaml.YAMLError) -> str:
    """A YAML error in one line: problem, context and position, without the source excerpt."""
    if isinstance(exc, yaml.MarkedYAMLError):
        mark = exc.problem_mark
        where = f" (line {mark.line + 1}, column {mark.column + 1})" if mark is not None else ""
        parts = [p for p in (exc.context, exc.problem) if p]
        return "; ".join(parts) + where
    return " ".join(str(exc).split())


def shipped_scenes() -> list[str]:
    """Names of the scenes shipped with the package."""
    return sorted(p.stem for p in SCENE_DIR.glob("*.yaml"))


def parse_scene(data: Any, source: str = "<dict>") -> Scene:
    """Validate a scene mapping (as read from YAML) and build a :class:`Scene`.

    Bounds: :data:`SCENE_LIMITS`."""
    lim = SCENE_LIMITS
    if not isinstance(data, dict):
        raise SceneError(f"{source}: a scene must be a mapping, got {_short(data)}")
    unknown = set(data) - _SCENE_KEYS
    if unknown:
        raise SceneError(f"{source}: unknown field(s) {_names(unknown)} (allowed: {sorted(_SCENE_KEYS)})")
    fleet_form = data.get("vehicles") is not None
    for key in ("name", "obstacles") if fleet_form else ("name", "start", "target", "obstacles"):
        if key not in data:
            raise SceneError(f"{source}: missing required field {key!r}")
    if fleet_form:
        for key in ("start", "target"):
            if key in data:
                raise SceneError(f"{source}: field {key!r} is given beside 'vehicles': a fleet scene gives "
                                 f"each vehicle's start and target in its 'vehicles' entry")
    name = data["name"]
    if not isinstance(name, str) or not name:
        raise SceneError(f"{source}: field 'name' must be a non-empty string, got {_short(name)}")
    fixed_point = data.get("fixed_point")
    if fixed_point is not None:
        fixed_point = _vector(source, "fixed_point", fixed_point, 2, bound=lim.coordinate)
    duration = _number(source, "duration", data.get("duration", 60.0), positive=True, bound=lim.time)
    auv_radius = data.get("auv_radius")
    if auv_radius is not None:
        auv_radius = _number(source, "auv_radius", auv_radius, positive=True, bound=lim.auv_radius)
    vehicles: tuple[VehicleSpec, ...] = ()
    if fleet_form:
        vehicles = _vehicles(source, data["vehicles"], auv_radius)
        start, target = vehicles[0].start, vehicles[0].target
    else:
        start = _pose(source, "start", data["start"])
        target = _pose(source, "target", data["target"])
    obstacles_raw = data["obstacles"]
    if obstacles_raw is None:
        obstacles_raw = []
    if not isinstance(obstacles_raw, list):
        raise SceneError(f"{source}: field 'obstacles' must be a list, got {_short(obstacles_raw)}")
    if len(obstacles_raw) > lim.max_obstacles:
        raise SceneError(f"{source}: field 'obstacles' has {len(obstacles_raw)} entries, more than "
                         f"{lim.max_obstacles}")
    obstacles = tuple(_obstacle(source, f"obstacles[{i}]", o, duration) for i, o in enumerate(obstacles_raw))
    ids = [o.id for o in obstacles]
    dup = sorted({i for i in ids if ids.count(i) > 1})
    if dup:
        raise SceneError(f"{source}: field 'obstacles' has duplicate id(s) {dup}")
    reserved = [i for i in ids if i >= VEHICLE_OBSTACLE_ID_BASE]
    if vehicles and reserved:
        raise SceneError(f"{source}: field 'obstacles' has id(s) {reserved} at or above "
                         f"{VEHICLE_OBSTACLE_ID_BASE}, the ids a fleet's vehicles get as obstacles")
    notes = data.get("notes", "")
    if not isinstance(notes, str):
        raise SceneError(f"{source}: field 'notes' must be a string, got {_short(notes)}")
    current = _current(source, data["current"]) if data.get("current") is not None else None
    return Scene(name, start, target, obstacles, duration, auv_radius, fixed_point, source, notes, current,
                 vehicles)


def _vehicles(source: str, raw: Any, auv_radius: float | None) -> tuple[VehicleSpec, ...]:
    """The ``vehicles`` list: each entry validated, names unique, no two starts or targets overlapping."""
    lim = SCENE_LIMITS
    if not isinstance(raw, list) or not raw:
        raise SceneError(f"{source}: field 'vehicles' must be a non-empty list, got {_short(raw)}")
    if len(raw) > lim.max_vehicles:
        raise SceneError(f"{source}: field 'vehicles' has {len(raw)} entries, more than {lim.max_vehicles}")
    out: list[VehicleSpec] = []
    for i, entry in enumerate(raw):
        where = f"vehicles[{i}]"
        _keyed_mapping(source, where, entry, _VEHICLE_KEYS)
        for key in ("name", "start", "target"):
            if key not in entry:
                raise SceneError(f"{source}: field {where!r} is missing {key!r}")
        vname = entry["name"]
        if not isinstance(vname, str) or not _VEHICLE_NAME.match(vname):
            raise SceneError(f"{source}: field '{where}.name' must match [a-z][a-z0-9_]* (at most 32 "
                             f"characters: it becomes the vehicle's ROS namespace), got {_short(vname)}")
        if any(v.name == vname for v in out):
            raise SceneError(f"{source}: field '{where}.name' repeats the name {vname!r}")
        radius = entry.get("radius")
        if radius is not None:
            radius = _number(source, f"{where}.radius", radius, positive=True, bound=lim.auv_radius)
        out.append(VehicleSpec(vname, _pose(source, f"{where}.start", entry["start"]),
                               _pose(source, f"{where}.target", entry["target"]), radius))
    default = Vehicle.radius if auv_radius is None else auv_radius
    for field_ in ("start", "target"):
        for j, b in enumerate(out):
            for a in out[:j]:
                pa, pb = getattr(a, field_), getattr(b, field_)
                reach = (a.radius or default) + (b.radius or default)
                if math.dist(pa[:2], pb[:2]) <= reach:
                    raise SceneError(
                        f"{source}: field 'vehicles[{j}].{field_}' {list(pb)!r} overlaps the {field_} of "
                        f"{a.name!r} {list(pa)!r} (centres {math.dist(pa[:2], pb[:2]):.3g} m apart, hulls "
                        f"need more than {reach:.3g} m)")
    return tuple(out)


def _keyed_mapping(source: str, where: str, raw: Any, allowed: set[str] | frozenset[str]) -> None:
    """Refuse ``raw`` at field ``where`` unless it is a mapping whose keys are all ``allowed``."""
    if not isinstance(raw, dict):
        raise SceneError(f"{source}: field {where!r} must be a mapping, got {_short(raw)}")
    unknown = set(raw) - allowed
    if unknown:
        raise SceneError(f"{source}: field {where!r} has unknown key(s) {_names(unknown)} "
                         f"(allowed: {sorted(allowed)})")


def _current(source: str, raw: Any) -> CurrentParams:
    """The scene's ``current`` mapping as :class:`CurrentParams` (bounds: :mod:`auv_core.water`)."""
    _keyed_mapping(source, "current", raw, _CURRENT_KEYS)
    if "velocity" not in raw:
        raise SceneError(f"{source}: field 'current' is missing 'velocity'")
    kwargs: dict[str, Any] = {
        "velocity": _vector(source, "current.velocity", raw["velocity"], 2, bound=MAX_CURRENT_SPEED)}
    gauss_markov = raw.get("gauss_markov")
    if gauss_markov is not None:
        _keyed_mapping(source, "current.gauss_markov", gauss_markov, _GAUSS_MARKOV_KEYS)
        for key, value in gauss_markov.items():
            kwargs[key] = _number(source, f"current.gauss_markov.{key}", value)
    if "seed" in raw:
        seed = raw["seed"]
        if isinstance(seed, bool) or not isinstance(seed, int):
            raise SceneError(f"{source}: field 'current.seed' must be an integer, got {_short(seed)}")
        kwargs["seed"] = seed
    try:
        return CurrentParams(**kwargs)
    except ValueError as err:
        raise SceneError(f"{source}: field 'current': {err}") from None


def _names(keys: set[Any]) -> list[str]:
    return sorted(str(k) for k in keys)


def _number(source: str, fld: str, value: Any, *, positive: bool = False,
            non_negative: bool = False, bound: float | None = None) -> float:
    """``value`` as a finite float; > 0 if ``positive``, >= 0 if ``non_negative``; |value| <= ``bound``."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SceneError(f"{source}: field {fld!r} must be a number, got {_short(value)}")
    try:
        number = float(value)
    except OverflowError:
        raise SceneError(f"{source}: field {fld!r} is too large, got {_short(value)}") from None
    if not math.isfinite(number):
        raise SceneError(f"{source}: field {fld!r} must be finite, got {_short(value)}")
    if positive and number <= 0.0:
        raise SceneError(f"{source}: field {fld!r} must be > 0, got {_short(value)}")
    if non_negative and number < 0.0:
        raise SceneError(f"{source}: field {fld!r} must be >= 0, got {_short(value)}")
    if bound is not None and abs(number) > bound:
        raise SceneError(f"{source}: field {fld!r} must be within ±{bound:g}, got {_short(value)}")
    return number


@overload
def _vector(source: str, fld: str, value: Any, length: Literal[2],
            bound: float | None = None) -> tuple[float, float]: ...
@overload
def _vector(source: str, fld: str, value: Any, length: Literal[3],
            bound: float | None = None) -> tuple[float, float, float]: ...
def _vector(source: str, fld: str, value: Any, length: int,
            bound: float | None = None) -> tuple[float, ...]:
    if not isinstance(value, (list, tuple)) or len(value) != length:
        raise SceneError(f"{source}: field {fld!r} must be a list of {length} numbers, got {_short(value)}")
    return tuple(_number(source, f"{fld}[{i}]", v, bound=bound) for i, v in enumerate(value))


def _pose(source: str, fld: str, value: Any) -> tuple[float, float, float]:
    """(x, y, psi): x, y [m] within the coordinate bound, psi [rad] within the heading bound."""
    x, y, psi = _vector(source, fld, value, 3)
    for i, v in enumerate((x, y)):
        _number(source, f"{fld}[{i}]", v, bound=SCENE_LIMITS.coordinate)
    _number(source, f"{fld}[2]", psi, bound=SCENE_LIMITS.heading)
    return (x, y, psi)


def _speed(source: str, fld: str, velocity: tuple[float, float]) -> tuple[float, float]:
    speed = math.hypot(*velocity)
    if speed > SCENE_LIMITS.speed:
        raise SceneError(f"{source}: field {fld!r} must be a speed of at most {SCENE_LIMITS.speed:g} m/s, "
                         f"got {list(velocity)!r} ({speed:.6g} m/s)")
    return velocity


def _obstacle(source: str, where: str, raw: Any, duration: float) -> ObstacleSpec:
    lim = SCENE_LIMITS
    if not isinstance(raw, dict):
        raise SceneError(f"{source}: field {where!r} must be a mapping, got {_short(raw)}")
    unknown = set(raw) - _OBSTACLE_KEYS
    if unknown:
        raise SceneError(f"{source}: field {where!r} has unknown key(s) {_names(unknown)}")
    for key in ("id", "center", "radius"):
        if key not in raw:
            raise SceneError(f"{source}: field {where!r} is missing {key!r}")
    oid = raw["id"]
    if isinstance(oid, bool) or not isinstance(oid, int):
        raise SceneError(f"{source}: field '{where}.id' must be an integer, got {_short(oid)}")
    if not lim.id_min <= oid <= lim.id_max:
        raise SceneError(f"{source}: field '{where}.id' must be within int32 [{lim.id_min}, {lim.id_max}] "
                         f"(the Marker id), got {_short(oid)}")
    center = _vector(source, f"{where}.center", raw["center"], 2, bound=lim.coordinate)
    radius = _number(source, f"{where}.radius", raw["radius"], positive=True, bound=lim.radius)
    velocity = _speed(source, f"{where}.velocity",
                      _vector(source, f"{where}.velocity", raw.get("velocity", [0.0, 0.0]), 2))
    moves_at = _number(source, f"{where}.moves_at", raw.get("moves_at", 0.0), non_negative=True,
                       bound=lim.time)
    appears_at = _number(source, f"{where}.appears_at", raw.get("appears_at", 0.0), non_negative=True,
                         bound=lim.time)
    disappears_at = raw.get("disappears_at")
    if disappears_at is not None:
        disappears_at = _number(source, f"{where}.disappears_at", disappears_at, bound=lim.time)
        if disappears_at <= appears_at:
            raise SceneError(
                f"{source}: field '{where}.disappears_at' must be > appears_at ({appears_at}), "
                f"got {disappears_at!r}"
            )
    changes_raw = raw.get("changes", []) or []
    if not isinstance(changes_raw, list):
        raise SceneError(f"{source}: field '{where}.changes' must be a list, got {_short(changes_raw)}")
    if len(changes_raw) > lim.max_changes:
        raise SceneError(f"{source}: field '{where}.changes' has {len(changes_raw)} entries, more than "
                         f"{lim.max_changes}")
    changes = []
    last = moves_at
    for k, ch in enumerate(changes_raw):
        cw = f"{where}.changes[{k}]"
        if not isinstance(ch, dict) or set(ch) != {"at", "velocity"}:
            raise SceneError(
                f"{source}: field {cw!r} must be {{at: t, velocity: [vx, vy]}}, got {_short(ch)}")
        at = _number(source, f"{cw}.at", ch["at"], bound=lim.time)
        if at <= last:
            raise SceneError(
                f"{source}: field '{cw}.at' must be > {last} (after moves_at and the previous change), "
                f"got {ch['at']!r}"
            )
        last = at
        change_velocity = _speed(source, f"{cw}.velocity",
                                 _vector(source, f"{cw}.velocity", ch["velocity"], 2))
        changes.append(VelocityChange(at, change_velocity))
    spec = ObstacleSpec(oid, center, radius, velocity, moves_at, tuple(changes), appears_at, disappears_at)
    _check_stays_in_area(source, where, spec, duration)
    return spec


def _check_stays_in_area(source: str, where: str, spec: ObstacleSpec, duration: float) -> None:
    """The centre, piecewise linear in t, within the coordinate bound while present up to ``duration``
    (its extremes are at the ends of the window and at the velocity changes inside it)."""
    bound = SCENE_LIMITS.coordinate
    end = min(duration, math.inf if spec.disappears_at is None else spec.disappears_at)
    if spec.appears_at > end:
        return
    times = [spec.appears_at, end] + [t for t, _v in spec.segments() if spec.appears_at < t < end]
    for t in sorted(times):
        x, y = spec.center_at(t)
        if max(abs(x), abs(y)) > bound:
            raise SceneError(f"{source}: field '{where}' moves outside ±{bound:g} m (centre "
                             f"({x:.6g}, {y:.6g}) m at t = {t:.6g} s)")


def scene_to_dict(scene: Scene) -> dict[str, Any]:
    """The YAML mapping of a scene (inverse of :func:`parse_scene`), e.g. to save a random scene."""
    obstacles = []
    for o in scene.obstacles:
        entry = {"id": o.id, "center": list(o.center), "radius": o.radius, "velocity": list(o.velocity),
                 "moves_at": o.moves_at, "appears_at": o.appears_at, "disappears_at": o.disappears_at}
        if o.changes:
            entry["changes"] = [{"at": c.at, "velocity": list(c.velocity)} for c in o.changes]
        obstacles.append(entry)
    out: dict[str, Any] = {"name": scene.name, "duration": scene.duration, "obstacles": obstacles}
    if scene.vehicles:
        out["vehicles"] = [{"name": v.name, "start": list(v.start), "target": list(v.target),
                            **({} if v.radius is None else {"radius": v.radius})} for v in scene.vehicles]
    else:
        out.update(start=list(scene.start), target=list(scene.target))
    if scene.auv_radius is not None:
        out["auv_radius"] = scene.auv_radius
    if scene.fixed_point is not None:
        out["fixed_point"] = list(scene.fixed_point)
    if scene.current is not None:
        c = scene.current
        out["current"] = {"velocity": list(c.velocity), "seed": c.seed, "gauss_markov": {
            "sigma": c.sigma, "time_constant": c.time_constant, "direction_sigma": c.direction_sigma,
            "speed_min": c.speed_min, "speed_max": c.speed_max}}
    return out


# ---------------------------------------------------------------------------------------------------
# Seeded random scenes (the planner's property test and the soak test use them)


def random_scene(
    seed: int,
    *,
    n_obstacles: tuple[int, int] = (2, 10),
    radius: tuple[float, float] = (0.15, 0.4),
    speed: tuple[float, float] = (0.0, 0.15),
    moving_fraction: float = 0.5,
    change_probability: float = 0.3,
    appear_probability: float = 0.15,
    disappear_probability: float = 0.1,
    half_width: float = 3.0,
    duration: float = 40.0,
    auv_radius: float | None = None,
) -> Scene:
    """A reproducible random scene: start on the west edge, target on the east edge, obstacles between.

    Counts, radii [m] and speeds [m/s] are drawn uniformly from the given ranges; moving obstacles start
    at a random time, some change velocity once, some appear late or disappear. Initial obstacles keep
    0.5 m of clearance from the start and target so each run begins collision-free; later motion may
    still block the way (the planner must then say ``no_feasible_plan``). ``auv_radius`` [m] overrides
    the vehicle's radius in the scene (None: the vehicle's own, also used for the keep-out).
    """
    keep_out = (Vehicle.radius if auv_radius is None else auv_radius) + 0.5
    rng = np.random.default_rng(seed)
    w = half_width
    # Headings roughly eastward: a unicycle asked to stop sideways at its target can sit in a local
    # minimum of the quadratic cost (it cannot move laterally), which is not what these scenes test.
    start = (-w, float(rng.uniform(-0.6 * w, 0.6 * w)), float(rng.uniform(-math.pi / 2, math.pi / 2)))
    target = (w, float(rng.uniform(-0.6 * w, 0.6 * w)), float(rng.uniform(-math.pi / 6, math.pi / 6)))
    count = int(rng.integers(n_obstacles[0], n_obstacles[1] + 1))
    obstacles: list[ObstacleSpec] = []
    attempts = 0
    while len(obstacles) < count and attempts < 200:
        attempts += 1
        r = float(rng.uniform(*radius))
        c = (float(rng.uniform(-0.75 * w, 0.75 * w)), float(rng.uniform(-w, w)))
        if any(math.dist(c, p[:2]) < r + keep_out for p in (start, target)):
            continue
        velocity, moves_at = (0.0, 0.0), 0.0
        changes: tuple[VelocityChange, ...] = ()
        if rng.random() < moving_fraction:
            velocity = _random_velocity(rng, speed)
            moves_at = float(rng.uniform(0.0, 0.3 * duration))
            if rng.random() < change_probability:
                changes = (VelocityChange(float(rng.uniform(moves_at + 1.0, 0.8 * duration)),
                                          _random_velocity(rng, speed)),)
        appears_at = float(rng.uniform(1.0, 0.5 * duration)) if rng.random() < appear_probability else 0.0
        disappears_at = None
        if rng.random() < disappear_probability:
            disappears_at = float(rng.uniform(appears_at + 1.0, duration))
        obstacles.append(ObstacleSpec(len(obstacles) + 1, c, r, velocity, moves_at, changes,
                                      appears_at, disappears_at))
    return Scene(f"random-{seed}", start, target, tuple(obstacles), duration, auv_radius,
                 source=f"random_scene(seed={seed})")


def _random_velocity(rng: np.random.Generator, speed: tuple[float, float]) -> tuple[float, float]:
    s = float(rng.uniform(*speed))
    a = float(rng.uniform(-math.pi, math.pi))
    return (s * math.cos(a), s * math.sin(a))


__all__ = [
    "SCENE_LIMITS",
    "VEHICLE_OBSTACLE_ID_BASE",
    "ObstacleMotion",
    "ObstacleSpec",
    "Scene",
    "SceneError",
    "SceneLimits",
    "VehicleSpec",
    "VelocityChange",
    "load_scene",
    "load_yaml",
    "obstacles_at",
    "parse_scene",
    "read_text_file",
    "random_scene",
    "scene_to_dict",
    "shipped_scenes",
    "vehicle_scene",
]
