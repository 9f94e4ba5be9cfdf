"""Tracking reference x_D, τ_D from a planned path (SPEC §6, §11 "any path in").

A reference answers one question, vectorised over query times: at times ``t`` (K,) [s], what are the
desired pose, the desired 6-state ``x_D = (x_D, y_D, ψ_D, u_D, v_D = 0, r_D)``, the feed-forward wrench
``τ_D`` and the world-frame derivatives the sliding-mode law τ_h needs (ẋ_D, ẏ_D, ẍ_D, ÿ_D, r_D, ṙ_D)?

Frames: world ENU for positions [m] and heading ψ [rad, counter-clockwise from +x, wrapped to (-π, π]];
body FLU for (u, v, r) [m/s, m/s, rad/s] and τ = (τ_u [N], τ_v [N], τ_r [N m]).

Two sources: :class:`PlanReference` (a :class:`auv_core.plan.Plan`, with planned (v, ω) or bare poses)
and :class:`SineReference` (the analytic sine of Section 5.2: x_D = 0.5 t, y_D = sin 0.5 t).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from .backend import NUMPY, Ops
from .geometry import wrap_angle
from .models import DEFAULT_FALCON, FalconParams, falcon_wrench
from .plan import Plan
from .validation import require_finite, require_non_negative, require_positive

#: Column order of :attr:`ReferenceSample.terms`, the inputs of τ_h (SPEC §7) at each query time.
REFERENCE_TERMS = ("x_D", "y_D", "psi_D", "xdot_D", "ydot_D", "xddot_D", "yddot_D", "r_D", "rdot_D")


@dataclass(frozen=True)
class ReferenceSample:
    """The reference at K query times (SPEC §6); every array has K rows.

    ``times`` (K,) [s]; ``state`` (K, 6) x_D; ``terms`` (K, 9) in the order of :data:`REFERENCE_TERMS`
    (pose, world velocity, world acceleration, r_D, ṙ_D); ``speed_rate`` (K,) u̇_D [m/s²]; ``params`` the
    model of τ_D. :attr:`wrench` (K, 3) τ_D [N, N, N m] is formed at its first use
    (:func:`feedforward_wrench`): the tracker's compiled OCP forms it from (u_D, u̇_D, r_D, ṙ_D) itself.
    """

    times: np.ndarray
    state: np.ndarray
    terms: np.ndarray
    speed_rate: np.ndarray
    params: FalconParams = field(default=DEFAULT_FALCON, repr=False)

    @property
    def pose(self) -> np.ndarray:
        """(K, 3) rows (x_D, y_D, ψ_D)."""
        return self.state[:, :3]

    @cached_property
    def wrench(self) -> np.ndarray:
        """(K, 3) τ_D [N, N, N m], body frame FLU: the model's inverse dynamics at ν_D, ν̇_D (SPEC §6)."""
        return feedforward_wrench(self.state[:, 3], self.speed_rate, self.state[:, 5], self.terms[:, 8],
                                  self.params)


class Reference(Protocol):
    """What the tracker and the loops need of a reference (static typing only): ``sample(times)``."""

    def sample(self, times: npt.ArrayLike) -> ReferenceSample: ...


def feedforward_terms(u_d: Any, udot_d: Any, r_d: Any, rdot_d: Any, params: FalconParams,
                      ops: Ops) -> list[Any]:
    """τ_D (τ_uD [N], τ_vD [N], τ_rD [N m]) from the body reference ν_D = (u_D, 0, r_D) [m/s, m/s, rad/s]
    and its rate (u̇_D, 0, ṙ_D) (SPEC §6): the model's inverse dynamics τ_D = M ν̇_D + n(ν_D), in ``ops``
    (numpy for :func:`feedforward_wrench`, CasADi inside the tracker's OCP: the same numbers).

    With v_D = 0 this is τ_uD = M_x u̇_D + X_u u_D + D_u u_D|u_D|, τ_vD = M_x u_D r_D,
    τ_rD = M_ψ ṙ_D + N_r r_D + D_r r_D|r_D| (the Coriolis term M_x u r is all that sway needs).
    """
    return falcon_wrench([u_d, 0.0, r_d], [udot_d, 0.0, rdot_d], params, ops)


def feedforward_wrench(u_d: float | np.ndarray, udot_d: float | np.ndarray, r_d: float | np.ndarray,
                       rdot_d: float | np.ndarray, params: FalconParams) -> np.ndarray:
    """τ_D (K, 3) [N, N, N m] of :func:`feedforward_terms` for K times (each argument (K,) or a float)."""
    tau = feedforward_terms(u_d, udot_d, r_d, rdot_d, params, NUMPY)
    return np.stack(np.broadcast_arrays(*tau), axis=1)


