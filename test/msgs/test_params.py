"""params: bad ROS params files are refused naming the file and what is wrong (before rclpy.init, which
would raise an RCLError traceback or accept them silently), and parameters no declaration consumed
are refused naming them (rclpy ignores a misspelled name without a word). No ROS context is started:
the node of ``refuse_undeclared`` is a stand-in with rclpy's attributes."""

from types import SimpleNamespace

import pytest

from auv_msgs_py.params import ParameterError, check_params_file, refuse_undeclared, ros_arguments


def _file(tmp_path, content, name="p.yaml"):
    path = tmp_path / name
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content)
    return path


def test_a_good_file_is_read_as_sections_of_dotted_names(tmp_path):
    path = _file(tmp_path, "/**:\n  ros__parameters:\n    dt: 0.2\n    falcon:\n      M_x: 300.0\n"
                           "ns:\n  auv_sim:\n    ros__parameters:\n      substeps: 4\n"
                           "lmpc_tracker:\n  ros__parameters:\n")
    assert check_params_file(path) == {"/**": {"dt": 0.2, "falcon.M_x": 300.0},
                                       "ns/auv_sim": {"substeps": 4}, "lmpc_tracker": {}}


@pytest.mark.parametrize(
    "content, needle",
    [
        ("auv_sim:\n  ros__parameters:\n    dt: [0.1\n", "not valid YAML"),
        ('"just a string"\n', "must be a mapping of node names"),
        ("- 1\n- 2\n", "got a list"),
        ("", "got an empty file"),
        ("auv_sim:\n  ros__parameters:\n    dt: 0.1\n    dt: 0.2\n",
         "key 'dt' given twice, at lines 3 and 4"),
        (b"auv_sim:\n  ros__parameters:\n    scene: caf\xe9\n",
         "not UTF-8 text (byte 0xe9 at line 3, offset 42)"),
        (f"auv_sim:\n  ros__parameters:\n    substeps: {'9' * 400}\n",
         "parameter substeps = 999999999999... (an integer of 400 digits): beyond int64"),
        ("auv_sim:\n  ros__parameters:\n    falcon:\n      thrust_matrix: [1, 99999999999999999999]\n",
         "parameter falcon.thrust_matrix"),
        ("auv_sim: 5\n", "section 'auv_sim' must be a mapping holding ros__parameters"),
        ("auv_sim:\n  dt: 0.2\n", "section 'auv_sim/dt' must be a mapping holding ros__parameters"),
        ("ros__parameters:\n  dt: 0.2\n", "must be under a node name"),
        ("auv_sim:\n  ros__parameters: [1, 2]\n", "auv_sim.ros__parameters must be a mapping"),
    ],
)
def test_a_bad_file_is_refused_naming_it(tmp_path, content, needle):
    path = _file(tmp_path, content)
    with pytest.raises(ParameterError) as err:
        check_params_file(path)
    msg = str(err.value)
    assert msg.startswith(f"params file {path}: ") and needle in msg and "\n" not in msg, msg
    assert len(msg) < 300


def test_a_missing_file_or_a_directory_is_refused(tmp_path):
    with pytest.raises(ParameterError, match="no such file"):
        check_params_file(tmp_path / "nope.yaml")
    with pytest.raises(ParameterError, match="is a directory"):
        check_params_file(tmp_path)


def test_ros_arguments_are_found_only_among_the_ros_args():
    argv = ["node", "--params-file", "not-ros.yaml", "--ros-args", "--params-file", "a.yaml", "-p", "x:=1",
            "-r", "__node:=n", "--param", "y:=2", "--", "--params-file", "after.yaml",
            "--ros-args", "--params-file", "b.yaml"]
    assert ros_arguments(argv) == (["a.yaml", "b.yaml"], ["x:=1", "y:=2"])


class _Node:
    """rclpy's Node as refuse_undeclared sees it: the overrides it was given and what it declared."""

    def __init__(self, overrides, declared, name="/auv_sim"):
        self._parameter_overrides = {k: SimpleNamespace(value=v) for k, v in overrides.items()}
        self._parameters = dict.fromkeys(declared)
        self._name = name
        self.logged = []

    def has_parameter(self, name):
        return name in self._parameters

    def get_fully_qualified_name(self):
        return self._name

    def get_logger(self):
        return SimpleNamespace(info=self.logged.append)


DECLARED = ("use_sim_time", "dt", "substeps", "falcon.M_x")


