"""Tracker + plant closed loop without ROS (Section 5.2 reproduction, tests, benchmark; SPEC §8).

The plant is the Falcon model of :mod:`auv_core.models` integrated by RK4 with ``substeps`` steps per
control period (finer than the controller's own single-step prediction); the wrench is held constant
over each period (zero-order hold). States: world ENU pose, body FLU velocities.

Or the plant is a :class:`auv_core.simulator.Simulator` (``plant=``, with an obstacle-free scene): the one
plant of the missions, with its current, model mismatch, thruster lag and sensing (issue 11); the
controller then sees ``plant.measure()`` and, on a dropout (None), the previous wrench stays applied.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from .ismc import IsmcController, IsmcGains
from .models import DEFAULT_FALCON, FalconParams, falcon_step

if TYPE_CHECKING:  # types only: this module does not import these at run time
    from .reference import Reference
    from .tracker import TrackerStep


@dataclass(frozen=True)
class TrackingRun:
    """One closed-loop run: ``times`` (K,) [s], ``states`` (K+1, 6) incl. the final one, ``taus`` (K, 3),
    ``references`` (K+1, 6) x_D at the state times, and for the LMPC the per-step results (else empty).
    ``states`` are the true states; ``dropouts`` the steps without a measurement (the wrench was held)."""

    times: np.ndarray
    states: np.ndarray
    taus: np.ndarray
    references: np.ndarray
    steps: list[TrackerStep]
    dropouts: int = 0


class Plant(Protocol):
    """What :func:`run_tracking_loop` can step instead of its own model (a Simulator): the true state
    ``x`` (6,), ``measure()`` what the controller sees this step (None: nothing), ``step(τ)``."""

    x: np.ndarray

    def measure(self) -> np.ndarray | None: ...

    def step(self, tau: Sequence[float] | np.ndarray) -> np.ndarray: ...


class Controller(Protocol):
    """What :func:`run_tracking_loop` steps (static typing only): an LmpcTracker (a TrackerStep, whose
    ``tau`` is applied) or a controller that returns the wrench (3,) itself, e.g. SaturatedIsmc."""

    def step(self, t: float, x: np.ndarray) -> TrackerStep | np.ndarray: ...


class SaturatedIsmc:
    """τ_h alone (SPEC §7) as a controller with the tracker's ``step(t, x)`` shape, clipped to τ_max."""

    def __init__(self, reference: Reference, tau_max: Sequence[float] | np.ndarray,
                 gains: IsmcGains | None = None, model: FalconParams = DEFAULT_FALCON) -> None:
        self._ctrl = IsmcController(gains, model)
        self._reference = reference
        self._tau_max = np.asarray(tau_max, dtype=float)

    @property
    def integral(self) -> np.ndarray:
        """z = ∫e (3,) of the sliding surface."""
        return self._ctrl.integral.copy()

    def step(self, t: float, x: Sequence[float] | np.ndarray) -> np.ndarray:
        """sat(τ_h) (3,) [N, N, N m] at time t [s] and measured state x (6,)."""
        law = self._ctrl.step(t, x, self._reference.sample([t]).terms[0])
        tau: np.ndarray = np.clip(law.tau_h, -self._tau_max, self._tau_max)
        return tau


class TrackingLoop:
    """:func:`run_tracking_loop` one control period at a time (:meth:`advance`), so several loops can be
    stepped interleaved (the tracker benchmark: load hits every solver alike). Arguments as there."""

    def __init__(self, controller: Controller, reference: Reference, x0: Sequence[float] | np.ndarray,
                 sample_time: float, substeps: int = 10, model: FalconParams = DEFAULT_FALCON,
                 plant: Plant | None = None) -> None:
        self.controller, self.reference, self.plant = controller, reference, plant
        self.sample_time, self.substeps, self.model = sample_time, substeps, model
        self.x = np.asarray(x0 if plant is None else plant.x, dtype=float).copy()
        self.t, self.dropouts, self._tau = 0.0, 0, np.zeros(3)
        self._times: list[float] = []
        self._states = [self.x.copy()]
        self._taus: list[np.ndarray] = []
        self._results: list[TrackerStep] = []

    def advance(self) -> None:
        """One period: the controller sees the state (or the plant's measurement), the plant integrates
        the wrench over [t, t + T] (zero-order hold; on a dropout the last wrench is held)."""
        seen = self.x if self.plant is None else self.plant.measure()
        if seen is None:
            self.dropouts += 1
        else:
            out: Any = self.controller.step(self.t, seen)  # duck-typed: a result with .tau, or the wrench
            self._tau = np.asarray(getattr(out, "tau", out), dtype=float)
            if hasattr(out, "tau"):
                self._results.append(out)
            prepare = getattr(self.controller, "prepare", None)
            if prepare is not None:  # the LMPC's preparation phase, once the wrench is out
                prepare()
        self._times.append(self.t)
        self._taus.append(self._tau.copy())
        self.x = (falcon_step(self.x, self._tau, self.sample_time, self.model, self.substeps)
                  if self.plant is None else self.plant.step(self._tau).copy())
        self._states.append(self.x.copy())
        self.t += self.sample_time

    def result(self) -> TrackingRun:
        """The run so far."""
        all_times = np.array(self._times + [self.t])
        return TrackingRun(times=np.array(self._times), states=np.array(self._states),
                           taus=np.array(self._taus), references=self.reference.sample(all_times).state,
                           steps=list(self._results), dropouts=self.dropouts)


def run_tracking_loop(controller: Controller, reference: Reference, x0: Sequence[float] | np.ndarray,
                      steps: int, sample_time: float, substeps: int = 10,
                      model: FalconParams = DEFAULT_FALCON, plant: Plant | None = None) -> TrackingRun:
    """Run ``steps`` control periods of T = ``sample_time`` [s] of ``controller.step(t, x)`` (an
    LmpcTracker or SaturatedIsmc) against the plant, from x0 (6,) at t = 0; ``reference`` only labels
    the run (its x_D at the state times). The tracker alone, on a given reference; for the loop through
    the planner as well see :func:`auv_core.closed_loop.run_closed_loop`.

    ``plant`` None: the model ``model`` integrated with ``substeps`` RK4 steps, the controller sees the
    true state. A Simulator (its ``dt`` must be ``sample_time``; ``x0``, ``model`` and ``substeps`` are
    then its own, x0 is ignored): the controller sees ``plant.measure()``; without one (a dropout) no
    controller step runs and the last wrench is held (zero before the first).

    Time is accumulated by repeated addition like the reference data (SPEC §8, ref_sine.csv).
    """
    loop = TrackingLoop(controller, reference, x0, sample_time, substeps, model, plant)
    for _ in range(steps):
        loop.advance()
    return loop.result()


__all__ = ["Plant", "SaturatedIsmc", "TrackingLoop", "TrackingRun", "run_tracking_loop"]
