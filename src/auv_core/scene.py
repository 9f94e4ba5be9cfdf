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
    obstacles:
      - id: 1
        center: [x, y]          # position at t = 0
        radius: 0.25
        velocity: [vx, vy]      # optional, default [0, 0]
        moves_at: 5.0           # optional: at rest until then (default 0)
        changes: [{at: 12.0, velocity: [vx, vy]}]   # optional later changes of velocity
        appears_at: 0.0         # optional (default 0)
        disappears_at: null     # optional (default never)

Motion: an obstacle rests at ``center`` until ``moves_at``, then moves at ``velocity``; at each entry
of ``changes`` (times strictly increasing, each after ``moves_at``) its velocity becomes the new one.
Its position is the integral of that piecewise-constant velocity from t = 0, whether or not it is
present; it is present (sensed) on ``appears_at <= t < disappears_at``. ``obstacles_at(scene, t)`` is
the ONE definition of this motion: the planner's tests, the reproduction and the simulator all call it.

"Scene centre" (the default fixed point A) is the centre of the bounding box of start, target and
the obstacles' initial centres.

Every validation error names the file, the field (e.g. ``obstacles[2].radius``) and the bad value.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, overload

import numpy as np
import yaml

from .config import Vehicle
from .obstacles import ObstacleState

SCENE_DIR = Path(__file__).resolve().parent / "scenes"

_SCENE_KEYS = {"name", "start", "target", "fixed_point", "duration", "auv_radius", "obstacles", "notes"}
_OBSTACLE_KEYS = {"id", "center", "radius", "velocity", "moves_at", "changes", "appears_at", "disappears_at"}


class SceneError(ValueError):
    """A scene file or dict that does not follow the format; the message names file, field, value."""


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
        """Position [m] at time t [s]: the integral of the velocity schedule from t = 0."""
        x, y = self.center
        segs = self.segments()
        for k, (start, vel) in enumerate(segs):
            if t <= start:
                break
            end = segs[k + 1][0] if k + 1 < len(segs) else math.inf
            dt = min(t, end) - start
            x += vel[0] * dt
            y += vel[1] * dt
        return (x, y)

    def present_at(self, t: float) -> bool:
        """Whether the obstacle exists (is sensed) at time t [s]."""
        return t >= self.appears_at and (self.disappears_at is None or t < self.disappears_at)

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

    @property
    def fixed_point_or_centre(self) -> tuple[float, float]:
        """The trigger's fixed point A [m]: as given, else the scene centre (see module docstring)."""
        if self.fixed_point is not None:
            return self.fixed_point
        pts = [self.start[:2], self.target[:2]] + [o.center for o in self.obstacles]
        arr = np.asarray(pts, dtype=float)
        lo, hi = arr.min(axis=0), arr.max(axis=0)
        return (float(0.5 * (lo[0] + hi[0])), float(0.5 * (lo[1] + hi[1])))


def obstacles_at(scene: Scene | Sequence[ObstacleSpec], t: float) -> list[ObstacleState]:
    """The obstacles present at time t [s], each with its position and current velocity (ENU).

    The one definition of obstacle motion (SPEC §9), shared by the planner's runs and the simulator.
    """
    specs = scene.obstacles if isinstance(scene, Scene) else scene
    return [o.state_at(t) for o in specs if o.present_at(t)]


# ---------------------------------------------------------------------------------------------------
# Loading and validation


def load_scene(name_or_path: str | Path) -> Scene:
    """Load a shipped scene by name (``fig4``, ``fig6``, ``fig7``) or a YAML file by path."""
    path = Path(name_or_path)
    if not path.suffix and not path.exists():
        path = SCENE_DIR / f"{name_or_path}.yaml"
        if not path.exists():
            shipped = sorted(p.stem for p in SCENE_DIR.glob("*.yaml"))
            raise SceneError(f"no shipped scene named {str(name_or_path)!r}; shipped: {shipped}")
    if not path.exists():
        raise SceneError(f"{path}: scene file not found")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise SceneError(f"{path}: not valid YAML: {exc}") from None
    return parse_scene(data, source=str(path))


def shipped_scenes() -> list[str]:
    """Names of the scenes shipped with the package."""
    return sorted(p.stem for p in SCENE_DIR.glob("*.yaml"))


def parse_scene(data: Any, source: str = "<dict>") -> Scene:
    """Validate a scene mapping (as read from YAML) and build a :class:`Scene`."""
    if not isinstance(data, dict):
        raise SceneError(f"{source}: a scene must be a mapping, got {data!r}")
    unknown = set(data) - _SCENE_KEYS
    if unknown:
        raise SceneError(f"{source}: unknown field(s) {sorted(unknown)} (allowed: {sorted(_SCENE_KEYS)})")
    for key in ("name", "start", "target", "obstacles"):
        if key not in data:
            raise SceneError(f"{source}: missing required field {key!r}")
    name = data["name"]
    if not isinstance(name, str) or not name:
        raise SceneError(f"{source}: field 'name' must be a non-empty string, got {name!r}")
    start = _vector(source, "start", data["start"], 3)
    target = _vector(source, "target", data["target"], 3)
    fixed_point = data.get("fixed_point")
    if fixed_point is not None:
        fixed_point = _vector(source, "fixed_point", fixed_point, 2)
    duration = _number(source, "duration", data.get("duration", 60.0), positive=True)
    auv_radius = data.get("auv_radius")
    if auv_radius is not None:
        auv_radius = _number(source, "auv_radius", auv_radius, positive=True)
    obstacles_raw = data["obstacles"]
    if obstacles_raw is None:
        obstacles_raw = []
    if not isinstance(obstacles_raw, list):
        raise SceneError(f"{source}: field 'obstacles' must be a list, got {obstacles_raw!r}")
    obstacles = tuple(_obstacle(source, f"obstacles[{i}]", o) for i, o in enumerate(obstacles_raw))
    ids = [o.id for o in obstacles]
    dup = sorted({i for i in ids if ids.count(i) > 1})
    if dup:
        raise SceneError(f"{source}: field 'obstacles' has duplicate id(s) {dup}")
    notes = data.get("notes", "")
    if not isinstance(notes, str):
        raise SceneError(f"{source}: field 'notes' must be a string, got {notes!r}")
    return Scene(name, start, target, obstacles, duration, auv_radius, fixed_point, source, notes)


