"""The plant: Falcon dynamics (SPEC §5) among the scene's moving obstacles (SPEC §9).

Used by the ROS simulator node and by the ROS-free closed loop alike. Time is the simulator's own
state, advanced only by ``step``: nothing here reads a clock.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .config import Timing, Vehicle
from .geometry import clearance
from .models import FalconParams, falcon_rhs, rk4_step, saturate_through_thrusters
from .obstacles import ObstacleState
from .scene import Scene, obstacles_at
from .validation import require_int_at_least, require_positive


@dataclass(frozen=True)
class SimParams:
    """Plant settings. ``dt`` [s] is the control step; the model is integrated with ``substeps``
    RK4 steps inside it (finer than the controllers). ``thruster_saturation`` passes every command
    through the four-thruster allocation f = B⁺τ clipped at ±thrust_max (SPEC §5). ``falcon`` the
    plant's model and ``auv_radius`` [m] its hull circle for the clearance. Defaults from the
    configuration spine; :class:`auv_core.mission.Mission` derives every one but the saturation."""

    dt: float = Timing.period
    substeps: int = Timing.plant_substeps
    thruster_saturation: bool = False
    falcon: FalconParams = field(default_factory=FalconParams)
    auv_radius: float = Vehicle.radius

    def __post_init__(self) -> None:
        require_positive("SimParams.dt", self.dt)
        require_positive("SimParams.auv_radius", self.auv_radius)
        require_int_at_least("SimParams.substeps", self.substeps, 1)
        if not isinstance(self.thruster_saturation, bool):
            raise ValueError(
                f"SimParams.thruster_saturation must be true or false, got {self.thruster_saturation!r}"
            )


class Simulator:
    """State x = (x, y, psi, u, v, r) (ENU pose, FLU body velocities) at time ``t`` [s]."""

    def __init__(self, scene: Scene, params: SimParams | None = None,
                 x0: Sequence[float] | np.ndarray | None = None) -> None:
        self.scene = scene
        self.params = params or SimParams()
        at_rest = np.concatenate([np.asarray(scene.start, dtype=float), np.zeros(3)])
        self.x = at_rest if x0 is None else np.array(x0, dtype=float)
        self.t = 0.0
        self.steps = 0
        self.min_clearance = self.clearance()
        self.collided = self.min_clearance < 0.0
        self.applied_tau = np.zeros(3)

    def obstacles(self) -> list[ObstacleState]:
        """Obstacles present now, with positions and velocities (the one motion definition)."""
        return obstacles_at(self.scene, self.t)

    @property
    def radius(self) -> float:
        """The vehicle's hull radius [m] the clearance is measured from."""
        return self.params.auv_radius

    def clearance(self) -> float:
        """Hull-to-surface distance [m] to the nearest obstacle present now (inf if none)."""
        return clearance(self.x[:2], obstacles_at(self.scene, self.t), self.radius)

    def step(self, tau: Sequence[float] | np.ndarray) -> np.ndarray:
        """Advance one control step under the body wrench τ (N, N, N m) held constant; return x.

        A non-finite τ is refused (the plant must not be poisoned). Clearance is checked at every
        substep, so a collision between control samples is not missed.
        """
        tau = np.asarray(tau, dtype=float).reshape(3)
        if not np.all(np.isfinite(tau)):
            raise ValueError(f"wrench must be finite, got {tau.tolist()}")
        if self.params.thruster_saturation:
            tau = saturate_through_thrusters(tau, self.params.falcon)
        self.applied_tau = tau
        h = self.params.dt / self.params.substeps
        falcon = self.params.falcon

        def rhs(x: Any, u: Any) -> Any:
            return falcon_rhs(x, u, falcon)

        for i in range(self.params.substeps):
            self.x = rk4_step(rhs, self.x, tau, h)
            t_sub = self.t + (i + 1) * h
            gap = clearance(self.x[:2], obstacles_at(self.scene, t_sub), self.radius)
            self.min_clearance = min(self.min_clearance, gap)
        self.steps += 1
        self.t = self.steps * self.params.dt  # no drift from repeated addition
        self.collided = self.collided or self.min_clearance < 0.0
        return self.x

    def distance_to(self, target: Sequence[float] | np.ndarray) -> float:
        """Planar distance [m] from the vehicle to ``target`` (x, y, ...)."""
        return math.hypot(self.x[0] - target[0], self.x[1] - target[1])
