"""Plots of the campaigns (the soak, the benchmarks): PNGs next to their results (matplotlib, Agg).

    scripts/ros_env.sh .venv/bin/python scripts/campaign_plots.py soak ROWS.json [--out DIR] [--period 0.2]
    scripts/ros_env.sh .venv/bin/python scripts/campaign_plots.py bench-tracker BENCH.json [--out DIR]

``soak_plots(rows, out_dir)`` takes the rows ``soak.py --json`` writes (seed, outcome, reason, steps, solves,
min_clearance_m, ...) and writes soak_outcomes.png (count per outcome; per kind and outcome when the rows
have a ``kind``), soak_clearance.png (histogram of the minimum clearance, stacked by outcome) and
soak_time_to_goal.png (time to goal of the reached scenes: ``time_to_goal_s`` if the rows have it, else
steps × period). ``ratio_bar_chart(ratios, png)`` draws benchmark ratios (e.g. IPOPT / chosen solver) as
horizontal bars with an optional target line; ``bench_tracker_plots`` does it for bench_tracker's --json.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections import Counter
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from auv_core.config import Timing  # noqa: E402

# Outcomes in the order the soak prints them; others follow alphabetically.
OUTCOME_ORDER = ("reached", "timeout", "no_feasible_plan", "goal_refused", "collision", "appeared_on_vehicle")
OUTCOME_COLORS = {"reached": "#2e7d32", "timeout": "#f9a825", "no_feasible_plan": "#ef6c00",
                  "goal_refused": "#6d4c41", "collision": "#c62828", "appeared_on_vehicle": "#7b1fa2"}
DEFAULT_PERIOD_S = Timing.period  # the soak's control period
DPI = 110
UNAVOIDABLE = "appeared_on_vehicle"  # the soak keeps these out of its worst clearance
ZOOM_M = 0.2


def _outcomes(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    seen = {str(r.get("outcome", "?")) for r in rows}
    return [o for o in OUTCOME_ORDER if o in seen] + sorted(seen - set(OUTCOME_ORDER))


def _color(outcome: str, k: int) -> str:
    return OUTCOME_COLORS.get(outcome) or matplotlib.colors.to_hex(plt.get_cmap("tab10")(k % 10))


def _finite(value: Any) -> float | None:
    try:
        v = float(value)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def soak_plots(rows: Sequence[Mapping[str, Any]], out_dir: str | Path, period_s: float = DEFAULT_PERIOD_S,
               title: str = "soak") -> list[Path]:
    """Write soak_outcomes.png, soak_clearance.png and soak_time_to_goal.png into ``out_dir``; their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    outcomes = _outcomes(rows)
    written = [_outcome_chart(rows, outcomes, out / "soak_outcomes.png", title),
               _clearance_histogram(rows, outcomes, out / "soak_clearance.png", title),
               _time_to_goal(rows, out / "soak_time_to_goal.png", period_s, title)]
    return written


def _outcome_chart(rows: Sequence[Mapping[str, Any]], outcomes: list[str], png: Path, title: str) -> Path:
    kinds = sorted({str(r["kind"]) for r in rows if "kind" in r})
    fig, ax = plt.subplots(figsize=(7.0, 3.6))
    if kinds:  # one stacked bar per kind
        bottom = np.zeros(len(kinds))
        for k, outcome in enumerate(outcomes):
            n = np.array([sum(1 for r in rows if str(r.get("kind")) == kind and r.get("outcome") == outcome)
                          for kind in kinds], dtype=float)
            ax.bar(kinds, n, bottom=bottom, color=_color(outcome, k), label=outcome)
            bottom += n
        for i, total in enumerate(bottom):
            ax.annotate(f"{int(total)}", (i, total), ha="center", va="bottom", fontsize=8)
        ax.legend(fontsize=8, ncol=3)
        ax.set_xlabel("kind")
    else:
        counts = Counter(str(r.get("outcome", "?")) for r in rows)
        bars = ax.bar(outcomes, [counts[o] for o in outcomes],
                      color=[_color(o, k) for k, o in enumerate(outcomes)])
        ax.bar_label(bars, fontsize=9)
        ax.set_xlabel("outcome")
        plt.setp(ax.get_xticklabels(), rotation=15, ha="right")
    ax.set_ylabel("scenes")
    ax.set_title(f"{title}: outcomes of {len(rows)} scenes")
    ax.grid(axis="y", alpha=0.3)
    ax.margins(y=0.12)
    return _save(fig, png)


