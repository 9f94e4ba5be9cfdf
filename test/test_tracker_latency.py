"""The tracker node's RTI split over DDS (issue 16): ``rti_split:=true`` makes its steps feedback-only steps
of a QP prepared after publishing, and it still answers every odometry with the wrench of its stamp and
tracks; ``scripts/bench_latency.py`` measures that path (its figures are not asserted: wall times)."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[1]


def test_split_tracker_node_answers_every_odometry_from_prepared_steps_and_tracks(ros_env, tmp_path):
    out = tmp_path / "latency.json"
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "bench_latency.py"), "--steps", "30",
                           "--warmup", "5", "--gap-ms", "5", "--modes", "full", "split", "--json", str(out)],
                          capture_output=True, text=True, timeout=240, env=ros_env, cwd=ROOT)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    rows = {r["mode"]: r for r in json.loads(out.read_text())["rows"]}
    for row in rows.values():
        assert row["steps"] == 30 and all(math.isfinite(row[k]) for k in ("p50_ms", "p99_ms"))
        # started 0.4 m and 0.3 rad off a straight plan (0.5 combined): after 7 s both are onto it (0.03)
        assert row["final_error_m"] < 0.1, row
    assert rows["full"]["reported_prepared_steps"] == 0 and rows["full"]["reported_full_steps"] >= 1
    # the split node's step reports: feedback phases (full steps only where nothing was prepared: the first
    # odometry, the plan's arrival)
    split = rows["split"]
    assert split["reported_prepared_steps"] >= 2
    assert split["reported_prepared_steps"] > split["reported_full_steps"]
