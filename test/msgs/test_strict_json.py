"""summary.json is standard JSON: a value nobody measured is null, never Python's NaN token."""

from __future__ import annotations

import json
import math

from auv_msgs_py.processes import strict_json


def test_non_finite_values_are_written_as_null_and_the_file_parses_strictly():
    text = strict_json({"vehicles": [{"tracking_rmse_m": math.nan, "reached": True}],
                        "min_inter_vehicle_m": math.inf, "steps": (1, -math.inf, 2.5)})
    assert "NaN" not in text and "Infinity" not in text

    def refuse(token):
        raise ValueError(f"non-standard JSON token {token}")

    data = json.loads(text, parse_constant=refuse)
    assert data == {"vehicles": [{"tracking_rmse_m": None, "reached": True}], "min_inter_vehicle_m": None,
                    "steps": [1, None, 2.5]}
