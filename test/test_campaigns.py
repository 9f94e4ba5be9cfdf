"""Campaigns on many cores and on a cluster (issue 16): ``soak.py --workers N`` and ``--cluster ADDRESS`` give
the rows of the serial run for the same seeds, in the same order, and say how fast they went; so does
``soak.py --fleet N --workers N``."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from auv_core.campaign import SHIPPED, FleetJob, SceneJob, run_fleet_scene, run_scene

ROOT = Path(__file__).resolve().parents[1]
SEEDS = range(5, 8)  # 3 scenes on 2 workers: one worker reuses its tracker
ARGS = ["--scenes", str(len(SEEDS)), "--seed", str(SEEDS[0]), "--appearing", "0.15"]


@pytest.fixture(scope="module")
def serial_rows():
    """The same scenes run one after the other in this process, one tracker reused (as the serial soak)."""
    rows = [run_scene(SceneJob(SHIPPED, s, appearing=0.15, planner={"guidance": True})) for s in SEEDS]
    return json.loads(json.dumps(rows))


def _soak(tmp_path, *extra):
    out = tmp_path / "rows.json"
    cmd = [sys.executable, str(ROOT / "scripts" / "soak.py"), *ARGS, "--json", str(out), *extra]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "scenes/s" in proc.stdout
    return json.loads(out.read_text()), proc.stdout


def test_two_worker_processes_give_the_serial_rows(serial_rows, tmp_path):
    rows, out = _soak(tmp_path, "--workers", "2")
    assert "2 worker processes" in out
    assert [r["seed"] for r in rows] == list(SEEDS)
    assert rows == serial_rows


def test_a_dask_cluster_gives_the_serial_rows(serial_rows, tmp_path):
    distributed = pytest.importorskip("distributed")  # in requirements/cluster.txt, installed by make setup
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  silence_logs=40) as cluster:
        rows, out = _soak(tmp_path, "--cluster", cluster.scheduler_address)
        assert f"Dask cluster {cluster.scheduler_address}" in out
        assert rows == serial_rows


def test_the_fleet_soak_on_two_workers_gives_the_serial_rows(tmp_path):
    # Seeds 0..2: fleets of 2, 3, 2 vehicles, each both ways: 6 jobs, so each worker reuses its trackers
    # for fleets of another size and mode.
    serial = json.loads(json.dumps([row for seed in range(3) for mode in ("off", "on")
                                    for row in run_fleet_scene(FleetJob(seed, 2 + seed % 2, mode))],
                                   default=str))
    out = tmp_path / "rows.json"
    cmd = [sys.executable, str(ROOT / "scripts" / "soak.py"), "--fleet", "3", "--scenes", "3",
           "--workers", "2", "--json", str(out)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "(2 worker processes)" in proc.stdout
    rows = json.loads(out.read_text())
    assert [(r["seed"], r["sharing"]) for r in rows[:4]] == [(0, "off")] * 2 + [(0, "on")] * 2  # job order
    assert rows == serial