def _number(source: str, fld: str, value: Any, *, positive: bool = False,
            non_negative: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SceneError(f"{source}: field {fld!r} must be a number, got {value!r}")
    number = float(value)
    if not math.isfinite(number):
        raise SceneError(f"{source}: field {fld!r} must be finite, got {value!r}")
    if positive and number <= 0.0:
        raise SceneError(f"{source}: field {fld!r} must be > 0, got {value!r}")
    if non_negative and number < 0.0:
        raise SceneError(f"{source}: field {fld!r} must be >= 0, got {value!r}")
    return number


@overload
def _vector(source: str, fld: str, value: Any, length: Literal[2]) -> tuple[float, float]: ...
@overload
def _vector(source: str, fld: str, value: Any, length: Literal[3]) -> tuple[float, float, float]: ...
def _vector(source: str, fld: str, value: Any, length: int) -> tuple[float, ...]:
    if not isinstance(value, (list, tuple)) or len(value) != length:
        raise SceneError(f"{source}: field {fld!r} must be a list of {length} numbers, got {value!r}")
    return tuple(_number(source, f"{fld}[{i}]", v) for i, v in enumerate(value))


def _obstacle(source: str, where: str, raw: Any) -> ObstacleSpec:
    if not isinstance(raw, dict):
        raise SceneError(f"{source}: field {where!r} must be a mapping, got {raw!r}")
    unknown = set(raw) - _OBSTACLE_KEYS
    if unknown:
        raise SceneError(f"{source}: field {where!r} has unknown key(s) {sorted(unknown)}")
    for key in ("id", "center", "radius"):
        if key not in raw:
            raise SceneError(f"{source}: field {where!r} is missing {key!r}")
    oid = raw["id"]
    if isinstance(oid, bool) or not isinstance(oid, int):
        raise SceneError(f"{source}: field '{where}.id' must be an integer, got {oid!r}")
    center = _vector(source, f"{where}.center", raw["center"], 2)
    radius = _number(source, f"{where}.radius", raw["radius"], positive=True)
    velocity = _vector(source, f"{where}.velocity", raw.get("velocity", [0.0, 0.0]), 2)
    moves_at = _number(source, f"{where}.moves_at", raw.get("moves_at", 0.0), non_negative=True)
    appears_at = _number(source, f"{where}.appears_at", raw.get("appears_at", 0.0), non_negative=True)
    disappears_at = raw.get("disappears_at")
    if disappears_at is not None:
        disappears_at = _number(source, f"{where}.disappears_at", disappears_at)
        if disappears_at <= appears_at:
            raise SceneError(
                f"{source}: field '{where}.disappears_at' must be > appears_at ({appears_at}), "
                f"got {disappears_at!r}"
            )
    changes_raw = raw.get("changes", []) or []
    if not isinstance(changes_raw, list):
        raise SceneError(f"{source}: field '{where}.changes' must be a list, got {changes_raw!r}")
    changes = []
    last = moves_at
    for k, ch in enumerate(changes_raw):
        cw = f"{where}.changes[{k}]"
        if not isinstance(ch, dict) or set(ch) != {"at", "velocity"}:
            raise SceneError(f"{source}: field {cw!r} must be {{at: t, velocity: [vx, vy]}}, got {ch!r}")
        at = _number(source, f"{cw}.at", ch["at"])
        if at <= last:
            raise SceneError(
                f"{source}: field '{cw}.at' must be > {last} (after moves_at and the previous change), "
                f"got {ch['at']!r}"
            )
        last = at
        changes.append(VelocityChange(at, _vector(source, f"{cw}.velocity", ch["velocity"], 2)))
    return ObstacleSpec(oid, center, radius, velocity, moves_at, tuple(changes), appears_at, disappears_at)


def scene_to_dict(scene: Scene) -> dict[str, Any]:
    """The YAML mapping of a scene (inverse of :func:`parse_scene`), e.g. to save a random scene."""
    obstacles = []
    for o in scene.obstacles:
        entry = {"id": o.id, "center": list(o.center), "radius": o.radius, "velocity": list(o.velocity),
                 "moves_at": o.moves_at, "appears_at": o.appears_at, "disappears_at": o.disappears_at}
        if o.changes:
            entry["changes"] = [{"at": c.at, "velocity": list(c.velocity)} for c in o.changes]
        obstacles.append(entry)
    out = {"name": scene.name, "start": list(scene.start), "target": list(scene.target),
           "duration": scene.duration, "obstacles": obstacles}
    if scene.auv_radius is not None:
        out["auv_radius"] = scene.auv_radius
    if scene.fixed_point is not None:
        out["fixed_point"] = list(scene.fixed_point)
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
    "ObstacleSpec",
    "Scene",
    "SceneError",
    "VelocityChange",
    "load_scene",
    "obstacles_at",
    "parse_scene",
    "random_scene",
    "scene_to_dict",
    "shipped_scenes",
]
