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

#: Sane maxima of the plant settings: control step [s], RK4 substeps per step, hull radius [m].
MAX_DT_S, MAX_SUBSTEPS, MAX_AUV_RADIUS_M = 10.0, 1000, 10.0


def wrench_envelope(falcon: FalconParams) -> np.ndarray:
    """Per axis, the most the thrusters can deliver: thrust_max · Σ_j |B_ij| (surge [N], sway [N],
    yaw [N m]); Falcon's: (1650.7, 1124.7, 630.0). Each axis alone at its bound needs every thruster
    at ±thrust_max, so no wrench beyond this box is physical (the deliverable set, B·[−f_max, f_max]⁴,
    is a smaller zonotope inside it)."""
    b = np.asarray(falcon.thrust_matrix, dtype=float)
    envelope: np.ndarray = falcon.thrust_max * np.abs(b).sum(axis=1)
    return envelope


@dataclass(frozen=True)
class SimParams:
    """Plant settings. ``dt`` [s] is the control step (≤ 10 s); the model is integrated with
    ``substeps`` (≤ 1000) RK4 steps inside it (finer than the controllers). What a command becomes
    before it reaches the model:

    - ``thruster_saturation`` False (default, the ideal plant of the reproductions, the soak and the
      mission figures): each axis clipped to :func:`wrench_envelope`, the most the four thrusters can
      give on that axis. Any wrench the tracker sends (|τ| ≤ its τ_max = (1000, 1000, 500)) passes
      unchanged; a wrench of 1e6 N cannot reach the model.
    - True: the four-thruster allocation f = B⁺τ clipped at ±thrust_max, τ = B f (SPEC §5): what the
      thrusters really deliver. Not the default: the tracker's τ_max box is not inside the deliverable
      set (its corners only to ~58 %), and the 500-scene soak then loses 3 reaches to 2 collisions and
      1 timeout (docs: the tracker would need the thruster bounds as its constraint).

    ``falcon`` the plant's model and ``auv_radius`` [m] (≤ 10 m) its hull circle for the clearance.
    Defaults from the configuration spine; :class:`auv_core.mission.Mission` derives every one but the
    saturation."""

    dt: float = Timing.period
    substeps: int = Timing.plant_substeps
    thruster_saturation: bool = False
    falcon: FalconParams = field(default_factory=FalconParams)
    auv_radius: float = Vehicle.radius

    def __post_init__(self) -> None:
        require_positive("SimParams.dt", self.dt, maximum=MAX_DT_S)
        require_positive("SimParams.auv_radius", self.auv_radius, maximum=MAX_AUV_RADIUS_M)
        require_int_at_least("SimParams.substeps", self.substeps, 1, MAX_SUBSTEPS)
        if not isinstance(self.thruster_saturation, bool):
            raise ValueError(
                f"SimParams.thruster_saturation must be true or false, got {self.thruster_saturation!r}"
            )
        if not isinstance(self.falcon, FalconParams):
            raise ValueError(f"SimParams.falcon must be a FalconParams, got {type(self.falcon).__name__}")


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
        #: ids of the obstacles the hull has touched, at any substep (which obstacle a contact was with)
        self.contact_ids: set[int] = {o.id for o in self.obstacles()
                                      if clearance(self.x[:2], [o], self.radius) < 0.0}
        self.applied_tau = np.zeros(3)
        self.limited_steps = 0  # steps whose command was beyond what the thrusters deliver
        self._envelope = wrench_envelope(self.params.falcon)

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

        A non-finite τ is refused (the plant must not be poisoned); a finite one is bounded by what the
        thrusters deliver (see :class:`SimParams`; ``applied_tau`` is what the model got and
        ``limited_steps`` counts the steps it differed from τ). Clearance is checked at every substep,
        so a collision between control samples is not missed.
        """
        command = np.asarray(tau, dtype=float).reshape(3)
        if not np.all(np.isfinite(command)):
            raise ValueError(f"wrench must be finite, got {command.tolist()}")
        if self.params.thruster_saturation:
            applied = saturate_through_thrusters(command, self.params.falcon)
        else:
            applied = np.clip(command, -self._envelope, self._envelope)
        if not np.array_equal(applied, command):
            self.limited_steps += 1
        self.applied_tau = applied
        h = self.params.dt / self.params.substeps
        falcon = self.params.falcon

        def rhs(x: Any, u: Any) -> Any:
            return falcon_rhs(x, u, falcon)

        for i in range(self.params.substeps):
            self.x = rk4_step(rhs, self.x, applied, h)
            t_sub = self.t + (i + 1) * h
            present = obstacles_at(self.scene, t_sub)
            gap = clearance(self.x[:2], present, self.radius)
            self.min_clearance = min(self.min_clearance, gap)
            if gap < 0.0:
                self.contact_ids.update(o.id for o in present
                                        if clearance(self.x[:2], [o], self.radius) < 0.0)
        self.steps += 1
        self.t = self.steps * self.params.dt  # no drift from repeated addition
        self.collided = self.collided or self.min_clearance < 0.0
        return self.x

    def distance_to(self, target: Sequence[float] | np.ndarray) -> float:
        """Planar distance [m] from the vehicle to ``target`` (x, y, ...)."""
        return math.hypot(self.x[0] - target[0], self.x[1] - target[1])
