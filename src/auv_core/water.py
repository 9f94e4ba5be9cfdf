"""The water the vehicle moves in: a horizontal ocean current in the world frame (ENU), constant or with
first-order Gauss–Markov variation of its speed and direction (the convention of uuv_simulator: a mean,
limits, a noise level and a time constant), seeded and deterministic.

The process (docs/WATER.md): speed s and direction θ (ENU, counter-clockwise from +x) each follow

    ds = −(s − s̄)/T_c dt + σ √(2/T_c) dW,        dθ = −(θ − θ̄)/T_c dt + σ_θ √(2/T_c) dW',

whose stationary standard deviations are σ and σ_θ and whose autocorrelation is exp(−|τ|/T_c). They are
stepped with the exact discretisation x_{k+1} = x̄ + φ (x_k − x̄) + σ √(1 − φ²) ξ_k, φ = exp(−Δt/T_c),
ξ_k ~ N(0, 1), so the statistics do not depend on the step Δt (uuv_simulator's Euler step does). The
speed is then clipped to [speed_min, speed_max] (uuv_simulator's limits). The process starts at its
mean (s̄, θ̄) = (|v̄|, atan2(v̄_y, v̄_x)). The velocity is v_c = s (cos θ, sin θ) [m/s, ENU].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .validation import (
    require_finite,
    require_int_at_least,
    require_non_negative,
    require_positive,
    require_vector,
)

#: Sane maxima: current speed [m/s] (the strongest tidal races run at ~5 m/s), direction variation
#: [rad], time constant [s] (a day), step [s].
MAX_CURRENT_SPEED = 5.0
MAX_DIRECTION_SIGMA = math.pi
MAX_TIME_CONSTANT_S = 86_400.0
MAX_STEP_S = 3600.0
SEED_MAX = 2**63 - 1


@dataclass(frozen=True)
class CurrentParams:
    """An ocean current (world frame ENU). ``velocity`` (v̄_x, v̄_y) [m/s] the mean (default no
    current); ``sigma`` [m/s] the stationary standard deviation of the speed about |v̄| (0: constant
    speed); ``direction_sigma`` [rad] that of the direction about atan2(v̄_y, v̄_x) (0: constant
    direction); ``time_constant`` T_c [s] the correlation time of both; the speed is clipped to
    [``speed_min``, ``speed_max``] [m/s] (≤ 5 m/s); ``seed`` the random stream's (≥ 0)."""

    velocity: tuple[float, float] = (0.0, 0.0)
    sigma: float = 0.0
    direction_sigma: float = 0.0
    time_constant: float = 60.0
    speed_min: float = 0.0
    speed_max: float = MAX_CURRENT_SPEED
    seed: int = 0

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        velocity = require_vector("CurrentParams.velocity", self.velocity, 2, maximum=MAX_CURRENT_SPEED)
        set_(self, "velocity", velocity)
        set_(self, "sigma", require_non_negative(
            "CurrentParams.sigma", self.sigma, maximum=MAX_CURRENT_SPEED))
        set_(self, "direction_sigma", require_non_negative(
            "CurrentParams.direction_sigma", self.direction_sigma, maximum=MAX_DIRECTION_SIGMA))
        set_(self, "time_constant", require_positive(
            "CurrentParams.time_constant", self.time_constant, maximum=MAX_TIME_CONSTANT_S))
        set_(self, "speed_min", require_non_negative(
            "CurrentParams.speed_min", self.speed_min, maximum=MAX_CURRENT_SPEED))
        set_(self, "speed_max", require_non_negative(
            "CurrentParams.speed_max", self.speed_max, maximum=MAX_CURRENT_SPEED))
        set_(self, "seed", require_int_at_least("CurrentParams.seed", self.seed, 0, SEED_MAX))
        if self.speed_min > self.speed_max:
            raise ValueError(f"CurrentParams.speed_min ({self.speed_min!r}) must be <= speed_max "
                             f"({self.speed_max!r})")
        if not self.speed_min <= self.mean_speed <= self.speed_max:
            raise ValueError(f"CurrentParams.velocity: its speed {self.mean_speed:.6g} m/s must lie in "
                             f"[speed_min, speed_max] = [{self.speed_min!r}, {self.speed_max!r}]")

    @property
    def mean_speed(self) -> float:
        """|v̄| [m/s]."""
        return math.hypot(*self.velocity)

    @property
    def mean_direction(self) -> float:
        """atan2(v̄_y, v̄_x) [rad, ENU] (0 for no mean current)."""
        return math.atan2(self.velocity[1], self.velocity[0])

    @property
    def varies(self) -> bool:
        """Whether the Gauss–Markov variation is on (a σ > 0)."""
        return self.sigma > 0.0 or self.direction_sigma > 0.0

    @property
    def is_still_water(self) -> bool:
        """No current at all, ever (the ideal plant's water)."""
        return self.mean_speed == 0.0 and not self.varies


#: Still water: the SPEC's ideal plant.
STILL_WATER = CurrentParams()


class OceanCurrent:
    """The current now: ``velocity`` (ENU) [m/s], advanced by ``step(dt)``; seeded, deterministic."""

    def __init__(self, params: CurrentParams = STILL_WATER) -> None:
        if not isinstance(params, CurrentParams):
            raise ValueError(f"OceanCurrent needs CurrentParams, got {type(params).__name__}")
        self.params = params
        self._rng = np.random.default_rng(params.seed)
        self.speed = params.mean_speed
        self.direction = params.mean_direction
        self._velocity = (float(params.velocity[0]), float(params.velocity[1]))

    @property
    def velocity(self) -> tuple[float, float]:
        """(v_c,x, v_c,y) [m/s] ENU now."""
        return self._velocity

    def step(self, dt: float) -> tuple[float, float]:
        """Advance the process by ``dt`` [s] (exact discretisation) and return the new velocity."""
        dt = require_positive("OceanCurrent.step dt", dt, maximum=MAX_STEP_S)
        p = self.params
        if not p.varies:
            return self._velocity
        phi = math.exp(-dt / p.time_constant)
        gain = math.sqrt(max(0.0, 1.0 - phi * phi))
        xi = self._rng.standard_normal(2)  # always two draws: the stream does not depend on which σ is on
        speed = p.mean_speed + phi * (self.speed - p.mean_speed) + p.sigma * gain * float(xi[0])
        self.speed = min(max(speed, p.speed_min), p.speed_max)
        self.direction = (p.mean_direction + phi * (self.direction - p.mean_direction)
                          + p.direction_sigma * gain * float(xi[1]))
        self._velocity = (self.speed * math.cos(self.direction), self.speed * math.sin(self.direction))
        require_finite("OceanCurrent.velocity", self._velocity[0])
        return self._velocity


__all__ = ["MAX_CURRENT_SPEED", "STILL_WATER", "CurrentParams", "OceanCurrent"]
