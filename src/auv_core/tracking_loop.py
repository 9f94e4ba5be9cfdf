"""Tracker + plant closed loop without ROS (Section 5.2 reproduction, tests, benchmark; SPEC §8).

The plant is the Falcon model of :mod:`auv_core.models` integrated by RK4 with ``substeps`` steps per
control period (finer than the controller's own single-step prediction); the wrench is held constant
over each period (zero-order hold). States: world ENU pose, body FLU velocities.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .ismc import IsmcController
from .models import DEFAULT_FALCON, FalconParams, falcon_step


@dataclass(frozen=True)
class TrackingRun:
    """One closed-loop run: ``times`` (K,) [s], ``states`` (K+1, 6) incl. the final one, ``taus`` (K, 3),
    ``references`` (K+1, 6) x_D at the state times, and for the LMPC the per-step results (else empty)."""

    times: np.ndarray
    states: np.ndarray
    taus: np.ndarray
    references: np.ndarray
    steps: list


class SaturatedIsmc:
    """τ_h alone (SPEC §7) as a controller with the tracker's ``step(t, x)`` shape, clipped to τ_max."""

    def __init__(self, reference, tau_max, gains=None, model: FalconParams = DEFAULT_FALCON):
        self._ctrl = IsmcController(gains, model)
        self._reference = reference
        self._tau_max = np.asarray(tau_max, dtype=float)

    @property
    def integral(self) -> np.ndarray:
        """z = ∫e (3,) of the sliding surface."""
        return self._ctrl.integral.copy()

    def step(self, t: float, x):
        """sat(τ_h) (3,) [N, N, N m] at time t [s] and measured state x (6,)."""
        law = self._ctrl.step(t, x, self._reference.sample([t]).terms[0])
        return np.clip(law.tau_h, -self._tau_max, self._tau_max)


def run_tracking_loop(controller, reference, x0, steps: int, sample_time: float, substeps: int = 10,
                      model: FalconParams = DEFAULT_FALCON) -> TrackingRun:
    """Run ``steps`` control periods of T = ``sample_time`` [s] of ``controller.step(t, x)`` (an
    LmpcTracker or SaturatedIsmc) against the plant, from x0 (6,) at t = 0; ``reference`` only labels
    the run (its x_D at the state times). The tracker alone, on a given reference; for the loop through
    the planner as well see :func:`auv_core.closed_loop.run_closed_loop`.

    Time is accumulated by repeated addition like the reference data (SPEC §8, ref_sine.csv).
    """
    x = np.asarray(x0, dtype=float).copy()
    times, states, taus, results = [], [x.copy()], [], []
    t = 0.0
    for _ in range(steps):
        out = controller.step(t, x)
        tau = getattr(out, "tau", out)
        if hasattr(out, "tau"):
            results.append(out)
        times.append(t)
        taus.append(np.asarray(tau, dtype=float))
        x = falcon_step(x, tau, sample_time, model, substeps)
        states.append(x.copy())
        t += sample_time
    all_times = np.array(times + [t])
    return TrackingRun(
        times=np.array(times),
        states=np.array(states),
        taus=np.array(taus),
        references=reference.sample(all_times).state,
        steps=results,
    )


__all__ = ["SaturatedIsmc", "TrackingRun", "run_tracking_loop"]
