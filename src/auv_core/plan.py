"""The planned sequence handed from planner to tracker (and carried as a nav_msgs/Path)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Plan:
    """A timed pose sequence in the world frame (ENU).

    ``times`` (K,) [s] strictly increasing; ``poses`` (K, 3) rows (x [m], y [m], psi [rad]);
    ``inputs`` (K-1, 2) rows (v [m/s], omega [rad/s]) held over [times[i], times[i+1]), or
    ``None`` when only poses are known (a nav_msgs/Path): the reference builder then derives
    (v, omega) from consecutive poses and stamps (SPEC §6).
    """

    times: np.ndarray
    poses: np.ndarray
    inputs: np.ndarray | None = None

    def __post_init__(self) -> None:
        times = np.asarray(self.times, dtype=float).reshape(-1)
        poses = np.asarray(self.poses, dtype=float).reshape(-1, 3)
        if times.size == 0:
            raise ValueError("plan has no poses")
        if poses.shape[0] != times.size:
            raise ValueError(f"plan has {times.size} times but {poses.shape[0]} poses")
        if not (np.all(np.isfinite(times)) and np.all(np.isfinite(poses))):
            raise ValueError("plan times and poses must be finite")
        if np.any(np.diff(times) <= 0.0):
            raise ValueError("plan times must be strictly increasing")
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "poses", poses)
        if self.inputs is not None:
            inputs = np.asarray(self.inputs, dtype=float).reshape(-1, 2)
            if inputs.shape[0] != times.size - 1:
                raise ValueError(
                    f"plan with {times.size} poses needs {times.size - 1} inputs, got {inputs.shape[0]}"
                )
            if not np.all(np.isfinite(inputs)):
                raise ValueError("plan inputs must be finite")
            object.__setattr__(self, "inputs", inputs)

    def __len__(self) -> int:
        return self.times.size

    @property
    def end_time(self) -> float:
        return float(self.times[-1])
