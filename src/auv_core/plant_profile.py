"""Plant profiles: one file that turns the SPEC's ideal plant into a realistic one (issue 11).

A profile (``src/auv_core/profiles/NAME.yaml``, installed with the package, or any path) sets the water
(``current``, the scene format's field), the plant's model mismatch (``plant_model``: scale factors of
:func:`auv_core.models.scaled_falcon`), the thrusters (``thrusters``: ``time_constant`` [s],
``saturation``), the sensing (``sensing``: the fields of :class:`auv_core.sensing.SensingParams`) and
the controllers' settings it needs (``tracker``: :class:`auv_core.tracker.TrackerParams` fields, e.g.
``disturbance_estimation``). :meth:`PlantProfile.mission` builds the :class:`auv_core.mission.Mission`
with all of it; nothing else reads a profile. Every section is optional (absent: ideal). A scene's own
``current`` wins over the profile's (:class:`auv_core.mission.Mission`).

Seeds: a run takes the profile's current and sensing seeds plus ``seed_offset`` (the soak passes the
scene's seed), so runs differ in their noise but each is reproducible.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import MappingProxyType
from typing import Any

from .config import Vehicle
from .mission import Mission
from .models import FalconParams, scaled_falcon
from .scene import Scene, SceneError, _current, load_yaml, read_text_file
from .sensing import SensingParams
from .simulator import MAX_THRUSTER_TIME_CONSTANT_S
from .validation import require_in_range, require_int_at_least, require_non_negative
from .water import CurrentParams

PROFILE_DIR = Path(__file__).resolve().parent / "profiles"
MAX_PROFILE_BYTES = 1 << 16
_KEYS = {"name", "notes", "current", "plant_model", "thrusters", "sensing", "tracker"}
_MODEL_KEYS = {"added_mass", "damping"}
_THRUSTER_KEYS = {"time_constant", "saturation"}
_SENSING_KEYS = {"pose_sigma", "twist_sigma", "delay_steps", "dropout_probability",
                 "obstacle_position_sigma", "obstacle_velocity_sigma", "seed"}
SEED_OFFSET_MAX = 2**62


class ProfileError(ValueError):
    """A profile that cannot be used; the message names the file and the field."""


@dataclass(frozen=True)
class PlantProfile:
    """A loaded profile (see the module docstring). ``current`` None: the profile leaves the water
    still; ``added_mass``, ``damping`` the plant's scale factors (1: the controllers' model);
    ``thruster_time_constant`` [s]; ``thruster_saturation``; ``sensing``; ``tracker`` overrides."""

    name: str
    source: str
    current: CurrentParams | None = None
    added_mass: float = 1.0
    damping: float = 1.0
    thruster_time_constant: float = 0.0
    thruster_saturation: bool = False
    sensing: SensingParams = field(default_factory=SensingParams)
    tracker: Mapping[str, Any] = field(default_factory=dict)

    def plant_model(self, model: FalconParams) -> FalconParams | None:
        """The plant's model for controllers built with ``model`` (None when there is no mismatch)."""
        if self.added_mass == 1.0 and self.damping == 1.0:
            return None
        return scaled_falcon(model, added_mass=self.added_mass, damping=self.damping)

    def sim_overrides(self, seed_offset: int = 0) -> dict[str, Any]:
        """The :class:`auv_core.simulator.SimParams` fields this profile sets, seeds offset."""
        offset = require_int_at_least("seed_offset", seed_offset, 0, SEED_OFFSET_MAX)
        out: dict[str, Any] = {"thruster_time_constant": self.thruster_time_constant,
                               "thruster_saturation": self.thruster_saturation,
                               "sensing": replace(self.sensing, seed=self.sensing.seed + offset)}
        if self.current is not None:
            out["current"] = replace(self.current, seed=self.current.seed + offset)
        return out

    def mission(self, scene: Scene, *, seed_offset: int = 0, vehicle: Vehicle | None = None,
                **kwargs: Any) -> Mission:
        """The mission of ``scene`` on this profile's plant (other Mission arguments in ``kwargs``; its
        ``sim`` / ``tracker`` overrides are merged over the profile's)."""
        vehicle = vehicle or Vehicle()
        sim = {**self.sim_overrides(seed_offset), **dict(kwargs.pop("sim", {}))}
        tracker = {**self.tracker, **dict(kwargs.pop("tracker", {}))}
        return Mission(scene, vehicle=vehicle, plant_model=self.plant_model(vehicle.model), sim=sim,
                       tracker=tracker, **kwargs)

    def summary(self) -> dict[str, Any]:
        """The profile as plain data (for a run's summary.json)."""
        s = self.sensing
        return {
            "name": self.name, "source": self.source,
            "current": None if self.current is None else current_summary(self.current),
            "plant_model": {"added_mass": self.added_mass, "damping": self.damping},
            "thrusters": {"time_constant_s": self.thruster_time_constant,
                          "saturation": self.thruster_saturation},
            "sensing": {"pose_sigma": list(s.pose_sigma), "twist_sigma": list(s.twist_sigma),
                        "delay_steps": s.delay_steps, "dropout_probability": s.dropout_probability,
                        "obstacle_position_sigma": s.obstacle_position_sigma,
                        "obstacle_velocity_sigma": s.obstacle_velocity_sigma, "seed": s.seed},
            "tracker": dict(self.tracker),
        }


