"""The obstacle snapshot shared by the scene, the hazard, the planner, the simulator and the messages."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from .geometry import predict_centres
from .validation import require_finite, require_positive


@dataclass(frozen=True)
class ObstacleState:
    """One circular obstacle at one instant (SPEC §2), world frame ENU.

    ``center`` [m] and ``velocity`` [m/s] are (x, y) pairs; ``radius`` [m] > 0. ``id`` is stable over
    the obstacle's life, so a consumer can tell "moved" from "replaced".
    """

    id: int
    center: tuple[float, float]
    radius: float
    velocity: tuple[float, float] = (0.0, 0.0)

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

    def predicted(self, dt: float) -> ObstacleState:
        """The same obstacle ``dt`` seconds later under constant velocity (the planner's predictor)."""
        return ObstacleState(self.id, predict_centres(*self.center, *self.velocity, dt), self.radius,
                             self.velocity)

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