def _assemble(times: np.ndarray, x: np.ndarray, y: np.ndarray, psi: np.ndarray, speed: np.ndarray,
              speed_rate: np.ndarray, xdot: np.ndarray | float, ydot: np.ndarray, xddot: np.ndarray | float,
              yddot: np.ndarray, r: np.ndarray, rdot: np.ndarray, params: FalconParams) -> ReferenceSample:
    """Pack the per-time columns (a float: the same at every time) into a :class:`ReferenceSample`
    (v_D = 0 by construction).

    One preallocated block, written column by column (the tracker samples every step: SPEC §12); τ_D is
    left to the first use of :attr:`ReferenceSample.wrench`.
    """
    block = np.empty((times.size, 15))
    state, terms = block[:, :6], block[:, 6:]
    state[:, 0], state[:, 1], state[:, 2], state[:, 3], state[:, 4], state[:, 5] = x, y, psi, speed, 0.0, r
    terms[:, :3] = state[:, :3]
    terms[:, 3], terms[:, 4], terms[:, 5], terms[:, 6] = xdot, ydot, xddot, yddot
    terms[:, 7], terms[:, 8] = r, rdot
    return ReferenceSample(times=times, state=state, terms=terms,
                           speed_rate=np.asarray(speed_rate, dtype=float), params=params)


class SineReference:
    """Analytic sine reference of Section 5.2 (SPEC §8 decision): x_D = a t, y_D = A sin(w t).

    Defaults a = 0.5 m/s, A = 1 m, w = 0.5 rad/s. Heading ψ_D = atan2(ẏ, ẋ), u_D = ‖(ẋ, ẏ)‖,
    r_D = (ẋÿ − ẏẍ)/(ẋ² + ẏ²); u̇_D and ṙ_D analytically (no finite differences needed).
    """

    def __init__(
        self,
        x_speed: float = 0.5,
        amplitude: float = 1.0,
        frequency: float = 0.5,
        params: FalconParams = DEFAULT_FALCON,
    ) -> None:
        self.x_speed = require_positive("SineReference.x_speed", x_speed)
        self.amplitude = require_finite("SineReference.amplitude", amplitude)
        self.frequency = require_finite("SineReference.frequency", frequency)
        self.params = params
        self.end_time = np.inf

    def sample(self, times: npt.ArrayLike) -> ReferenceSample:
        """The reference at ``times`` (K,) [s]."""
        t = np.atleast_1d(np.asarray(times, dtype=float))
        a, amp, w = self.x_speed, self.amplitude, self.frequency
        sin, cos = np.sin(w * t), np.cos(w * t)
        x, y = a * t, amp * sin
        # ẋ = a and ẍ = 0 are constants: the products with them are written out (the same numbers)
        yd = amp * w * cos
        ydd = -amp * w * w * sin
        yddd = -amp * w**3 * cos  # x''' = 0
        speed_sq = a * a + yd * yd
        speed = np.sqrt(speed_sq)
        cross = a * ydd  # ẋÿ − ẏẍ
        along = yd * ydd  # ẋẍ + ẏÿ
        speed_rate = along / speed
        r = cross / speed_sq
        # d/dt (cross / speed²): cross' = ẋ y''' − ẏ x''' (the ẍÿ terms cancel), (speed²)' = 2(ẋẍ + ẏÿ).
        rdot = (a * yddd) / speed_sq - cross * 2.0 * along / speed_sq**2
        psi = np.arctan2(yd, a)
        return _assemble(t, x, y, psi, speed, speed_rate, a, yd, 0.0, ydd, r, rdot, self.params)


def inputs_from_poses(times: npt.ArrayLike, poses: npt.ArrayLike) -> np.ndarray:
    """(v, ω) per segment (K-1, 2) from consecutive poses and stamps (SPEC §6, a bare nav_msgs/Path).

    Each segment is taken as a constant-(v, ω) arc: ω = wrap(Δψ)/Δt, and v from the chord projected on
    the mid-arc heading ψ_i + Δψ/2 divided by sinc(Δψ/2) (exact for a unicycle arc; the sign of the
    projection gives reversing segments a negative v).
    """
    times = np.asarray(times, dtype=float)
    poses = np.asarray(poses, dtype=float).reshape(-1, 3)
    dt = np.diff(times)
    dpsi = wrap_angle(np.diff(poses[:, 2]))
    mid = poses[:-1, 2] + 0.5 * dpsi
    along = np.diff(poses[:, 0]) * np.cos(mid) + np.diff(poses[:, 1]) * np.sin(mid)
    arc_factor = np.sinc(0.5 * dpsi / np.pi)  # np.sinc(x) = sin(πx)/(πx)
    return np.stack([along / (dt * arc_factor), dpsi / dt], axis=1)