def current_summary(current: CurrentParams) -> dict[str, Any]:
    """A current's settings as plain data (summary.json, the sim's outcome file)."""
    return {"velocity": list(current.velocity), "sigma": current.sigma,
            "direction_sigma": current.direction_sigma, "time_constant": current.time_constant,
            "speed_min": current.speed_min, "speed_max": current.speed_max, "seed": current.seed}


def shipped_profiles() -> list[str]:
    """Names of the profiles shipped with the package."""
    return sorted(p.stem for p in PROFILE_DIR.glob("*.yaml"))


def load_profile(name_or_path: str | Path) -> PlantProfile:
    """A shipped profile by name (``realistic``) or a profile YAML by path; every problem is a
    :class:`ProfileError` naming the file and the field."""
    path = Path(name_or_path)
    if not path.suffix and not path.exists():
        path = PROFILE_DIR / f"{name_or_path}.yaml"
        if not path.exists():
            raise ProfileError(f"no shipped profile named {str(name_or_path)!r}; shipped: "
                               f"{shipped_profiles()}")
    source = str(path)
    text = read_text_file(path, source, "profile", MAX_PROFILE_BYTES, ProfileError)
    return parse_profile(load_yaml(text, source, ProfileError), source)


def parse_profile(data: Any, source: str = "<dict>") -> PlantProfile:
    """Validate a profile mapping (as read from YAML) and build a :class:`PlantProfile`."""
    if not isinstance(data, dict):
        raise ProfileError(f"{source}: a profile must be a mapping, got {type(data).__name__}")
    _known(source, "", data, _KEYS)
    name = data.get("name", Path(source).stem)
    if not isinstance(name, str) or not name:
        raise ProfileError(f"{source}: field 'name' must be a non-empty string, got {name!r}")
    try:
        current = None if data.get("current") is None else _current(source, data["current"])
    except SceneError as err:
        raise ProfileError(str(err)) from None
    model = _section(source, "plant_model", data, _MODEL_KEYS)
    thrusters = _section(source, "thrusters", data, _THRUSTER_KEYS)
    sensing = _section(source, "sensing", data, _SENSING_KEYS)
    tracker = _section(source, "tracker", data, None)
    try:
        added_mass = require_in_range("plant_model.added_mass", model.get("added_mass", 1.0), 0.1, 10.0)
        damping = require_in_range("plant_model.damping", model.get("damping", 1.0), 0.1, 10.0)
        lag = require_non_negative("thrusters.time_constant", thrusters.get("time_constant", 0.0),
                                   maximum=MAX_THRUSTER_TIME_CONSTANT_S)
        saturation = thrusters.get("saturation", False)
        if not isinstance(saturation, bool):
            raise ValueError(f"thrusters.saturation must be true or false, got {saturation!r}")
        sensing_kwargs: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v
                                          for k, v in sensing.items()}
        sensing_params = SensingParams(**sensing_kwargs)
    except (TypeError, ValueError) as err:
        raise ProfileError(f"{source}: {err}") from None
    profile = PlantProfile(name, source, current, added_mass, damping, lag, saturation, sensing_params,
                           MappingProxyType(dict(tracker)))
    try:  # the tracker section and the whole combination, as a mission would build them
        profile.mission(Scene("check", (0.0, 0.0, 0.0), (1.0, 0.0, 0.0), ()))
    except (TypeError, ValueError) as err:
        raise ProfileError(f"{source}: {err}") from None
    return profile


def _known(source: str, where: str, data: dict[Any, Any], keys: set[str]) -> None:
    unknown = sorted(str(k) for k in set(data) - keys)
    if unknown:
        raise ProfileError(f"{source}: {'field ' + repr(where) + ' has ' if where else ''}unknown "
                           f"key(s) {unknown} (allowed: {sorted(keys)})")


def _section(source: str, name: str, data: dict[str, Any], keys: set[str] | None) -> dict[str, Any]:
    raw = data.get(name)
    if raw is None:
        return {}
    if not isinstance(raw, dict):
        raise ProfileError(f"{source}: field {name!r} must be a mapping, got {type(raw).__name__}")
    if keys is not None:
        _known(source, name, raw, keys)
    return {str(k): v for k, v in raw.items()}


__all__ = ["PROFILE_DIR", "PlantProfile", "ProfileError", "current_summary", "load_profile",
           "parse_profile", "shipped_profiles"]
