"""The obstacle snapshot shared by the scene, the hazard, the planner, the simulator and the messages."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from .geometry import predict_centres
from .validation import require_finite, require_non_negative, require_positive


@dataclass(frozen=True)
class ObstacleState:
    """One circular obstacle at one instant (SPEC §2), world frame ENU.

    ``center`` [m] and ``velocity`` [m/s] are (x, y) pairs; ``radius`` [m] > 0. ``id`` is stable over
    the obstacle's life, so a consumer can tell "moved" from "replaced". ``position_sigma`` [m] and
    ``velocity_sigma`` [m/s] (≥ 0, default 0: known exactly, as the ground truth) are the standard
    deviations of an estimate (the largest axis of its covariance): a tracked obstacle carries them,
    and the planner inflates it and widens its trigger's dead-band by them (docs/SENSING.md).
    """

    id: int
    center: tuple[float, float]
    radius: float
    velocity: tuple[float, float] = (0.0, 0.0)
    position_sigma: float = 0.0
    velocity_sigma: float = 0.0

    def __post_init__(self) -> None:
        if isinstance(self.id, bool) or not isinstance(self.id, int):
            raise ValueError(f"obstacle id must be an integer, got {self.id!r}")
        object.__setattr__(
            self, "center", _pair(f"obstacle {self.id} center", self.center)
        )
        object.__setattr__(
            self, "velocity", _pair(f"obstacle {self.id} velocity", self.velocity)
        )
        object.__setattr__(
            self, "radius", require_positive(f"obstacle {self.id} radius", self.radius)
        )
        for name in ("position_sigma", "velocity_sigma"):
            object.__setattr__(self, name, require_non_negative(f"obstacle {self.id} {name}",
                                                                getattr(self, name)))

    def predicted(self, dt: float) -> ObstacleState:
        """The same obstacle ``dt`` seconds later under constant velocity (the planner's predictor)."""
        return ObstacleState(self.id, predict_centres(*self.center, *self.velocity, dt), self.radius,
                             self.velocity, self.position_sigma, self.velocity_sigma)

    @property
    def speed(self) -> float:
        """‖w‖ [m/s]."""
        return math.hypot(*self.velocity)


def _pair(name: str, value: Any) -> tuple[float, float]:
    try:
        x, y = value
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a pair [x, y], got {value!r}") from None
    return (require_finite(f"{name}[0]", x), require_finite(f"{name}[1]", y))
