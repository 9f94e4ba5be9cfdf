"""A simulated horizontal imaging sonar: beams ray-cast against the circular obstacles (docs/SENSING.md).

The sonar sits at the vehicle's centre, in the horizontal plane of the body frame (FLU, REP-103):
beam b points at θ_b = angle_min + b·Δθ from the bow, counter-clockwise positive, so in the world
frame (ENU) along φ_b = ψ + θ_b. Its range is the first intersection s > 0 of the ray p + s·(cos φ_b,
sin φ_b) with any obstacle circle ‖q − c_j‖ = r_j (occlusion: the nearest circle wins), then

    ρ_b = s_b + ε_b,   ε_b ~ N(0, σ_ρ²)

and per REP-117: +inf when no circle is hit within ``range_max``, −inf when the hit is nearer than
``range_min`` (the blind zone), NaN for a dropped beam (probability ``dropout_probability``), and a
false return (probability ``false_return_probability`` per beam, clutter) replaces the beam by a range
uniform in [range_min, range_max]. Every scan draws the same number of random numbers whatever it
sees, so a seeded sonar in lock-step is bit-for-bit reproducible.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .obstacles import ObstacleState
from .validation import require_in_range, require_int_at_least, require_non_negative, require_positive

#: Sane maxima: beams per scan, range [m], rate [Hz], range noise σ [m].
MAX_BEAMS, MAX_RANGE_M, MAX_RATE_HZ, MAX_RANGE_SIGMA_M = 4096, 1000.0, 100.0, 10.0
SEED_MAX = 2**63 - 1


@dataclass(frozen=True)
class SonarParams:
    """The sonar. ``enabled`` whether the vehicle has one (default False: the simulator scans nothing);
    ``fov`` [rad] ∈ (0, 2π] the horizontal field of view, centred on the bow; ``beams``
    (≥ 2, ≤ 4096) spread evenly over it (for 2π the last beam stops one spacing short of the first);
    ``range_min`` / ``range_max`` [m]; ``rate`` [Hz] scans per second (the simulator scans at the control
    steps nearest that rate: 1/(rate·T) must be a whole number of steps); ``range_sigma`` σ_ρ [m];
    ``dropout_probability`` and ``false_return_probability`` per beam and scan, in [0, 0.5];
    ``seed`` (≥ 0). Defaults: a 360° scanning sonar, 1° beams, 0.1–6 m, every 0.2 s, 2 cm noise, 2 %
    dropouts, 0.2 % false returns."""

    enabled: bool = False
    fov: float = 2.0 * math.pi
    beams: int = 360
    range_min: float = 0.1
    range_max: float = 6.0
    rate: float = 5.0
    range_sigma: float = 0.02
    dropout_probability: float = 0.02
    false_return_probability: float = 0.002
    seed: int = 0

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        if not isinstance(self.enabled, bool):
            raise ValueError(f"SonarParams.enabled must be true or false, got {self.enabled!r}")
        set_(self, "fov", require_in_range("SonarParams.fov", self.fov, 1e-3, 2.0 * math.pi))
        set_(self, "beams", require_int_at_least("SonarParams.beams", self.beams, 2, MAX_BEAMS))
        set_(self, "range_max", require_positive("SonarParams.range_max", self.range_max,
                                                 maximum=MAX_RANGE_M))
        set_(self, "range_min", require_non_negative("SonarParams.range_min", self.range_min,
                                                     maximum=MAX_RANGE_M))
        if not self.range_min < self.range_max:
            raise ValueError(f"SonarParams.range_min ({self.range_min!r} m) must be < range_max "
                             f"({self.range_max!r} m)")
        set_(self, "rate", require_positive("SonarParams.rate", self.rate, maximum=MAX_RATE_HZ))
        set_(self, "range_sigma", require_non_negative("SonarParams.range_sigma", self.range_sigma,
                                                       maximum=MAX_RANGE_SIGMA_M))
        for name in ("dropout_probability", "false_return_probability"):
            set_(self, name, require_in_range(f"SonarParams.{name}", getattr(self, name), 0.0, 0.5))
        set_(self, "seed", require_int_at_least("SonarParams.seed", self.seed, 0, SEED_MAX))

    @property
    def full_circle(self) -> bool:
        return self.fov >= 2.0 * math.pi - 1e-9

    @property
    def angle_increment(self) -> float:
        """Δθ [rad] between beams."""
        return self.fov / self.beams if self.full_circle else self.fov / (self.beams - 1)

    @property
    def angle_min(self) -> float:
        """θ of the first beam [rad] (body frame, from the bow, counter-clockwise)."""
        return -0.5 * self.fov

    @property
    def angles(self) -> np.ndarray:
        """θ_b of every beam [rad], body frame."""
        return self.angle_min + self.angle_increment * np.arange(self.beams)

    def steps_per_scan(self, period: float) -> int:
        """Control steps of ``period`` T [s] between scans: 1/(rate·T), refused unless whole."""
        ratio = 1.0 / (self.rate * float(period))
        steps = round(ratio)
        if steps < 1 or abs(ratio - steps) > 1e-6:
            raise ValueError(f"SonarParams.rate ({self.rate!r} Hz) must divide the control rate "
                             f"(1/T = {1.0 / period:g} Hz): 1/(rate·T) = {ratio:g} is not a whole number")
        return int(steps)


@dataclass(frozen=True)
class Scan:
    """One scan (a sensor_msgs/LaserScan's content): at time ``t`` [s], beam b at body angle
    angle_min + b·angle_increment [rad] measured ``ranges[b]`` [m] (±inf, NaN per REP-117)."""

    t: float
    angle_min: float
    angle_increment: float
    range_min: float
    range_max: float
    ranges: np.ndarray

    @property
    def angles(self) -> np.ndarray:
        return self.angle_min + self.angle_increment * np.arange(len(self.ranges))


def ray_cast(origin: np.ndarray, bearings: np.ndarray, obstacles: list[ObstacleState]) -> np.ndarray:
    """Distance [m] along each world bearing φ [rad] from ``origin`` (x, y) [m] to the first obstacle
    circle it meets (inf: none). From inside a circle the ray meets its far side."""
    out = np.full(len(bearings), np.inf)
    if not obstacles:
        return out
    dx, dy = np.cos(bearings)[:, None], np.sin(bearings)[:, None]
    c = np.array([o.center for o in obstacles], dtype=float)
    r = np.array([o.radius for o in obstacles], dtype=float)
    px, py = origin[0] - c[:, 0], origin[1] - c[:, 1]            # p − c_j, (M,)
    b = dx * px + dy * py                                          # d·(p − c_j), (K, M)
    disc = b * b - (px * px + py * py - r * r)
    root = np.sqrt(np.maximum(disc, 0.0))
    near, far = -b - root, -b + root
    s = np.where(near > 0.0, near, far)
    s = np.where((disc >= 0.0) & (s > 0.0), s, np.inf)
    out = np.asarray(s.min(axis=1), dtype=float)
    return out


class Sonar:
    """The seeded sonar of one vehicle: ``scan(t, pose, obstacles)`` one scan of the true world."""

    def __init__(self, params: SonarParams | None = None) -> None:
        self.params = params or SonarParams()
        if not isinstance(self.params, SonarParams):
            raise ValueError(f"Sonar needs SonarParams, got {type(self.params).__name__}")
        self._rng = np.random.default_rng(self.params.seed)
        self._angles = self.params.angles

    def scan(self, t: float, pose: np.ndarray, obstacles: list[ObstacleState]) -> Scan:
        """The scan at ``t`` [s] from the true ``pose`` (x, y, ψ) (ENU) among the true ``obstacles``."""
        p = self.params
        n = p.beams
        s = ray_cast(np.asarray(pose[:2], dtype=float), float(pose[2]) + self._angles, obstacles)
        # Fixed draws per scan (n normals, 3n uniforms): the stream does not depend on what is seen.
        noise = self._rng.standard_normal(n) * p.range_sigma
        dropped = self._rng.random(n) < p.dropout_probability
        false = self._rng.random(n) < p.false_return_probability
        clutter = p.range_min + (p.range_max - p.range_min) * self._rng.random(n)
        with np.errstate(invalid="ignore"):
            ranges = s + noise
        ranges = np.where(np.isfinite(s) & (s > p.range_max), np.inf, ranges)
        ranges = np.where(np.isfinite(ranges) & (ranges > p.range_max), np.inf, ranges)
        ranges = np.where(np.isfinite(s) & (s < p.range_min), -np.inf, ranges)
        ranges = np.where(np.isfinite(ranges) & (ranges < p.range_min), -np.inf, ranges)
        ranges = np.where(false, clutter, ranges)
        ranges = np.where(dropped, np.nan, ranges)
        return Scan(float(t), p.angle_min, p.angle_increment, p.range_min, p.range_max, ranges)


__all__ = ["Scan", "Sonar", "SonarParams", "ray_cast"]
