"""Live parameters over DDS: a plain rclpy node declares core dataclasses through LiveParameters, a
second node changes them with the SetParameters services, as `ros2 param set` does."""

from __future__ import annotations

import pytest
from rcl_interfaces.msg import ParameterType
from rcl_interfaces.srv import DescribeParameters, SetParameters, SetParametersAtomically
from rclpy.parameter import Parameter
from ros_client import call, client_nodes

from auv_core.allocation import AllocationParams
from auv_core.models import FalconParams
from auv_core.planner_params import PlannerParams
from auv_core.tracker import TrackerParams
from auv_msgs_py.live_params import LiveParameters
from auv_msgs_py.params import READ_ONLY_PARAMETERS, ParameterError, declare_dataclass

TIMEOUT_S = 20.0


@pytest.fixture
def pair():
    """(node under test, its LiveParameters, a client node), spun by one executor thread."""
    from domain_coordinator import domain_id

    live = []
    with domain_id() as did, client_nodes(did, "live_params_test", "live_params_client",
                                          setup=lambda nodes: live.append(LiveParameters(nodes[0]))) \
            as (node, client):
        yield node, live[0], client


def _call(client, service_type, service, request):
    return call(client, service_type, service, request, TIMEOUT_S)


def _set(client, *pairs, atomic=False):
    params = [Parameter(name, value=value).to_parameter_msg() for name, value in pairs]
    if atomic:
        request = SetParametersAtomically.Request(parameters=params)
        return [_call(client, SetParametersAtomically, "/live_params_test/set_parameters_atomically",
                      request).result]
    return _call(client, SetParameters, "/live_params_test/set_parameters",
                 SetParameters.Request(parameters=params)).results


def test_a_valid_change_is_accepted_and_handed_over_whole(pair):
    node, live, client = pair
    start = live.declare("planner", PlannerParams, read_only=READ_ONLY_PARAMETERS["empc_planner"])
    assert start.v_max == 0.8 and live.take() == {}
    (result,) = _set(client, ("v_max", 0.3))
    assert result.successful, result.reason
    assert node.get_parameter("v_max").value == 0.3  # visible to `ros2 param get`
    handed = live.take()
    assert set(handed) == {"planner"}
    new = handed["planner"]
    assert isinstance(new, PlannerParams) and new.v_max == 0.3
    assert new.omega_max == start.omega_max and new.N_p == start.N_p  # everything else as it was
    assert live.take() == {}  # handed over once


def test_an_invalid_change_is_refused_with_the_dataclass_reason_and_nothing_changes(pair):
    node, live, client = pair
    live.declare("tracker", TrackerParams, read_only=READ_ONLY_PARAMETERS["lmpc_tracker"])
    # rho = 5 is outside its declared range (0, 1]: refused before the callback, naming the bound
    (result,) = _set(client, ("rho", 5.0))
    assert not result.successful and "rho" in result.reason and "Max: 1.0" in result.reason
    # a negative wrench bound passes the descriptor (an array) and is refused by TrackerParams itself
    (result,) = _set(client, ("tau_max", [1000.0, -1.0, 500.0]))
    assert not result.successful
    assert "TrackerParams.tau_max[1] must be > 0" in result.reason, result.reason
    assert list(node.get_parameter("tau_max").value) == [1000.0, 1000.0, 500.0]
    assert node.get_parameter("rho").value == 1.0
    assert live.take() == {} and live.refused == 1
    (result,) = _set(client, ("rho", 0.5))
    assert result.successful and live.take()["tracker"].rho == 0.5


def test_read_only_parameters_are_refused(pair):
    node, live, client = pair
    live.declare("tracker", TrackerParams, read_only=READ_ONLY_PARAMETERS["lmpc_tracker"])
    live.declare("falcon", FalconParams, prefix="falcon.", read_only=READ_ONLY_PARAMETERS["lmpc_tracker"])
    horizon = TrackerParams().horizon
    for name, value in (("horizon", horizon + 5), ("solver", "ipopt"), ("falcon.M_x", 300.0)):
        (result,) = _set(client, (name, value))
        assert not result.successful and "read-only" in result.reason, (name, result.reason)
    assert node.get_parameter("horizon").value == horizon and live.take() == {}


def test_coupled_fields_change_together_atomically(pair):
    node, live, client = pair
    live.declare("planner", PlannerParams)
    # escape_depth must stay below collision_margin (0.02 m): alone it is refused ...
    (result,) = _set(client, ("escape_depth", 0.03))
    assert not result.successful and "collision_margin" in result.reason
    # ... with collision_margin raised in the same atomic call it is accepted, both in one object
    (result,) = _set(client, ("collision_margin", 0.05), ("escape_depth", 0.03), atomic=True)
    assert result.successful, result.reason
    new = live.take()["planner"]
    assert (new.collision_margin, new.escape_depth) == (0.05, 0.03)


def test_descriptors_carry_units_ranges_and_read_only(pair):
    node, live, client = pair
    live.declare("tracker", TrackerParams, read_only=READ_ONLY_PARAMETERS["lmpc_tracker"])
    live.declare("allocation", AllocationParams, prefix="allocation.")
    names = ["rho", "horizon", "sample_time", "tau_max", "allocation.error_weights"]
    response = _call(client, DescribeParameters, "/live_params_test/describe_parameters",
                     DescribeParameters.Request(names=names))
    d = {desc.name: desc for desc in response.descriptors}
    assert d["rho"].floating_point_range[0].from_value == 0.0
    assert d["rho"].floating_point_range[0].to_value == 1.0 and not d["rho"].read_only
    assert (d["horizon"].integer_range[0].from_value, d["horizon"].integer_range[0].to_value) == (2, 50)
    assert d["horizon"].read_only and d["sample_time"].read_only
    assert "[s]" in d["sample_time"].description
    assert "(N, N, N m)" in d["tau_max"].description
    assert d["tau_max"].type == ParameterType.PARAMETER_DOUBLE_ARRAY
    assert "dimensionless" in d["allocation.error_weights"].description


def test_a_bad_start_up_value_is_refused_by_the_dataclass_not_the_range(pair):
    node, live, client = pair
    node._parameter_overrides["v_max"] = Parameter("v_max", value=30.0)
    with pytest.raises(ParameterError, match=r"PlannerParams.v_max must be <= 10, got 30.0"):
        declare_dataclass(node, PlannerParams)


def test_a_six_thruster_matrix_through_parameters(pair):
    node, live, client = pair
    six = [0.7, 0.7, 0.7, 0.7, 0.0, 0.0, -0.7, 0.7, 0.7, -0.7, 1.0, 1.0, 0.6, -0.6, 0.2, -0.2, 0.3, -0.3]
    node._parameter_overrides["falcon.thrust_matrix"] = Parameter("falcon.thrust_matrix", value=six)
    falcon = live.declare("falcon", FalconParams, prefix="falcon.")
    assert len(falcon.thrust_matrix) == 3 and len(falcon.thrust_matrix[0]) == 6
    (result,) = _set(client, ("falcon.thrust_matrix", six[:17]))
    assert not result.successful and "3 x n matrix" in result.reason