def arc_end(pose: Sequence[float] | np.ndarray, v: float, omega: float, duration: float) -> np.ndarray:
    """Pose (x, y, ψ) after ``duration`` [s] on the unicycle arc of constant (v, ω) from ``pose``."""
    turn = omega * duration
    heading = pose[2] + 0.5 * turn
    chord = v * duration * np.sinc(0.5 * turn / np.pi)
    return np.array([pose[0] + chord * np.cos(heading), pose[1] + chord * np.sin(heading),
                     float(wrap_angle(pose[2] + turn))])


def extend_plan(plan: Plan, seconds: float) -> Plan:
    """``plan`` continued for ``seconds`` [s] past its end at its last (v, ω) (beyond SPEC §6).

    A receding-horizon planner replaces its plan before the end, but the tracker's horizon looks
    past that end; holding the last pose at rest there makes it brake before every re-plan. With
    the continuation it keeps going until the next plan arrives; a plan ending at rest (the goal)
    continues at rest. ``seconds = 0`` returns ``plan`` unchanged (SPEC: hold the last pose).
    """
    seconds = require_non_negative("extend_plan seconds", seconds)
    if seconds == 0.0 or len(plan) < 2:
        return plan
    inputs = plan.inputs if plan.inputs is not None else inputs_from_poses(plan.times, plan.poses)
    v, omega = inputs[-1]
    end = arc_end(plan.poses[-1], v, omega, seconds)
    return Plan(np.append(plan.times, plan.end_time + seconds), np.vstack([plan.poses, end]),
                np.vstack([inputs, inputs[-1:]]))


def time_parameterise(
    poses: npt.ArrayLike,
    start_time: float,
    nominal_speed: float = 0.3,
    nominal_yaw_rate: float = 0.5,
    min_segment_time: float = 1e-3,
) -> Plan:
    """A :class:`Plan` from poses without usable stamps (SPEC §11 "any path in").

    Each segment gets Δt = max(chord / nominal_speed [m/s], |Δψ| / nominal_yaw_rate [rad/s],
    min_segment_time [s]); stamps start at ``start_time`` [s]. Consecutive duplicate poses are dropped
    (a zero-length, zero-turn segment carries no motion and would give Δt = 0).
    """
    nominal_speed = require_positive("nominal_speed", nominal_speed)
    nominal_yaw_rate = require_positive("nominal_yaw_rate", nominal_yaw_rate)
    min_segment_time = require_positive("min_segment_time", min_segment_time)
    path = np.asarray(poses, dtype=float).reshape(-1, 3)
    if path.shape[0] == 0:
        raise ValueError("path has no poses")
    chord = np.hypot(np.diff(path[:, 0]), np.diff(path[:, 1]))
    turn = np.abs(wrap_angle(np.diff(path[:, 2])))
    keep = np.concatenate([[True], (chord > 1e-9) | (turn > 1e-9)])
    path, chord, turn = path[keep], chord[keep[1:]], turn[keep[1:]]
    dt = np.maximum(np.maximum(chord / nominal_speed, turn / nominal_yaw_rate), min_segment_time)
    times = require_finite("start_time", start_time) + np.concatenate([[0.0], np.cumsum(dt)])
    return Plan(times=times, poses=path)


def plan_from_stamped_poses(
    stamps: npt.ArrayLike,
    poses: np.ndarray,
    *,
    start_time: float,
    nominal_speed: float = 0.3,
    nominal_yaw_rate: float = 0.5,
) -> Plan:
    """A :class:`Plan` from the contents of a nav_msgs/Path: stamps (K,) [s] and poses (K, 3) rows
    (x [m], y [m], ψ [rad]), world frame ENU.

    Strictly increasing stamps are used as they are; otherwise (all zero, or not increasing — another
    planner that does not time its path) the path is re-timed at the nominal speed from ``start_time``.
    """
    stamps = np.asarray(stamps, dtype=float).reshape(-1)
    if has_own_timing(stamps):
        return Plan(times=stamps, poses=poses)
    return time_parameterise(poses, start_time, nominal_speed, nominal_yaw_rate)


