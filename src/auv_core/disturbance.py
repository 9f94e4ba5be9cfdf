"""Disturbance observer for offset-free tracking (issue 11): a lumped body wrench d̂ and a filtered state.

The plant is taken as the controllers' model plus an unknown, slowly varying body wrench d (body FLU,
[N, N, N m]) acting beside the thrust:

    M ν̇ + n(ν) = τ + d            (models.falcon_accel at τ + d; η̇ = R(ψ)ν unchanged)

d lumps what the model does not know: an ocean current (the drag acts on ν − ν_c), wrong added mass or
damping, thrust that lags or falls short of the command. Per control step k (period Δt [s]):

    ν̄_k = Φ_ν(x̂_{k−1}, τ_{k−1} + d̂_{k−1}, Δt)         velocity prediction: the model's RK4 step (falcon_step)
    ν̂_k = ν̄_k + K_ν (y_ν,k − ν̄_k)                     K_ν = diag(state_gains[3:]) ∈ (0, 1]³
    d̂_k = sat_D(d̂_{k−1} + L · M (y_ν,k − ν̄_k) / Δt)   L = 1 − exp(−Δt/T_d), D = bound
    ψ̄_k = ψ̂_{k−1} + Δt (r̂_{k−1} + r̂_k)/2,  p̄_k = p̂_{k−1} + Δt (R(ψ̂_{k−1}) ν̂_{k−1} + R(ψ̄_k) ν̂_k)/2
    η̂_k = η̄_k + K_η (y_η,k − η̄_k)  (heading wrapped)  K_η = diag(state_gains[:3]) ∈ (0, 1]³

For a constant d and K_ν = 1, y_ν,k − ν̄_k ≈ Δt M⁻¹(d − d̂_{k−1}), so d̂_k − d = (1 − L)(d̂_{k−1} − d): a
first-order convergence with time constant T_d (``time_constant``). With K_ν < 1 the pair (ε_ν, d̃) has
the error dynamics [[1−K, 1−K], [−L, 1−L]] (in units Δt M⁻¹), determinant 1 − K and trace 2 − K − L:
stable for every K, L ∈ (0, 1]. K < 1 is the noise filter: a measurement enters with weight K, the rest
is the prediction. The pose is predicted by the kinematics from the *estimated* velocities (trapezoidal,
the way a DVL-aided navigation dead-reckons between position fixes), not by the dynamics: a wrong d̂
then biases the pose only through ν̂, which with K_ν = 1 is the measured twist — no bias at all. The
pose filter K_η is a first-order low-pass of the position-fix noise with time constant ≈ Δt(1 − K)/K
about the dead-reckoned track (its lag is only the velocity noise's random walk).

Robustness: a measurement whose innovation exceeds ``innovation_gate`` on any component is not used (the
prediction stands in, d̂ is held), and after ``max_rejections`` consecutive rejections the state is
re-synchronised to the measurement (d̂ kept) — a forged or broken odometry moves d̂ at most by one bounded
step per accepted sample, and never beyond ``bound``. Anti-windup: on an axis whose command τ_{k−1,i}
was at the tracker's box ±τ_max,i, d̂_i is not moved in the direction that would ask for still more thrust
(conditional integration). Nothing non-finite is ever kept.

docs/TRACKING.md ("Disturbance estimation") has how d̂ enters the LMPC and τ_h, and the W bound.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .backend import NUMPY
from .geometry import wrap_angle
from .models import DEFAULT_FALCON, FalconParams, body_to_world_rate, falcon_step
from .validation import require_int_at_least, require_positive, require_vector

#: Sane maxima: observer time constant [s], bound on d̂ (N, N, N m), innovation gates (m, m, rad,
#: m/s, m/s, rad/s), consecutive rejections, measurement delay [steps].
MAX_TIME_CONSTANT_S = 3600.0
MAX_BOUND = 1e5
MAX_GATE = 1e3
MAX_REJECTIONS = 10_000
MAX_DELAY_STEPS = 100


@dataclass(frozen=True)
class ObserverParams:
    """Settings of :class:`DisturbanceObserver` (validated at construction).

    ``time_constant`` T_d [s] of the disturbance estimate (≤ 3600 s); ``bound`` (N, N, N m) the largest
    |d̂_i| (≤ 1e5); ``state_gains`` K (6) ∈ (0, 1] for (x, y, ψ, u, v, r): the weight of a measurement
    against the prediction (all 1: no filtering; default: the pose filtered with K = 0.1 on x, y and 0.2
    on ψ, time constants ≈ 1.8 s and 0.8 s at Δt = 0.2 s, the twist used as measured — a K_ν < 1 biases
    x̂ by the lag of d̂, measured in docs/TRACKING.md); ``innovation_gate`` (m, m, rad, m/s, m/s, rad/s)
    the largest innovation accepted per component; ``max_rejections`` consecutive rejected measurements
    before re-synchronising to the measurement; ``delay_steps`` (≤ 100) control steps by which the
    measurement is late (the navigation solution's latency; 0: current).
    """

    time_constant: float = 1.0
    bound: tuple[float, float, float] = (300.0, 300.0, 100.0)
    state_gains: tuple[float, ...] = (0.1, 0.1, 0.2, 1.0, 1.0, 1.0)
    innovation_gate: tuple[float, ...] = (1.0, 1.0, 0.5, 0.5, 0.5, 1.0)
    max_rejections: int = 5
    delay_steps: int = 0

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "time_constant", require_positive("ObserverParams.time_constant", self.time_constant,
                                                     maximum=MAX_TIME_CONSTANT_S))
        set_(self, "bound", require_vector("ObserverParams.bound", self.bound, 3, positive=True,
                                           maximum=MAX_BOUND))
        gains = require_vector("ObserverParams.state_gains", self.state_gains, 6, positive=True)
        for i, k in enumerate(gains):
            if k > 1.0:
                raise ValueError(f"ObserverParams.state_gains[{i}] must be in (0, 1], got {k!r}")
        set_(self, "state_gains", gains)
        set_(self, "innovation_gate", require_vector("ObserverParams.innovation_gate", self.innovation_gate,
                                                     6, positive=True, maximum=MAX_GATE))
        set_(self, "max_rejections", require_int_at_least("ObserverParams.max_rejections",
                                                          self.max_rejections, 0, MAX_REJECTIONS))
        set_(self, "delay_steps", require_int_at_least("ObserverParams.delay_steps", self.delay_steps, 0,
                                                       MAX_DELAY_STEPS))


class Estimate(NamedTuple):
    """One observer output: ``state`` x̂ (6) [ENU pose, FLU twist], ``disturbance`` d̂ (3) [N, N, N m,
    FLU], ``accepted`` whether the measurement was used (False: rejected by the gate)."""

    state: np.ndarray
    disturbance: np.ndarray
    accepted: bool


class DisturbanceObserver:
    """The observer of the module docstring for one vehicle; :meth:`update` once per control step."""

    def __init__(self, params: ObserverParams | None = None, model: FalconParams = DEFAULT_FALCON, *,
                 sample_time: float, tau_max: Sequence[float] | np.ndarray, estimate_disturbance: bool = True
                 ) -> None:
        self.params = params or ObserverParams()
        self.model = model
        self.sample_time = require_positive("DisturbanceObserver sample_time", sample_time)
        self.estimate_disturbance = bool(estimate_disturbance)
        self._tau_max = np.asarray(tau_max, dtype=float).reshape(3)
        self._bound = np.asarray(self.params.bound, dtype=float)
        self._gains = np.asarray(self.params.state_gains, dtype=float)
        self._gate = np.asarray(self.params.innovation_gate, dtype=float)
        self._inertia = np.asarray(model.inertia, dtype=float)
        self.reset()

    def reset(self) -> None:
        """Forget the state and the estimate (the next measurement starts it again, d̂ = 0)."""
        self._state: np.ndarray | None = None
        self._time = 0.0
        self.disturbance = np.zeros(3)
        self.rejected = 0  # measurements rejected by the gate, in total
        self.resyncs = 0
        self._consecutive = 0
        self._pending: deque[tuple[float, np.ndarray]] = deque()  # (dt [s], τ) since the measured time

    def update(self, t: float, measured: Sequence[float] | np.ndarray,
               tau_applied: Sequence[float] | np.ndarray) -> Estimate:
        """Take the measurement y (6) at time t [s], ``tau_applied`` (3) being the wrench delivered since
        the previous update; return (x̂, d̂, accepted). A non-finite y or τ is refused (ValueError).

        With ``delay_steps`` d the measurement is taken as the state d updates ago: the filter corrects
        the estimate of that time with it and predicts it forward over the d intervals since (the model
        with their wrenches and d̂) to now (a dropout makes one interval two steps long; the alignment is
        then approximate)."""
        y = np.asarray(measured, dtype=float).reshape(6)
        tau = np.asarray(tau_applied, dtype=float).reshape(3)
        if not (np.all(np.isfinite(y)) and np.all(np.isfinite(tau))):
            raise ValueError("DisturbanceObserver.update: measurement and wrench must be finite")
        dt = float(t) - self._time
        if self._state is None or not dt > 0.0:
            # first measurement (or none elapsed): nothing to predict from
            self._state, self._time = y.copy(), float(t)
            self._pending.clear()
            return Estimate(y.copy(), self.disturbance.copy(), True)
        self._time = float(t)
        self._pending.append((dt, tau))
        accepted = True
        if len(self._pending) > self.params.delay_steps:
            interval, delivered = self._pending.popleft()
            accepted = self._correct(y, delivered, interval)
        # (before d updates have passed the sensor still reports the first sample: nothing to correct)
        now = self._state
        assert now is not None
        for interval, delivered in self._pending:
            now = falcon_step(now, delivered + self.disturbance, interval, self.model,
                              self._substeps(interval))
            now[2] = wrap_angle(now[2])
        return Estimate(now.copy(), self.disturbance.copy(), accepted)

    def _substeps(self, dt: float) -> int:
        """RK4 steps for an interval of dt [s]: one per sample time (a dropout spans two)."""
        return max(1, min(1000, int(math.ceil(dt / self.sample_time - 1e-9))))

    def _correct(self, y: np.ndarray, tau: np.ndarray, dt: float) -> bool:
        """Predict the estimate over dt [s] under ``tau`` + d̂ and correct it with y (the update of the
        module docstring); return whether y was accepted by the gate."""
        assert self._state is not None
        substeps = self._substeps(dt)
        previous = self._state
        nu_bar = falcon_step(previous, tau + self.disturbance, dt, self.model, substeps)[3:]
        nu_innovation = y[3:] - nu_bar
        nu_hat = nu_bar + self._gains[3:] * nu_innovation
        pose_bar = self._dead_reckon(previous, nu_hat, dt)
        pose_innovation = y[:3] - pose_bar
        pose_innovation[2] = wrap_angle(pose_innovation[2])
        innovation = np.concatenate([pose_innovation, nu_innovation])
        if not (np.all(np.isfinite(innovation)) and np.all(np.abs(innovation) <= self._gate)):
            self.rejected += 1
            self._consecutive += 1
            predicted = np.concatenate([self._dead_reckon(previous, nu_bar, dt), nu_bar])
            if self._consecutive > self.params.max_rejections or not np.all(np.isfinite(predicted)):
                self._state, self._consecutive = y.copy(), 0  # the model has lost the vehicle: resync
                self.resyncs += 1
            else:
                self._state = predicted
            return False
        self._consecutive = 0
        state = np.concatenate([pose_bar + self._gains[:3] * pose_innovation, nu_hat])
        state[2] = wrap_angle(state[2])
        self._state = state
        if self.estimate_disturbance:
            gain = 1.0 - math.exp(-dt / self.params.time_constant)
            step = gain * self._inertia * innovation[3:] / dt
            # conditional integration: at the box, do not ask for more of what is not there
            at_upper = tau >= self._tau_max * (1.0 - 1e-9)
            at_lower = tau <= -self._tau_max * (1.0 - 1e-9)
            step[(at_upper & (step < 0.0)) | (at_lower & (step > 0.0))] = 0.0
            self.disturbance = np.clip(self.disturbance + step, -self._bound, self._bound)
        return True

    @staticmethod
    def _dead_reckon(previous: np.ndarray, nu: np.ndarray, dt: float) -> np.ndarray:
        """The pose (3) after ``dt`` [s] from ``previous`` (6) with the twist going linearly to ``nu``
        (trapezoidal kinematics η̇ = R(ψ)ν, models.body_to_world_rate)."""
        psi = previous[2] + 0.5 * dt * (previous[5] + nu[2])
        rate0 = body_to_world_rate(previous[2], previous[3:6], NUMPY)
        rate1 = body_to_world_rate(psi, nu, NUMPY)
        return np.array([previous[0] + 0.5 * dt * (rate0[0] + rate1[0]),
                         previous[1] + 0.5 * dt * (rate0[1] + rate1[1]), psi])


__all__ = ["DisturbanceObserver", "Estimate", "ObserverParams"]
