"""What the controllers see of the plant: a navigation solution with Gaussian noise, a delay of k steps
and dropouts, and obstacles with noisy position and velocity (docs/WATER.md, "Sensing").

The sensor samples the true state once per control step (:meth:`Sensor.sample`, called by the
simulator after each step and at t = 0); what it reports at step k is the sample of step k − d with its
noise, or nothing (a dropout, probability p per step, drawn independently of the noise). Before step d
it reports the sample of step 0: the vehicle starts at rest, so its state before t = 0 was the start.
Odometry and obstacle noise use separate random streams (both from ``seed``), so the number of
obstacles does not change the odometry noise. With every σ, the delay and p zero (the default) the
sensor reports the true state exactly.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from .obstacles import ObstacleState
from .validation import require_in_range, require_int_at_least, require_non_negative, require_vector

#: Sane maxima of the noise σ: pose (x [m], y [m], ψ [rad]), twist (u, v [m/s], r [rad/s]); obstacle
#: position [m] and velocity [m/s]; delay [steps]; dropout probability (< 1: a sensor that never
#: reports is no sensor).
MAX_POSE_SIGMA = (10.0, 10.0, 3.15)
MAX_TWIST_SIGMA = (5.0, 5.0, 5.0)
MAX_OBSTACLE_POSITION_SIGMA = 10.0
MAX_OBSTACLE_VELOCITY_SIGMA = 10.0
MAX_DELAY_STEPS = 100
MAX_DROPOUT_PROBABILITY = 0.99
SEED_MAX = 2**63 - 1


@dataclass(frozen=True)
class SensingParams:
    """Sensor errors, all zero by default (the ideal plant). ``pose_sigma`` (x [m], y [m], ψ [rad]) and
    ``twist_sigma`` (u [m/s], v [m/s], r [rad/s]) the standard deviations of white Gaussian noise on the
    navigation solution (pose ENU, twist FLU); ``delay_steps`` k (≤ 100) control steps between sampling
    and report; ``dropout_probability`` p ∈ [0, 0.99] per step of no report; ``obstacle_position_sigma``
    [m] and ``obstacle_velocity_sigma`` [m/s] per axis on each obstacle (ENU); ``seed`` (≥ 0)."""

    pose_sigma: tuple[float, float, float] = (0.0, 0.0, 0.0)
    twist_sigma: tuple[float, float, float] = (0.0, 0.0, 0.0)
    delay_steps: int = 0
    dropout_probability: float = 0.0
    obstacle_position_sigma: float = 0.0
    obstacle_velocity_sigma: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        for name, maxima in (("pose_sigma", MAX_POSE_SIGMA), ("twist_sigma", MAX_TWIST_SIGMA)):
            values = require_vector(f"SensingParams.{name}", getattr(self, name), 3)
            for i, (value, maximum) in enumerate(zip(values, maxima, strict=True)):
                require_non_negative(f"SensingParams.{name}[{i}]", value, maximum=maximum)
            set_(self, name, values)
        set_(self, "delay_steps", require_int_at_least(
            "SensingParams.delay_steps", self.delay_steps, 0, MAX_DELAY_STEPS))
        set_(self, "dropout_probability", require_in_range(
            "SensingParams.dropout_probability", self.dropout_probability, 0.0, MAX_DROPOUT_PROBABILITY))
        set_(self, "obstacle_position_sigma", require_non_negative(
            "SensingParams.obstacle_position_sigma", self.obstacle_position_sigma,
            maximum=MAX_OBSTACLE_POSITION_SIGMA))
        set_(self, "obstacle_velocity_sigma", require_non_negative(
            "SensingParams.obstacle_velocity_sigma", self.obstacle_velocity_sigma,
            maximum=MAX_OBSTACLE_VELOCITY_SIGMA))
        set_(self, "seed", require_int_at_least("SensingParams.seed", self.seed, 0, SEED_MAX))

    @property
    def state_sigma(self) -> np.ndarray:
        """σ of the six reported state components (x, y, ψ, u, v, r)."""
        return np.array(self.pose_sigma + self.twist_sigma)

    @property
    def is_ideal(self) -> bool:
        """The sensor reports the true state and the true obstacles."""
        return (not np.any(self.state_sigma) and self.delay_steps == 0 and self.dropout_probability == 0.0
                and self.obstacle_position_sigma == 0.0 and self.obstacle_velocity_sigma == 0.0)


#: A perfect sensor: the SPEC's ideal plant.
IDEAL_SENSING = SensingParams()


class Sensor:
    """The navigation solution and the obstacle detector of one vehicle (seeded, deterministic)."""

    def __init__(self, params: SensingParams = IDEAL_SENSING) -> None:
        if not isinstance(params, SensingParams):
            raise ValueError(f"Sensor needs SensingParams, got {type(params).__name__}")
        self.params = params
        odometry_seed, obstacle_seed = np.random.SeedSequence(params.seed).spawn(2)
        self._odometry_rng = np.random.default_rng(odometry_seed)
        self._obstacle_rng = np.random.default_rng(obstacle_seed)
        self._samples: deque[np.ndarray] = deque(maxlen=params.delay_steps + 1)
        self._report: np.ndarray | None = None
        self.dropouts = 0

    def sample(self, x_true: np.ndarray) -> np.ndarray | None:
        """Sample the true state (x, y, ψ, u, v, r) now, once per control step; return this step's report
        (the sample of d steps ago with its noise) or None (a dropout)."""
        p = self.params
        x = np.array(x_true, dtype=float).reshape(6)
        if p.is_ideal:
            self._report = x
            return x.copy()
        # Fixed draws per step (6 normals, 1 uniform), whatever is on: the stream is reproducible.
        noise = self._odometry_rng.standard_normal(6) * p.state_sigma
        lost = self._odometry_rng.random() < p.dropout_probability
        self._samples.append(x + noise if np.any(p.state_sigma) else x)
        delayed = self._samples[0]
        if lost:
            self.dropouts += 1
            self._report = None
        else:
            self._report = delayed.copy()
        return None if self._report is None else self._report.copy()

    @property
    def report(self) -> np.ndarray | None:
        """This step's report (as :meth:`sample` last returned it); None for a dropout."""
        return None if self._report is None else self._report.copy()

    def obstacles(self, true: list[ObstacleState]) -> list[ObstacleState]:
        """The obstacles as detected: each centre and velocity with Gaussian noise per axis (ENU), the
        radius exact, each carrying the σ of its errors (``ObstacleState.position_sigma``,
        ``velocity_sigma``: the planner's trigger and inflation use them). Call once per step (each
        call draws new noise)."""
        p = self.params
        if p.obstacle_position_sigma == 0.0 and p.obstacle_velocity_sigma == 0.0:
            return list(true)
        seen = []
        for o in true:
            dc = self._obstacle_rng.standard_normal(2) * p.obstacle_position_sigma
            dw = self._obstacle_rng.standard_normal(2) * p.obstacle_velocity_sigma
            center = (float(o.center[0] + dc[0]), float(o.center[1] + dc[1]))
            velocity = (float(o.velocity[0] + dw[0]), float(o.velocity[1] + dw[1]))
            seen.append(ObstacleState(o.id, center, o.radius, velocity, p.obstacle_position_sigma,
                                      p.obstacle_velocity_sigma))
        return seen


__all__ = ["IDEAL_SENSING", "SensingParams", "Sensor"]
