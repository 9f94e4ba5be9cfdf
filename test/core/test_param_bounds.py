"""Magnitude limits on the core's parameters (issue 10): finite is not enough, a value must be sane —
``horizon: 1e6`` must not hang the solver build, ``tau_max: 1e300`` or ``M_x: 1e-300`` must not poison
the plant. Each refusal names the field and the value (shortened: a 400-digit integer is not echoed)."""

import pytest

from auv_core.models import FalconParams
from auv_core.tracker import MAX_HORIZON, TrackerParams
from auv_core.validation import (
    require_finite,
    require_in_range,
    require_int_at_least,
    require_positive,
    require_vector,
)


@pytest.mark.parametrize(
    "kwargs, needle",
    [
        ({"M_x": 1e300}, "FalconParams.M_x"),
        ({"M_psi": 1e-300}, "FalconParams.M_psi"),
        ({"D_u": 1e300}, "FalconParams.D_u"),
        ({"X_u": -1.0}, "FalconParams.X_u"),
        ({"thrust_max": 1e300}, "FalconParams.thrust_max"),
        ({"thrust_matrix": ((1e300, 0, 0, 1), (0, 1, 0, 1), (0, 0, 1, 1))}, "FalconParams.thrust_matrix"),
        ({"thrust_matrix": ((1.0, 0.0), (0.0, 1.0), (1.0, 1.0))}, "FalconParams.thrust_matrix"),
        ({"thrust_matrix": (("a", 0, 0), (0, 1, 0), (0, 0, 1))}, "FalconParams.thrust_matrix"),
    ],
)
def test_falcon_params_out_of_range_are_refused(kwargs, needle):
    with pytest.raises(ValueError, match=needle):
        FalconParams(**kwargs)


@pytest.mark.parametrize(
    "kwargs, needle",
    [
        ({"horizon": 10**6}, "TrackerParams.horizon must be <= 50"),
        ({"horizon": 1e6}, "TrackerParams.horizon"),
        ({"horizon": int("9" * 400)}, "400 digits"),
        ({"sample_time": 1e300}, "TrackerParams.sample_time"),
        ({"tau_max": (1e300, 1.0, 1.0)}, r"TrackerParams.tau_max\[0\]"),
        ({"state_weights": (1e300, 1, 1, 1, 1, 1)}, r"TrackerParams.state_weights\[0\]"),
        ({"input_weights": (1, 1, 1e300)}, r"TrackerParams.input_weights\[2\]"),
        ({"sqp_iterations": 10**6}, "TrackerParams.sqp_iterations"),
        ({"max_qp_iterations": 10**9}, "TrackerParams.max_qp_iterations"),
        ({"max_nlp_iterations": 10**9}, "TrackerParams.max_nlp_iterations"),
        ({"max_solve_time": 1e300}, "TrackerParams.max_solve_time"),
        ({"contraction_tol": 2.0}, "TrackerParams.contraction_tol"),
    ],
)
def test_tracker_params_out_of_range_are_refused(kwargs, needle):
    with pytest.raises(ValueError, match=needle) as err:
        TrackerParams(**kwargs)
    assert len(str(err.value)) < 200


def test_the_bounds_themselves_are_accepted():
    assert TrackerParams(horizon=MAX_HORIZON, compile=False).horizon == MAX_HORIZON
    FalconParams(M_x=1e6, thrust_max=1e6, D_r=1e6)


def test_validation_helpers_bound_magnitudes_and_shorten_values():
    assert require_finite("a", -5.0, maximum=5.0) == -5.0
    with pytest.raises(ValueError, match=r"a must be within ±5"):
        require_finite("a", 5.5, maximum=5.0)
    with pytest.raises(ValueError, match=r"a is too large, got 9{12}\.\.\. \(an integer of 400 digits\)"):
        require_finite("a", int("9" * 400))
    with pytest.raises(ValueError, match="must be a number"):
        require_finite("a", True)
    with pytest.raises(ValueError, match=r"b must be <= 3"):
        require_positive("b", 4.0, maximum=3.0)
    with pytest.raises(ValueError, match=r"c must be in \[1, 2\]"):
        require_in_range("c", 0.5, 1.0, 2.0)
    with pytest.raises(ValueError, match=r"d must be <= 10"):
        require_int_at_least("d", 11, 1, 10)
    with pytest.raises(ValueError, match=r"v\[1\] must be within ±1"):
        require_vector("v", [0.0, 2.0], 2, maximum=1.0)