def has_own_timing(stamps: npt.ArrayLike) -> bool:
    """Whether a path's stamps (K,) [s] time it (strictly increasing, or one positive stamp): such a
    path is used as timed; any other is re-timed at a nominal speed (:func:`plan_from_stamped_poses`)."""
    stamps = np.asarray(stamps, dtype=float).reshape(-1)
    if stamps.size > 1:
        return bool(np.all(np.diff(stamps) > 0.0))
    return stamps.size == 1 and bool(stamps[0] > 0.0)


class PlanReference:
    """Reference from a :class:`Plan` (SPEC §6).

    Segment i, t ∈ [t_i, t_{i+1}), is the unicycle arc from pose i under its (v_i, ω_i) (planned, or from
    :func:`inputs_from_poses`): ψ_D = ψ_i + ω_i τ, position along the arc (closed form, so the pose is
    exact wherever the planner's model is). u_D = v_i, r_D = ω_i, and u̇_D, ṙ_D by forward finite
    differences of the segment inputs (zero in the last segment). Before the first stamp the first pose
    and after the last stamp the last pose are held at rest (ν_D = 0, τ_D = 0).
    """

    def __init__(self, plan: Plan, params: FalconParams = DEFAULT_FALCON) -> None:
        self.plan = plan
        self.params = params
        self.end_time = plan.end_time
        times, poses = plan.times, plan.poses
        if len(plan) == 1:
            inputs = np.zeros((0, 2))
        elif plan.inputs is not None:
            inputs = plan.inputs
        else:
            inputs = inputs_from_poses(times, poses)
        self._times = times
        self._poses = poses
        self._v = inputs[:, 0]
        self._w = inputs[:, 1]
        dt = np.diff(times)
        if inputs.shape[0] > 0:
            self._vdot = np.append(np.diff(self._v) / dt[:-1], 0.0)
            self._wdot = np.append(np.diff(self._w) / dt[:-1], 0.0)
        else:
            self._vdot = self._wdot = np.zeros(0)
        # Per plan, once: one row per interval of searchsorted(times, t, "right") — 0 before the first
        # stamp, i for segment i − 1, len(times) after the last stamp — of (base x, y, ψ, segment start
        # t_i, v, ω, v̇, ω̇); the two hold rows are at rest. A sample is then one gather.
        nseg = self._v.size
        table = np.zeros((nseg + 2, 8))
        table[0, :3], table[-1, :3] = poses[0], poses[-1]
        table[0, 3], table[-1, 3] = times[0], times[-1]
        table[1:-1, :3], table[1:-1, 3] = poses[:nseg], times[:nseg]
        table[1:-1, 4:] = np.stack([self._v, self._w, self._vdot, self._wdot], axis=1)
        self._table = table

    def sample(self, times: npt.ArrayLike) -> ReferenceSample:
        """The reference at ``times`` (K,) [s], vectorised (one searchsorted, one gather, no Python loop)."""
        t = np.atleast_1d(np.asarray(times, dtype=float))
        rows = self._table[np.searchsorted(self._times, t, side="right")]
        # inside the plan (and NaN, which propagates as it did): t − t_i along the segment; else at rest
        moving = ~((t < self._times[0]) | (t >= self._times[-1]))
        v, w, vdot, wdot = rows[:, 4], rows[:, 5], rows[:, 6], rows[:, 7]
        tau = np.where(moving, t - rows[:, 3], 0.0)
        turn = w * tau
        chord_heading = rows[:, 2] + 0.5 * turn
        chord = v * tau * np.sinc(0.5 * turn / np.pi)
        x = rows[:, 0] + chord * np.cos(chord_heading)
        y = rows[:, 1] + chord * np.sin(chord_heading)
        psi = rows[:, 2] + turn
        c, s = np.cos(psi), np.sin(psi)
        xd, yd = v * c, v * s
        xdd = vdot * c - v * w * s
        ydd = vdot * s + v * w * c
        return _assemble(t, x, y, wrap_angle(psi), v, vdot, xd, yd, xdd, ydd, w, wdot, self.params)


def station_reference(pose: npt.ArrayLike, params: FalconParams = DEFAULT_FALCON) -> PlanReference:
    """Hold station at ``pose`` (x [m], y [m], ψ [rad]) at rest, for all time."""
    single = Plan(times=np.array([0.0]), poses=np.asarray(pose, dtype=float).reshape(1, 3))
    return PlanReference(single, params)


__all__ = [
    "REFERENCE_TERMS",
    "PlanReference",
    "ReferenceSample",
    "SineReference",
    "feedforward_terms",
    "feedforward_wrench",
    "inputs_from_poses",
    "has_own_timing",
    "plan_from_stamped_poses",
    "station_reference",
    "time_parameterise",
]