def _clearance_histogram(rows: Sequence[Mapping[str, Any]], outcomes: list[str], png: Path,
                         title: str) -> Path:
    """Left: the whole range; right: zoom on the closest approaches (below ZOOM_M)."""
    fig, axes = plt.subplots(1, 2, figsize=(9.0, 3.6), width_ratios=(3, 2))
    data, labels, colors = [], [], []
    for k, outcome in enumerate(outcomes):
        values = [v for r in rows if r.get("outcome") == outcome
                  if (v := _finite(r.get("min_clearance_m"))) is not None]
        if values:
            data.append(values)
            labels.append(f"{outcome} ({len(values)})")
            colors.append(_color(outcome, k))
    # As the soak reports it: an obstacle appearing on the vehicle is not a clearance of the method.
    counted = [v for d, o in zip(data, labels, strict=True) if not o.startswith(UNAVOIDABLE) for v in d]
    lo = min((min(d) for d in data), default=0.0)
    hi = max((max(d) for d in data), default=1.0)
    ranges = ((min(lo, 0.0), max(hi, lo + 1e-3)), (min(lo, 0.0) - 0.01, ZOOM_M))
    for ax, (a, b) in zip(axes, ranges, strict=True):
        if data:
            bins = [float(x) for x in np.linspace(a, b, 41)]
            ax.hist([[v for v in d if a <= v <= b] for d in data], bins=bins, stacked=True, color=colors,
                    label=labels)
        else:
            ax.text(0.5, 0.5, "no finite clearance in the rows", ha="center", transform=ax.transAxes)
        ax.axvline(0.0, color="#c62828", lw=1.0, ls="--")
        if counted:
            ax.axvline(min(counted), color="k", lw=0.8, ls=":")
        ax.set_xlim(a, b)
        ax.grid(alpha=0.3)
    axes[0].set_xlabel("minimum clearance over the run [m] (< 0: collision)")
    axes[0].set_ylabel("scenes")
    axes[1].set_xlabel(f"zoom: below {ZOOM_M} m")
    if data:
        axes[0].legend(fontsize=8)
    worst = f", worst {min(counted):.3f} m (dotted; {UNAVOIDABLE} excluded)" if counted else ""
    fig.suptitle(f"{title}: minimum clearance{worst}", fontsize=11)
    return _save(fig, png)


def _time_to_goal(rows: Sequence[Mapping[str, Any]], png: Path, period_s: float, title: str) -> Path:
    fig, ax = plt.subplots(figsize=(7.0, 3.6))
    times = []
    for r in rows:
        if r.get("outcome") != "reached":
            continue
        t = _finite(r.get("time_to_goal_s"))
        if t is None and (steps := _finite(r.get("steps"))) is not None:
            t = steps * period_s
        if t is not None:
            times.append(t)
    if times:
        ax.hist(times, bins=min(40, max(5, len(set(times)))), color=OUTCOME_COLORS["reached"])
        median = float(np.median(times))
        ax.axvline(median, color="k", lw=1.0, ls="--")
        ax.annotate(f"median {median:.1f} s, max {max(times):.1f} s", (median, ax.get_ylim()[1] * 0.92),
                    fontsize=8, xytext=(4, 0), textcoords="offset points")
    else:
        ax.text(0.5, 0.5, "no reached scene", ha="center", transform=ax.transAxes)
    ax.set_xlabel(f"time to goal [s] (steps × {period_s:g} s)")
    ax.set_ylabel("scenes")
    ax.set_title(f"{title}: time to goal, {len(times)} reached of {len(rows)}")
    ax.grid(alpha=0.3)
    return _save(fig, png)


