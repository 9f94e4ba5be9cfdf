"""Initial guesses for the planner's recovery (beyond the SPEC; SPEC §3 only asks for a warm start).

A local solver (Gauss-Newton from one guess) can miss an escape that exists: warm-started from a plan
that ran into a moving obstacle, its linearisation points the wrong way. Starting it again from a few
input sequences that differ in topology — turn left, turn right, head for the target, back off, head
away from the most threatening obstacle — finds the escape in almost every case, because obstacles here
are much slower than the vehicle. Each guess is a (N_p, 2) array of (v [m/s], ω [rad/s]) within the
input bounds; the pose is (x, y, ψ) [m, m, rad] in ENU. Nothing here is trusted: every sequence, guess
or optimised, goes through the planner's collision check.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from .geometry import gaps, wrap_angle
from .obstacles import ObstacleState


def steer_towards(pose: Sequence[float] | np.ndarray, heading: float, speed: float, n: int, T: float,
                  omega_max: float, backwards: bool = False, align_first: bool = False) -> np.ndarray:
    """Turn at most ω_max towards ``heading`` [rad] while driving at ``speed`` [m/s] (backwards: the
    vehicle's tail points along ``heading`` and v = −speed). ``align_first``: speed scaled by
    max(0, cos(heading error)), so the vehicle turns (almost) on the spot before it goes — the way out
    of a gap too narrow to turn in while moving. Heading-only kinematics: a guess."""
    psi = float(pose[2])
    out = np.empty((n, 2))
    for i in range(n):
        facing = psi + math.pi if backwards else psi
        error = wrap_angle(heading - facing)
        omega = float(np.clip(error / T, -omega_max, omega_max))
        v = speed * max(0.0, math.cos(error)) if align_first else speed
        out[i] = (-v if backwards else v, omega)
        psi += omega * T
    return out


def limit_surge_rate(inputs: np.ndarray, v_now: float, dv: float) -> np.ndarray:
    """``inputs`` (N, 2) with the surge speed ramped from the measured ``v_now`` [m/s] by at most ``dv``
    [m/s] per sample: v'_0 = clip(v_0, v_now ± dv), v'_i = clip(v_i, v'_{i−1} ± dv); ω unchanged. A
    guess the vehicle (which cannot change speed instantly) can actually follow."""
    out = np.array(inputs, dtype=float, copy=True)
    previous = float(v_now)
    for i in range(out.shape[0]):
        previous = out[i, 0] = min(max(out[i, 0], previous - dv), previous + dv)
    return out


def threat(pose: Sequence[float] | np.ndarray, obstacles: Sequence[ObstacleState], r_auv: float,
           times: npt.ArrayLike) -> ObstacleState | None:
    """The obstacle that comes closest to ``pose`` at the offsets ``times`` [s] (constant velocity, the
    vehicle at rest): the one an evasive manoeuvre must get away from. None without obstacles."""
    if not obstacles:
        return None
    times = np.asarray(times, dtype=float)
    gap = gaps(np.tile(np.asarray(pose[:2], dtype=float), (times.size, 1)), obstacles, r_auv, times)
    return obstacles[int(np.argmin(gap.min(axis=0)))]


def recovery_guesses(pose: Sequence[float] | np.ndarray, target: Sequence[float] | np.ndarray,
                     obstacles: Sequence[ObstacleState], n: int, T: float, v_max: float, omega_max: float,
                     r_auv: float, threat_times: npt.ArrayLike) -> list[tuple[str, np.ndarray]]:
    """Named initial guesses (N_p, 2), distinct in the way they pass or flee the obstacles; the threat
    to flee is looked for at ``threat_times`` [s] (PlannerParams.threat_times)."""
    x, y = float(pose[0]), float(pose[1])
    to_target = math.atan2(target[1] - y, target[0] - x)
    half = n // 2
    guesses = [
        ("toward_target", steer_towards(pose, to_target, v_max, n, T, omega_max)),
        ("left", np.tile([v_max, omega_max], (n, 1))),
        ("right", np.tile([v_max, -omega_max], (n, 1))),
        ("left_then_straight", np.vstack([np.tile([v_max, omega_max], (half, 1)),
                                          np.tile([v_max, 0.0], (n - half, 1))])),
        ("right_then_straight", np.vstack([np.tile([v_max, -omega_max], (half, 1)),
                                           np.tile([v_max, 0.0], (n - half, 1))])),
        ("reverse", np.tile([-v_max, 0.0], (n, 1))),
    ]
    worst = threat(pose, obstacles, r_auv, threat_times)
    if worst is not None:
        # Away from the threat: along the line from its centre through the vehicle, and sideways of
        # its motion (fleeing straight ahead of a moving obstacle only buys time; stepping aside ends it).
        away = math.atan2(y - worst.center[1], x - worst.center[0])
        headings = [("away", away)]
        if worst.speed > 1e-9:
            motion = math.atan2(worst.velocity[1], worst.velocity[0])
            side = math.copysign(math.pi / 2, wrap_angle(away - motion) or 1.0)
            headings += [("aside_of_motion", motion + side), ("other_side_of_motion", motion - side)]
        for name, heading in headings:
            guesses += [(f"{name}_forward", steer_towards(pose, heading, v_max, n, T, omega_max)),
                        (f"{name}_backward", steer_towards(pose, heading, v_max, n, T, omega_max,
                                                           backwards=True)),
                        (f"{name}_turn_first", steer_towards(pose, heading, v_max, n, T, omega_max,
                                                             align_first=True))]
    guesses.append(("target_turn_first", steer_towards(pose, to_target, v_max, n, T, omega_max,
                                                       align_first=True)))
    guesses.append(("stop", np.zeros((n, 2))))
    return guesses


__all__ = ["limit_surge_rate", "recovery_guesses", "steer_towards", "threat"]
