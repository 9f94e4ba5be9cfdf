"""Plane geometry shared by the planner, the tracker, the simulator and the runs: the one place for each job.

World frame ENU (REP-103): positions [m], velocities [m/s], headings [rad] counter-clockwise from +x.
Obstacles are circles; a set of them at one instant is an *obstacle array*, rows
(x [m], y [m], vx [m/s], vy [m/s], radius [m]) — built once per step and shared by every consumer.

- :func:`wrap_angle`: a heading (difference) to (−π, π], numpy or CasADi.
- :func:`obstacle_array`: ObstacleStates -> the array.
- :func:`predict_centres`: constant-velocity prediction of centres, the one formula (numpy or CasADi).
- :func:`gaps`, :func:`clearance`: vehicle hull to obstacle surface, at one instant or along predicted
  motion (sampled points; a caller checks *between* samples by passing its dense path, see
  :func:`unicycle_rollout`); :func:`gaps_to_centres` its formula, with each point's own centres (the
  plant's substeps against the scene's motion).
- :func:`unicycle_rollout`: the planner's kinematic model (SPEC §1) integrated by RK4, at the samples or
  with substeps in between, numpy or CasADi.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np
import numpy.typing as npt

from .backend import CASADI, Ops, ops_for
from .models import rk4_step, unicycle_rhs

if TYPE_CHECKING:  # obstacles imports this module
    from .obstacles import ObstacleState

#: Columns of an obstacle array.
OBSTACLE_COLUMNS = ("x", "y", "vx", "vy", "radius")


def wrap_angle(angle: Any, ops: Ops | None = None) -> Any:
    """``angle`` [rad] (scalar, array or CasADi expression) wrapped to (−π, π].

    numpy: exact modular arithmetic. CasADi: atan2(sin, cos), whose derivative is exactly 1, so an OCP
    can wrap a heading error without unwrapping its reference.
    """
    ops = ops or ops_for(angle)
    if ops is CASADI:
        return ca.atan2(ca.sin(angle), ca.cos(angle))
    wrapped = angle - 2.0 * np.pi * np.ceil((np.asarray(angle) - np.pi) / (2.0 * np.pi))
    return float(wrapped) if isinstance(angle, (int, float)) else wrapped


def obstacle_array(obstacles: Sequence[ObstacleState] | np.ndarray) -> np.ndarray:
    """Rows (x, y, vx, vy, radius) [m, m, m/s, m/s, m], one per obstacle (``ObstacleState``s or an array
    already, returned as it is)."""
    if isinstance(obstacles, np.ndarray):
        return obstacles
    return np.array([(*ob.center, *ob.velocity, ob.radius) for ob in obstacles], dtype=float).reshape(-1, 5)


def predict_centres(x: Any, y: Any, vx: Any, vy: Any, dt: Any) -> tuple[Any, Any]:
    """Centres (x + vx·dt, y + vy·dt) [m] after ``dt`` [s] at constant velocity (the planner's predictor,
    SPEC §3). Broadcasts like its arguments: numpy arrays or CasADi expressions."""
    return x + vx * dt, y + vy * dt


def predicted_centres(o: np.ndarray, dt: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Centres of the obstacle array ``o`` (M rows) at offsets ``dt`` (K,) [s]: two (K, M) arrays."""
    offsets = np.asarray(dt, dtype=float).reshape(-1, 1)
    return predict_centres(o[None, :, 0], o[None, :, 1], o[None, :, 2], o[None, :, 3], offsets)


def gaps(points: npt.ArrayLike, obstacles: Sequence[ObstacleState] | np.ndarray, r_auv: float,
         dt: npt.ArrayLike | None = None) -> np.ndarray:
    """Hull-to-surface distance ‖p_k − c_j(t_k)‖ − r_j − r_auv [m], shape (K, M), negative inside.

    ``points`` (K, ≥2) positions; ``obstacles`` ObstacleStates or an obstacle array at time 0;
    ``dt`` (K,) [s] the points' times after that instant (constant-velocity prediction), or None for
    all points at that instant.
    """
    o = obstacle_array(obstacles)
    if dt is None:
        ox, oy = o[None, :, 0], o[None, :, 1]
    else:
        ox, oy = predicted_centres(o, dt)
    return gaps_to_centres(points, ox, oy, o[None, :, 4], r_auv)


def gaps_to_centres(points: npt.ArrayLike, ox: np.ndarray, oy: np.ndarray, radius: np.ndarray,
                    r_auv: float) -> np.ndarray:
    """:func:`gaps` with the obstacles' centres given per point: ‖p_k − (ox_kj, oy_kj)‖ − r_j − r_auv
    [m], (K, M). ``points`` (K, ≥2); ``ox``, ``oy`` [m] broadcastable to (K, M) (e.g. each obstacle
    where the scene moves it at point k's time); ``radius`` (M,) [m]."""
    p = np.asarray(points, dtype=float).reshape(-1, np.shape(points)[-1])
    distance: np.ndarray = np.hypot(p[:, 0:1] - ox, p[:, 1:2] - oy) - radius - r_auv
    return distance


def clearance(points: npt.ArrayLike, obstacles: Sequence[ObstacleState] | np.ndarray, r_auv: float,
              dt: npt.ArrayLike | None = None) -> float:
    """The smallest of :func:`gaps` [m]: +inf without obstacles. ``points`` may be one (x, y, ...)."""
    o = obstacle_array(obstacles)
    if o.shape[0] == 0:
        return math.inf
    return float(gaps(np.atleast_2d(np.asarray(points, dtype=float)), o, r_auv, dt).min())


def unicycle_rollout(p0: Any, inputs: Sequence[Any] | np.ndarray, T: float, substeps: int = 1,
                     ops: Ops | None = None) -> list[Any] | np.ndarray:
    """Poses of the planner model (SPEC §1) from ``p0`` (x, y, ψ) under ``inputs`` (v [m/s], ω [rad/s])
    each held over T [s], integrated by RK4 with ``substeps`` equal steps per interval.

    numpy: an array (N·substeps + 1, 3), the first row ``p0``. CasADi (``ops=CASADI``, ``inputs`` a list
    of 2-vectors): the list of the N·substeps + 1 pose expressions.
    """
    ops = ops or ops_for(p0)
    h = T / substeps

    def rhs(x: Any, u: Any) -> Any:
        return unicycle_rhs(x, u, ops)

    if ops is CASADI:
        expressions = [p0]
        for u in inputs:
            for _ in range(substeps):
                expressions.append(rk4_step(rhs, expressions[-1], u, h))
        return expressions
    rows = np.asarray(inputs, dtype=float).reshape(-1, 2)
    poses = np.empty((rows.shape[0] * substeps + 1, 3))
    poses[0] = p0
    k = 0
    for u in rows:
        for _ in range(substeps):
            poses[k + 1] = rk4_step(rhs, poses[k], u, h)
            k += 1
    return poses


__all__ = [
    "OBSTACLE_COLUMNS",
    "clearance",
    "gaps",
    "gaps_to_centres",
    "obstacle_array",
    "predict_centres",
    "predicted_centres",
    "unicycle_rollout",
    "wrap_angle",
]