def ratio_bar_chart(ratios: Mapping[str, float] | Sequence[tuple[str, float]], png: str | Path,
                    title: str = "benchmark ratios", target: float | None = None,
                    xlabel: str = "ratio (×)") -> Path:
    """Horizontal bars of ``ratios`` (label -> value), a value label on each, and an optional target line."""
    items = list(ratios.items()) if isinstance(ratios, Mapping) else list(ratios)
    labels = [str(k) for k, _ in items]
    values = [float(v) for _, v in items]
    fig, ax = plt.subplots(figsize=(7.0, 1.4 + 0.42 * max(1, len(items))))
    colors = ["#1f77b4" if target is None or v >= target else "#c62828" for v in values]
    bars = ax.barh(labels, values, color=colors)
    ax.bar_label(bars, labels=[f"{v:.1f}×" for v in values], fontsize=8, padding=3)
    ax.invert_yaxis()
    if target is not None:
        ax.axvline(target, color="k", ls="--", lw=1.0, label=f"target ≥ {target:g}× (red bars: missed)")
        ax.legend(fontsize=8, loc="lower right")
    ax.set_xlabel(xlabel)
    ax.set_title(title)
    ax.grid(axis="x", alpha=0.3)
    ax.margins(x=0.15)
    return _save(fig, Path(png))


def bench_tracker_plots(bench: Mapping[str, Any], out_dir: str | Path) -> list[Path]:
    """bench_tracker.py --json output -> bench_tracker_ratios.png (median step time / the chosen solver's)."""
    rows = bench.get("rows", [])
    ratios = [(str(r["solver"]), float(r["ratio_median_to_chosen"])) for r in rows
              if _finite(r.get("ratio_median_to_chosen")) is not None]
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    title = f"tracker step, median time / the chosen solver's ({bench.get('steps', '?')} steps)"
    return [ratio_bar_chart(ratios, out / "bench_tracker_ratios.png", title=title)]


def _save(fig: Any, png: Path) -> Path:
    png.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(png, dpi=DPI)
    plt.close(fig)
    return png


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="plots of the soak and the benchmarks")
    sub = ap.add_subparsers(dest="what", required=True)
    soak = sub.add_parser("soak", help="rows of soak.py --json")
    soak.add_argument("json", type=Path)
    soak.add_argument("--out", type=Path, help="directory (default: the JSON file's)")
    soak.add_argument("--period", type=float, default=DEFAULT_PERIOD_S, help="control period [s]")
    bench = sub.add_parser("bench-tracker", help="bench_tracker.py --json output")
    bench.add_argument("json", type=Path)
    bench.add_argument("--out", type=Path, help="directory (default: the JSON file's)")
    args = ap.parse_args(argv)
    try:
        data = json.loads(args.json.read_text())
    except (OSError, ValueError) as err:
        print(f"campaign_plots: cannot read {args.json}: {err}", file=sys.stderr)
        return 2
    out = args.out or args.json.parent
    if args.what == "soak":
        if not isinstance(data, list) or not all(isinstance(r, dict) for r in data):
            print(f"campaign_plots: {args.json} is not a list of soak rows", file=sys.stderr)
            return 2
        paths = soak_plots(data, out, period_s=args.period)
    else:
        if not isinstance(data, dict) or not isinstance(data.get("rows"), list):
            print(f"campaign_plots: {args.json} is not bench_tracker.py --json output", file=sys.stderr)
            return 2
        paths = bench_tracker_plots(data, out)
    for p in paths:
        print(p)
    return 0


if __name__ == "__main__":
    sys.exit(main())
