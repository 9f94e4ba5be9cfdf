"""The plant: Falcon dynamics (SPEC §5) among the scene's moving obstacles (SPEC §9).

Used by the ROS simulator node and by the ROS-free closed loop alike. Time is the simulator's own
state, advanced only by ``step``: nothing here reads a clock.
"""

from __future__ import annotations

import functools
import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from .backend import CASADI
from .casadi_runtime import BufferedCall
from .config import Timing, Vehicle
from .geometry import clearance, gaps_to_centres
from .models import FalconParams, allocate_thrust, falcon_rhs, rk4_step, saturate_through_thrusters
from .obstacles import ObstacleState
from .scene import ObstacleMotion, Scene, obstacles_at
from .sensing import SensingParams, Sensor
from .sonar import Scan, Sonar, SonarParams
from .validation import require_int_at_least, require_non_negative, require_positive
from .water import CurrentParams, OceanCurrent

#: Sane maxima of the plant settings: control step [s], RK4 substeps per step, hull radius [m],
#: thruster time constant [s].
MAX_DT_S, MAX_SUBSTEPS, MAX_AUV_RADIUS_M, MAX_THRUSTER_TIME_CONSTANT_S = 10.0, 1000, 10.0, 10.0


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

    ``thruster_time_constant`` T_f [s] (≤ 10 s; 0, the default: thrust is instant): each thruster
    follows its command f_cmd = B⁺τ (clipped at ±thrust_max when ``thruster_saturation``) with a
    first-order lag ḟ = (f_cmd − f)/T_f, integrated exactly; the model gets τ = B f (B B⁺ = I: with
    T_f = 0 that is τ). ``current`` the water (:class:`auv_core.water.CurrentParams`, default still
    water), ``sensing`` what the controllers see (:class:`auv_core.sensing.SensingParams`, default the
    true state): docs/WATER.md. ``sonar`` (:class:`auv_core.sonar.SonarParams`, default not
    ``enabled``: no sonar) a horizontal imaging sonar scanning the true obstacles from the true pose
    (docs/SENSING.md). With the defaults the plant is the SPEC's ideal one, bit for bit.

    ``falcon`` the plant's model and ``auv_radius`` [m] (≤ 10 m) its hull circle for the clearance.
    Defaults from the configuration spine; :class:`auv_core.mission.Mission` derives ``dt``,
    ``substeps``, ``auv_radius`` and ``falcon`` (its ``plant_model``, else the controllers' model)."""

    dt: float = Timing.period
    substeps: int = Timing.plant_substeps
    thruster_saturation: bool = False
    falcon: FalconParams = field(default_factory=FalconParams)
    auv_radius: float = Vehicle.radius
    thruster_time_constant: float = 0.0
    current: CurrentParams = field(default_factory=CurrentParams)
    sensing: SensingParams = field(default_factory=SensingParams)
    sonar: SonarParams = field(default_factory=SonarParams)

    def __post_init__(self) -> None:
        object.__setattr__(self, "thruster_time_constant", require_non_negative(
            "SimParams.thruster_time_constant", self.thruster_time_constant,
            maximum=MAX_THRUSTER_TIME_CONSTANT_S))
        for name, cls in (("current", CurrentParams), ("sensing", SensingParams)):
            if not isinstance(getattr(self, name), cls):
                raise ValueError(f"SimParams.{name} must be a {cls.__name__}, got "
                                 f"{type(getattr(self, name)).__name__}")
        if not isinstance(self.sonar, SonarParams):
            raise ValueError(f"SimParams.sonar must be a SonarParams, got {type(self.sonar).__name__}")
        require_positive("SimParams.dt", self.dt, maximum=MAX_DT_S)
        require_positive("SimParams.auv_radius", self.auv_radius, maximum=MAX_AUV_RADIUS_M)
        require_int_at_least("SimParams.substeps", self.substeps, 1, MAX_SUBSTEPS)
        if not isinstance(self.thruster_saturation, bool):
            raise ValueError(
                f"SimParams.thruster_saturation must be true or false, got {self.thruster_saturation!r}"
            )
        if not isinstance(self.falcon, FalconParams):
            raise ValueError(f"SimParams.falcon must be a FalconParams, got {type(self.falcon).__name__}")


def _integrate_numpy(falcon: FalconParams, h: float, x0: np.ndarray, forces: np.ndarray,
                     current: tuple[float, float] | None) -> np.ndarray:
    """RK4 substeps of ``h`` [s] from ``x0`` under ``forces`` (3 per substep) in ``current`` [m/s] (or
    None): the numpy model. The states after each substep, (substeps, 6)."""
    def rhs(x: Any, u: Any) -> Any:
        return falcon_rhs(x, u, falcon, current=current)

    x, states = np.asarray(x0, dtype=float), []
    for u in np.asarray(forces, dtype=float).reshape(-1, 3):
        x = rk4_step(rhs, x, u, h)
        states.append(x)
    return np.array(states)


@functools.lru_cache(maxsize=32)
def plant_integrator(falcon: FalconParams, h: float, substeps: int, with_current: bool) -> ca.Function | None:
    """The plant's ``substeps`` RK4 steps of ``h`` [s] as one CasADi function, built from the one model
    (:func:`auv_core.models.falcon_rhs` through ``backend.CASADI``, :func:`auv_core.models.rk4_step`):
    (x0 (6), τ (3 × substeps) [N, N, N m] body, v_c (2 × substeps) [m/s] ENU, read only if
    ``with_current``) -> the states after each substep (6 × substeps).

    CasADi's virtual machine evaluates the same IEEE double operations in the same order as numpy (its
    simplifications, such as r + 0·ψ -> r, can change only the sign of a zero, never a non-zero value),
    and its sin and cos are the C library's. That it gives the numpy model's bits is checked here, on
    64 states at rest and in motion against :func:`_integrate_numpy`; None (the caller integrates with
    numpy) if any bit differs, e.g. on a numpy whose sin is not the C library's."""
    x, u, c = ca.SX.sym("x", 6), ca.SX.sym("tau", 3), ca.SX.sym("current", 2)
    water = c if with_current else None
    x_next = rk4_step(lambda xx, uu: falcon_rhs(xx, uu, falcon, CASADI, current=water), x, u, h)
    substep = ca.Function("plant_substep", [x, u, c], [x_next])
    check = BufferedCall(substep)  # mapaccum chains this very function: checking one substep suffices
    rng = np.random.default_rng(0)
    for k in range(64):
        x0 = np.zeros(6) if k == 0 else rng.standard_normal(6) * (20.0, 20.0, 10.0, 1.5, 0.7, 0.7)
        force = np.zeros(3) if k < 2 else rng.standard_normal(3) * 300.0
        current = (0.2 * rng.standard_normal(), 0.2 * rng.standard_normal()) if with_current else None
        check.inputs[0][:], check.inputs[1][:] = x0, force
        check.inputs[2][:] = (0.0, 0.0) if current is None else current
        if check()[0].tobytes() != _integrate_numpy(falcon, h, x0, force, current).tobytes():
            warnings.warn("the plant's CasADi integrator differs from the numpy model in the last bits "
                          "here: the plant integrates with numpy (slower)", stacklevel=2)
            return None
    mapped: ca.Function = substep.mapaccum("plant_step", substeps)
    return mapped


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
        self._present: tuple[float, object, list[ObstacleState]] | None = None  # obstacles() at (t, scene's)
        self.min_clearance = self.clearance()
        self.collided = self.min_clearance < 0.0
        #: ids of the obstacles the hull has touched, at any substep (which obstacle a contact was with)
        self.contact_ids: set[int] = {o.id for o in self.obstacles()
                                      if clearance(self.x[:2], [o], self.radius) < 0.0}
        self.applied_tau = np.zeros(3)
        self.limited_steps = 0  # steps whose command was beyond what the thrusters deliver
        self._envelope = wrench_envelope(self.params.falcon)
        self.water = OceanCurrent(self.params.current)
        #: the thrusters' forces now [N] (the lag's state; with no lag, the last step's allocation)
        self.thrust = np.zeros(np.asarray(self.params.falcon.thrust_matrix).shape[1])
        self.sensor = Sensor(self.params.sensing)
        self._held = self.x.copy()
        self.sensor.sample(self.x)
        self._measured_obstacles: tuple[int, list[ObstacleState]] | None = None
        #: the hull centre (x, y) [m] at the start of the last step and after each of its substeps,
        #: (substeps + 1, 2): what a fleet checks vehicle against vehicle with, between the samples
        self.substep_positions = np.tile(self.x[:2], (self.params.substeps + 1, 1))
        self.sonar = Sonar(self.params.sonar) if self.params.sonar.enabled else None
        self._scan_every = self.params.sonar.steps_per_scan(self.params.dt) if self.sonar else 0
        self._scan: tuple[int, Scan | None] | None = None
        self._motion = ObstacleMotion(scene.obstacles)  # the scene's motion at the substeps, as arrays
        # The plant's RK4 as one function (SPEC §12: built once, called every step); None: with numpy.
        function = plant_integrator(self.params.falcon, self.params.dt / self.params.substeps,
                                    self.params.substeps, not self.params.current.is_still_water)
        self._integrator = None if function is None else BufferedCall(function)

    def scan(self, others: Sequence[ObstacleState] = ()) -> Scan | None:
        """This step's sonar scan of the true obstacles from the true pose (body frame), or None: no
        sonar, or no scan due at this step (one every ``SonarParams.steps_per_scan`` steps, from step
        0). ``others``: more circles in the water at this step that the sonar sees like obstacles (a
        fleet's other vehicles at their true positions, hull radius: :func:`auv_core.fleet.hull_circles`);
        they occlude and are occluded like any obstacle. The same scan for every call within one step
        (the first call's ``others`` count)."""
        if self.sonar is None:
            return None
        if self._scan is None or self._scan[0] != self.steps:
            due = self.steps % self._scan_every == 0
            seen = self.obstacles() + list(others)
            self._scan = (self.steps, self.sonar.scan(self.t, self.x[:3], seen) if due else None)
        return self._scan[1]

    @property
    def current_velocity(self) -> tuple[float, float]:
        """The ocean current now (v_c,x, v_c,y) [m/s], world ENU (the plant's truth)."""
        return self.water.velocity

    def measure(self) -> np.ndarray | None:
        """The state the controllers see this step, (x, y, ψ, u, v, r) (pose ENU, twist FLU): the true
        state through the sensor's noise and delay, or None for a dropout (``params.sensing``)."""
        return self.sensor.report

    def measure_held(self) -> np.ndarray:
        """:meth:`measure`, with a dropout holding the last state reported (before any report: the true
        start, where the vehicle was launched): what a navigation solution that keeps publishing its
        last fix gives the controllers, which need a state every step. The closed loop and the sim
        node both use it, so a dropout means the same in both."""
        report = self.sensor.report
        if report is not None:
            self._held = report
        return self._held.copy()

    def measured_obstacles(self) -> list[ObstacleState]:
        """The obstacles present now as the planner sees them (position and velocity noise); the same
        list for every call within one step."""
        if self._measured_obstacles is None or self._measured_obstacles[0] != self.steps:
            self._measured_obstacles = (self.steps, self.sensor.obstacles(self.obstacles()))
        return list(self._measured_obstacles[1])

    def obstacles(self) -> list[ObstacleState]:
        """Obstacles present now, with positions and velocities (the one motion definition); computed
        once per step and scene (a step's status, outcome and measurement each ask)."""
        present = self._present
        if present is None or present[0] != self.t or present[1] is not self.scene.obstacles:
            present = self._present = (self.t, self.scene.obstacles, obstacles_at(self.scene, self.t))
        return list(present[2])

    @property
    def radius(self) -> float:
        """The vehicle's hull radius [m] the clearance is measured from."""
        return self.params.auv_radius

    def clearance(self) -> float:
        """Hull-to-surface distance [m] to the nearest obstacle present now (inf if none)."""
        return clearance(self.x[:2], self.obstacles(), self.radius)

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
        h = self.params.dt / self.params.substeps
        falcon = self.params.falcon
        lag = self.params.thruster_time_constant
        if self.params.thruster_saturation:
            applied = saturate_through_thrusters(command, falcon)
        else:
            applied = np.clip(command, -self._envelope, self._envelope)
        limited = not np.array_equal(applied, command)
        wrenches = [applied] * self.params.substeps
        if lag > 0.0:
            wrenches, limited = self._lagged_wrenches(command, h, lag)
            applied = np.mean(wrenches, axis=0)
        else:
            self.thrust = allocate_thrust(applied, falcon)
        if limited:
            self.limited_steps += 1
        self.applied_tau = applied
        water = self.water.velocity
        current = None if self.params.current.is_still_water else (float(water[0]), float(water[1]))

        path = np.empty((self.params.substeps + 1, 2))
        path[0] = self.x[:2]
        states = self._integrate(applied if lag == 0.0 else np.asarray(wrenches), current)
        path[1:] = states[:, :2]
        self.x = states[-1].copy()
        self._check_substeps(path[1:], self.t + np.arange(1, self.params.substeps + 1) * h)
        self.substep_positions = path
        self.steps += 1
        self.t = self.steps * self.params.dt  # no drift from repeated addition
        self.collided = self.collided or self.min_clearance < 0.0
        self.water.step(self.params.dt)  # the current of the next step (held over it)
        self.sensor.sample(self.x)
        return self.x

    def _integrate(self, forces: np.ndarray, current: tuple[float, float] | None) -> np.ndarray:
        """The states (substeps, 6) after each RK4 substep from ``self.x`` under the body wrenches
        ``forces`` [N, N, N m], (substeps, 3) or one (3,) for all, in the water ``current`` [m/s] (None:
        still): :func:`plant_integrator`'s function, else the numpy model."""
        substeps, h = self.params.substeps, self.params.dt / self.params.substeps
        if self._integrator is not None:
            x0, wrenches, water = self._integrator.inputs
            x0[:] = self.x
            wrenches.reshape(substeps, 3)[:] = forces
            if current is not None:  # (still water: the function does not read it)
                water.reshape(substeps, 2)[:] = current
            return self._integrator()[0].reshape(substeps, 6)
        each = np.broadcast_to(forces, (substeps, 3))
        return _integrate_numpy(self.params.falcon, h, self.x, each, current)

    def _check_substeps(self, points: np.ndarray, times: np.ndarray) -> None:
        """Keep the least clearance and the obstacles touched over the hull centres ``points`` (K, 2) [m]
        at ``times`` (K,) [s]: the scene's motion (present_at, center_at, as obstacles_at gives them)
        at every substep, all at once."""
        if self._motion.specs is not self.scene.obstacles:
            self._motion = ObstacleMotion(self.scene.obstacles)
        present, ox, oy = self._motion.at(times)
        if not present.any():
            return
        gap = gaps_to_centres(points, ox, oy, self._motion.radius, self.radius)
        least = float(np.min(gap, where=present, initial=math.inf))
        self.min_clearance = min(self.min_clearance, least)
        if least < 0.0:
            touched = np.any(present & (gap < 0.0), axis=0)
            self.contact_ids.update(i for i, hit in zip(self._motion.ids, touched, strict=True) if hit)

    def _lagged_wrenches(self, command: np.ndarray, h: float, lag: float) -> tuple[list[np.ndarray], bool]:
        """Per substep of length ``h`` [s], the wrench B f̄ of the thrusters' mean force over it under the
        first-order lag of time constant ``lag`` [s] towards f_cmd (exact: f(t) = f_cmd + (f₀ − f_cmd)
        e^(−t/T_f)); and whether the command was limited (envelope, or per thruster when saturating)."""
        falcon = self.params.falcon
        b = falcon.thrust_array
        if self.params.thruster_saturation:
            target = allocate_thrust(command, falcon)  # B⁺τ clipped at ±thrust_max per thruster
            limited = not np.allclose(b @ target, command, rtol=0.0, atol=1e-9)
        else:
            bounded = np.clip(command, -self._envelope, self._envelope)
            target = falcon.thrust_pinv @ bounded
            limited = not np.array_equal(bounded, command)
        decay = math.exp(-h / lag)
        mean_weight = (lag / h) * (1.0 - decay)  # mean of e^(−t/T_f) over the substep
        wrenches = []
        f = self.thrust
        for _ in range(self.params.substeps):
            wrenches.append(b @ (target + (f - target) * mean_weight))
            f = target + (f - target) * decay
        self.thrust = f
        return wrenches, limited

    def distance_to(self, target: Sequence[float] | np.ndarray) -> float:
        """Planar distance [m] from the vehicle to ``target`` (x, y, ...)."""
        return math.hypot(self.x[0] - target[0], self.x[1] - target[1])
