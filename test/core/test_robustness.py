"""scripts/robustness.py (issue 11), reduced: two conditions, four rows, a shorter run. The JSON has the
issue's keys, the LMPC is offset-free in the current, and under `all` the LMPC with the observer beats
τ_h (sgn) on RMSE and chattering with no contraction violation."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "robustness.py"
KEYS = {"controller", "condition", "rmse_m", "max_error_m", "steady_state_error_m", "mean_abs_dtau",
        "fallbacks", "contraction_violations"}


def test_robustness_reduced(tmp_path):
    out = tmp_path / "robustness.json"
    rows_wanted = ["tau_h (sgn)", "LMPC rho=1", "LMPC R_Δ", "LMPC R_Δ+DOB"]
    done = subprocess.run([sys.executable, str(SCRIPT), "--steps", "120", "--conditions", "current", "all",
                           "--controllers", *rows_wanted, "--json", str(out)],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "LMPC R_Δ+DOB" in done.stdout
    rows = json.loads(out.read_text())["rows"]
    assert len(rows) == 2 * len(rows_wanted)
    for row in rows:
        assert KEYS <= set(row), row
        assert len(row["mean_abs_dtau"]) == 3
    by = {(r["condition"], r["controller"]): r for r in rows}
    for name in ("LMPC rho=1", "LMPC R_Δ", "LMPC R_Δ+DOB"):
        assert by["current", name]["steady_state_error_m"] <= 0.02, by["current", name]
    lmpc, ismc = by["all", "LMPC R_Δ+DOB"], by["all", "tau_h (sgn)"]
    assert lmpc["rmse_m"] < ismc["rmse_m"], (lmpc, ismc)
    surge_sway = zip(lmpc["mean_abs_dtau"][:2], ismc["mean_abs_dtau"][:2], strict=True)
    assert all(a <= 0.5 * b for a, b in surge_sway), (lmpc, ismc)
    assert lmpc["contraction_violations"] == 0 and lmpc["fallbacks"] == 0
    assert ismc["contraction_violations"] is None
    assert "disturbance_estimate_mean" in lmpc