def test_everything_declared_passes():
    refuse_undeclared(_Node({"dt": 0.2, "falcon.M_x": 300.0}, DECLARED), argv=[])


def test_a_misspelled_command_line_parameter_is_refused_with_a_suggestion():
    node = _Node({"substepz": 4, "dt": 0.2}, DECLARED)
    with pytest.raises(ParameterError, match=r"node /auv_sim has no parameter substepz \(set to 4; did you "
                                             r"mean substeps\?\)"):
        refuse_undeclared(node, argv=["n", "--ros-args", "-p", "substepz:=4"])


def test_a_name_in_a_section_for_this_node_is_refused(tmp_path):
    path = _file(tmp_path, "auv_sim:\n  ros__parameters:\n    falcon:\n      M_xx: 3.0\n")
    with pytest.raises(ParameterError, match=r"falcon.M_xx \(set to 3.0; did you mean falcon.M_x\?\)"):
        refuse_undeclared(_Node({"falcon.M_xx": 3.0}, DECLARED), argv=["n", "--ros-args", "--params-file",
                                                                        str(path)])


def test_a_name_only_in_a_wildcard_section_is_another_nodes_and_only_logged(tmp_path):
    path = _file(tmp_path, "/**:\n  ros__parameters:\n    v_max: 0.5\n    dt: 0.2\n")
    node = _Node({"v_max": 0.5, "dt": 0.2}, DECLARED)
    refuse_undeclared(node, argv=["n", "--ros-args", "--params-file", str(path)])
    assert node.logged and "v_max" in node.logged[0]
    # ... unless this node is also given it by name:
    named = _file(tmp_path, "/auv_sim:\n  ros__parameters:\n    v_max: 0.5\n", "named.yaml")
    with pytest.raises(ParameterError, match="v_max"):
        refuse_undeclared(node, argv=["n", "--ros-args", "--params-file", str(path), "--params-file",
                                      str(named)])


def test_the_nodes_get_what_the_mission_derives_from_the_plant():
    """Under the realistic profile the tracker node must predict with the plant's 0.1 s thruster lag (an
    unmodelled one destabilises it: the DDS missions on fig7 and fig4_current collided when the node
    was not told) and the planner node must plan with the navigation margin."""
    from auv_core.plant_profile import load_profile
    from auv_core.scene import load_scene
    from auv_msgs_py.params import mission_parameters

    mission = load_profile("realistic").mission(load_scene("fig4"))
    nodes = mission_parameters(mission)
    assert nodes["lmpc_tracker"]["thruster_time_constant"] == mission.sim_params.thruster_time_constant == 0.1
    assert nodes["auv_sim"]["thruster_time_constant"] == 0.1
    assert nodes["empc_planner"]["r_auv"] == pytest.approx(mission.vehicle.radius + mission.tracking_margin
                                                           + mission.navigation_margin)
    assert mission.navigation_margin == pytest.approx(0.1)  # odometry 2σ; obstacles carry σ_o
    # The obstacle markers carry no σ: the planner node is told the plant's obstacle noise, so over DDS
    # it inflates them and its trigger has the dead-band, as in the ROS-free loop (without it the DDS
    # fig4 mission re-solved at all 67 steps, 14 of 62 with it).
    sensing = mission.sim_params.sensing
    assert nodes["empc_planner"]["obstacle_position_sigma"] == sensing.obstacle_position_sigma == 0.05
    assert nodes["empc_planner"]["obstacle_velocity_sigma"] == sensing.obstacle_velocity_sigma == 0.02
    ideal = mission_parameters(type(mission)(load_scene("fig4")))  # no profile: the ideal sensor
    assert "obstacle_position_sigma" not in ideal["empc_planner"]


def test_obstacle_markers_carry_the_sigma_their_receiver_knows():
    from auv_core.obstacles import ObstacleState
    from auv_msgs_py import conversions as cv

    sent = [ObstacleState(3, (1.0, 2.0), 0.3, (0.1, 0.0))]
    (got,) = cv.obstacles_from_markers(cv.obstacles_to_markers(sent, 1.0), position_sigma=0.05,
                                       velocity_sigma=0.02)
    assert (got.center, got.radius, got.position_sigma, got.velocity_sigma) == ((1.0, 2.0), 0.3, 0.05, 0.02)
    (exact,) = cv.obstacles_from_markers(cv.obstacles_to_markers(sent, 1.0))
    assert exact.position_sigma == exact.velocity_sigma == 0.0
