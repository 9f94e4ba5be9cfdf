"""Collision hazard A_s (eq. 4), its rate ΔA_s, the rate threshold A_δ (eq. 8) and the fixed-point
predictor Â_1..Â_Np of the event trigger (SPEC §2, §4).

World frame ENU (REP-103): points [m], velocities [m/s]. ``collision_hazard`` is the one formula; it
takes ``ops`` (``backend.NUMPY`` / ``backend.CASADI``) so the planner OCP and the trigger evaluate
exactly the same expression.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from .backend import CASADI, NUMPY, Ops
from .geometry import obstacle_array, predict_centres
from .obstacles import ObstacleState
from .validation import require_positive


@dataclass(frozen=True)
class HazardParams:
    """Constants of eq. 4 (SPEC §2): gain ``K_t`` [-], exponent ``q`` [-], safe distance ``d_min`` [m],
    distance floor ``eps`` [m] that keeps A_s finite at an obstacle centre."""

    K_t: float = 3.0
    q: float = 2.0
    d_min: float = 0.5
    eps: float = 1e-3

    def __post_init__(self) -> None:
        for name in ("K_t", "d_min", "eps"):
            require_positive(f"HazardParams.{name}", getattr(self, name))
        if not float(self.q) >= 1.0:
            raise ValueError(f"HazardParams.q must be >= 1 (paper: q ≥ 1), got {self.q!r}")


def hazard_residual(px: Any, py: Any, pvx: Any, pvy: Any, ox: Any, oy: Any, wx: Any, wy: Any,
                    params: HazardParams, ops: Ops) -> tuple[Any, Any]:
    """The 2-vector whose squared norm is one term of eq. 4 (SPEC §2):
    ``sqrt(K_t) (d_min/d_j)^(q/2) (v_P − w_j)``.

    ``px, py`` point [m], ``pvx, pvy`` its velocity [m/s]; ``ox, oy, wx, wy`` obstacle centres [m] and
    velocities [m/s] as vectors (numpy arrays or CasADi columns). ``d_j`` is floored at ``eps``. The OCP
    uses this residual directly (Gauss-Newton needs the cost as a sum of squares), so cost and trigger
    share one formula.
    """
    dx, dy = px - ox, py - oy
    d = ops.sqrt(ops.fmax(dx * dx + dy * dy, params.eps**2))
    scale = params.K_t**0.5 * (params.d_min / d) ** (0.5 * params.q)
    return scale * (pvx - wx), scale * (pvy - wy)


def collision_hazard_terms(px: Any, py: Any, pvx: Any, pvy: Any, ox: Any, oy: Any, wx: Any, wy: Any,
                           params: HazardParams, ops: Ops) -> Any:
    """Per-obstacle terms K_t (d_min/d_j)^q ‖v_P − w_j‖² of eq. 4 (SPEC §2), see :func:`hazard_residual`."""
    rx, ry = hazard_residual(px, py, pvx, pvy, ox, oy, wx, wy, params, ops)
    return rx * rx + ry * ry


def collision_hazard_sym(p: ca.SX, v_p: ca.SX, ox: ca.SX, oy: ca.SX, wx: ca.SX, wy: ca.SX, active: ca.SX,
                        params: HazardParams) -> ca.SX:
    """A_s as a CasADi SX expression: obstacle slot j counts with weight ``active[j]`` (0 or 1)."""
    terms = collision_hazard_terms(p[0], p[1], v_p[0], v_p[1], ox, oy, wx, wy, params, CASADI)
    hazard: ca.SX = ca.sum1(active * terms)
    return hazard


def collision_hazard(
    point: Sequence[float] | np.ndarray,
    point_velocity: Sequence[float] | np.ndarray,
    obstacles: Sequence[ObstacleState] | np.ndarray,
    params: HazardParams | None = None,
) -> float:
    """A_s(P, t) of eq. 4 (SPEC §2) for point P [m] moving at ``point_velocity`` [m/s]; ``obstacles``
    as ObstacleStates or as a :func:`geometry.obstacle_array`."""
    params = params or HazardParams()
    if len(obstacles) == 0:
        return 0.0
    o = obstacle_array(obstacles)
    terms = collision_hazard_terms(point[0], point[1], point_velocity[0], point_velocity[1],
                                   o[:, 0], o[:, 1], o[:, 2], o[:, 3], params, NUMPY)
    return float(np.sum(terms))


def hazard_sigma(point: Sequence[float] | np.ndarray, obstacles: Sequence[ObstacleState],
                 params: HazardParams | None = None, elapsed: float = 0.0) -> float:
    """σ_A [(m/s)²]: the standard deviation of A_s(P, t) at a fixed point P (v_P = 0) due to the
    obstacles' estimation errors (docs/SENSING.md), to first order in the centre and second in the
    velocity (at w = 0 the first order vanishes):

        σ_A² = Σ_j (q A_j / d_j)² (σ_p,j² + (σ_w,j τ)²) + (2 K_t (d_min/d_j)^q)² (‖w_j‖² σ_w,j² + σ_w,j⁴)

    with A_j = K_t (d_min/d_j)^q ‖w_j‖² the obstacle's term, τ = ``elapsed`` [s] since the prediction's
    snapshot (its centre error grows by σ_w τ). 0 for obstacles known exactly."""
    params = params or HazardParams()
    sp = np.array([o.position_sigma for o in obstacles], dtype=float)
    sw = np.array([o.velocity_sigma for o in obstacles], dtype=float)
    if not (np.any(sp) or np.any(sw)):
        return 0.0
    o = obstacle_array(obstacles)
    d = np.maximum(np.hypot(point[0] - o[:, 0], point[1] - o[:, 1]), params.eps)
    gain = params.K_t * (params.d_min / d) ** params.q
    w2 = o[:, 2] ** 2 + o[:, 3] ** 2
    a = gain * w2
    var = (params.q * a / d) ** 2 * (sp**2 + (sw * elapsed) ** 2) + (2.0 * gain) ** 2 * (w2 * sw**2 + sw**4)
    return float(np.sqrt(np.sum(var)))


def hazard_rate(a_now: float, a_prev: float, dt: float) -> float:
    """ΔA_s = (A_s(t) − A_s(t − T)) / T [1/s] (SPEC §2)."""
    return (a_now - a_prev) / require_positive("dt", dt)


def hazard_rate_threshold(
    obstacle_speeds: Sequence[float], v_max: float, T: float, K_t: float = 3.0
) -> float:
    """A_δ = (1/T) Σ_j K_t (v_max + ‖w_j‖_max)² (eq. 8, SPEC §2).

    ``obstacle_speeds`` [m/s] are the obstacles' largest known speeds (0 for a static one).
    """
    require_positive("T", T)
    speeds = np.asarray(obstacle_speeds, dtype=float).reshape(-1)
    return float(np.sum(K_t * (v_max + speeds) ** 2) / T)


class FixedPointPredictor:
    """Predicted hazard at the fixed point A (SPEC §4): Â(t) from the obstacles' constant velocity.

    The fixed point does not move (v_P = 0), so only obstacles with a velocity contribute — a static
    obstacle is invisible to it (which is why the trigger also compares the obstacle set).
    """

    def __init__(self, fixed_point: Sequence[float], params: HazardParams | None = None) -> None:
        self.point = (float(fixed_point[0]), float(fixed_point[1]))
        self.params = params or HazardParams()
        self._t0 = 0.0
        self._snapshot: np.ndarray = np.zeros((0, 4))

    def measure(self, obstacles: Sequence[ObstacleState] | np.ndarray) -> float:
        """A_s(A, t) from the measured obstacles at t (ObstacleStates or a geometry.obstacle_array)."""
        return collision_hazard(self.point, (0.0, 0.0), obstacles, self.params)

    def reset(self, t: float, obstacles: Sequence[ObstacleState] | np.ndarray) -> None:
        """Take the obstacle snapshot at the solve time t_k [s] that the prediction extrapolates."""
        self._t0 = float(t)
        self._snapshot = obstacle_array(obstacles)[:, :4].copy()

    def predicted(self, t: float) -> float:
        """Â(t): hazard at A with every obstacle moved at constant velocity from t_k to t."""
        s = self._snapshot
        if s.shape[0] == 0:
            return 0.0
        ox, oy = predict_centres(s[:, 0], s[:, 1], s[:, 2], s[:, 3], t - self._t0)
        terms = collision_hazard_terms(self.point[0], self.point[1], 0.0, 0.0, ox, oy, s[:, 2], s[:, 3],
                                       self.params, NUMPY)
        return float(np.sum(terms))

    def sequence(self, n_p: int, T: float) -> np.ndarray:
        """Â_1 … Â_Np at t_k + i·T, i = 1..N_p."""
        return np.array([self.predicted(self._t0 + i * T) for i in range(1, n_p + 1)])


__all__ = [
    "FixedPointPredictor",
    "HazardParams",
    "collision_hazard",
    "collision_hazard_sym",
    "collision_hazard_terms",
    "hazard_residual",
    "hazard_sigma",
    "hazard_rate",
    "hazard_rate_threshold",
]
