"""Figures of merit of a run, shared by the mission summary, the soak and the reproductions."""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np
import numpy.typing as npt

from .plan import Plan
from .reference import PlanReference


def summary_stats(values: Iterable[float | None]) -> dict[str, float]:
    """{median, p95, max} of ``values`` (NaN for none), rounded for JSON."""
    arr = np.asarray([v for v in values if v is not None and math.isfinite(v)], dtype=float)
    if arr.size == 0:
        return {"median": math.nan, "p95": math.nan, "max": math.nan}
    return {
        "median": float(np.median(arr)),
        "p95": float(np.percentile(arr, 95)),
        "max": float(arr.max()),
    }


def path_length(positions: npt.ArrayLike) -> float:
    """Length [m] of the polyline through ``positions`` (K, 2)."""
    p = np.asarray(positions, dtype=float).reshape(-1, 2)
    return float(np.sum(np.hypot(*np.diff(p, axis=0).T))) if len(p) > 1 else 0.0


def distance_to_plan_in_force(times: npt.ArrayLike, positions: npt.ArrayLike,
                              plans: list[tuple[float, Plan]]) -> np.ndarray:
    """Distance [m] from each position (K, 2) at ``times`` (K,) [s] to the reference then in force (not
    :func:`auv_core.ismc.tracking_errors`, the sliding-mode law's pose error and its rate).

    ``plans`` are (time it took effect [s], Plan) in order; at time t the reference is the last
    plan that took effect at or before t, sampled at t (holding its end pose past its end, SPEC §6).
    Samples before the first plan are skipped (NaN).
    """
    times = np.asarray(times, dtype=float)
    positions = np.asarray(positions, dtype=float).reshape(-1, 2)
    errors = np.full(times.size, np.nan)
    starts = np.array([t for t, _ in plans], dtype=float)
    if starts.size == 0:
        return errors
    which = np.searchsorted(starts, times, side="right") - 1
    for k in np.unique(which[which >= 0]):
        mask = which == k
        ref = PlanReference(plans[k][1]).sample(times[mask]).state[:, :2]
        errors[mask] = np.hypot(*(positions[mask] - ref).T)
    return errors


def rmse(errors: npt.ArrayLike) -> float:
    """Root mean square of the finite entries of ``errors`` (NaN if none)."""
    e = np.asarray(errors, dtype=float)
    e = e[np.isfinite(e)]
    return float(np.sqrt(np.mean(e**2))) if e.size else math.nan
