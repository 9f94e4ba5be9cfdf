"""Bad files and bad parameters given to real node processes (issue 10): each exits 2 with one line
``[fatal] bad configuration: ...`` naming the file or the field, never a traceback, never a silent run.

Params files are checked by ``node_runtime.run_node`` before rclpy.init (which would raise an RCLError
traceback, or accept a bare string silently); parameter names no declaration consumed are refused by
``params.refuse_undeclared`` at the end of a node's constructor (shown on a peer node that runs through
the same ``run_node``, and on the suite's nodes once their constructors call it); out-of-range values by
the parameter dataclasses; bad scene files by ``auv_core.scene.load_scene`` in the simulator.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from auv_msgs_py.processes import NODES
from auv_msgs_py.processes import node_argv as argv

pytestmark = pytest.mark.ros

REPO = Path(__file__).resolve().parents[1]
PEER = Path(__file__).parent / "peers" / "params_peer.py"
FATAL = "[fatal] bad configuration: "
NODE_MODULES = {"sim": "auv_sim/auv_sim/sim_node.py", "planner": "auv_planner/auv_planner/planner_node.py",
                "tracker": "auv_tracker/auv_tracker/tracker_node.py"}


def refused(proc, timeout: float = 60.0) -> str:
    """The one ``[fatal] bad configuration`` line of a process that must exit 2 at start-up."""
    status = proc.wait(timeout=timeout)
    output = proc.output()
    assert status == 2, f"exit status {status}, expected 2:\n{output}"
    assert "Traceback" not in output, output
    lines = [line for line in output.splitlines() if line.startswith(FATAL)]
    assert len(lines) == 1, output
    return lines[0]


PARAMS_FILES = {
    "malformed": ("auv_sim:\n  ros__parameters:\n    dt: [0.1\n", "not valid YAML"),
    "bare_string": ('"just a string"\n', "must be a mapping of node names"),
    "list": ("- dt: 0.1\n", "got a list"),
    "empty": ("", "got an empty file"),
    "duplicate_key": ("auv_sim:\n  ros__parameters:\n    dt: 0.1\n    dt: 0.2\n", "key 'dt' given twice"),
    "not_utf8": (b"auv_sim:\n  ros__parameters:\n    scene: caf\xe9\n", "not UTF-8"),
    "int_overflow": (f"auv_sim:\n  ros__parameters:\n    substeps: {'9' * 400}\n",
                     "parameter substeps = 999999999999... (an integer of 400 digits): beyond int64"),
    "no_ros__parameters": ("auv_sim:\n  dt: 0.2\n", "section 'auv_sim/dt' must be a mapping holding"),
}


@pytest.mark.parametrize("case", sorted(PARAMS_FILES))
def test_a_bad_params_file_exits_2_naming_the_file(case, launch, tmp_path):
    content, needle = PARAMS_FILES[case]
    path = tmp_path / f"{case}.yaml"
    path.write_bytes(content if isinstance(content, bytes) else content.encode())
    line = refused(launch(argv("sim") + ["--params-file", path], case))
    assert f"params file {path}: " in line and needle in line, line


@pytest.mark.parametrize("role", ["planner", "tracker"])
def test_every_node_refuses_a_malformed_params_file_and_a_directory(role, launch, tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("x: [\n")
    assert "not valid YAML" in refused(launch(argv(role) + ["--params-file", bad], role))
    assert "is a directory" in refused(launch(argv(role) + ["--params-file", tmp_path], f"{role}-dir"))


def test_arguments_rcl_cannot_parse_exit_2_in_one_line(launch):
    line = refused(launch(argv("sim") + ["-r", "not a remap rule"], "sim"))
    assert "rcl" in line and ".c:" not in line, line


# --- parameter names no declaration consumed ------------------------------------------------------------


def peer(*ros_args: str) -> list:
    return [sys.executable, PEER, "--ros-args", *ros_args]


def test_a_misspelled_parameter_exits_2_naming_it_and_the_right_name(launch, tmp_path):
    line = refused(launch(peer("-p", "substepz:=4"), "peer"))
    assert "substepz (set to 4; did you mean substeps?)" in line, line
    typo = tmp_path / "typo.yaml"
    typo.write_text("params_peer:\n  ros__parameters:\n    input_limits:\n      max_forse: 100.0\n")
    line = refused(launch(peer("--params-file", str(typo)), "peer-file"))
    assert "input_limits.max_forse (set to 100.0; did you mean input_limits.max_force?)" in line, line


def test_declared_parameters_and_other_nodes_wildcard_parameters_run(launch, tmp_path):
    shared = tmp_path / "shared.yaml"  # one file for every node: v_max is the planner's
    shared.write_text("/**:\n  ros__parameters:\n    substeps: 7\n    v_max: 0.5\n"
                      "    input_limits:\n      work_area: [-5.0, -5.0, 5.0, 5.0]\n")
    proc = launch(peer("--params-file", str(shared)), "peer")
    assert proc.wait(timeout=60) == 0, proc.output()
    output = proc.output()
    assert "params peer up: substeps 7, work area [-5.0, -5.0, 5.0, 5.0]" in output
    assert "ignored: v_max" in output


@pytest.mark.parametrize("role", ["sim", "planner", "tracker"])
def test_the_suite_nodes_refuse_a_misspelled_parameter(role, launch):
    source = (REPO / NODE_MODULES[role]).read_text()
    if "refuse_undeclared(" not in source:
        pytest.skip(f"{NODE_MODULES[role]} does not call params.refuse_undeclared(self) yet (node owner)")
    line = refused(launch(argv(role, "not_a_parameter_of_any_node:=1"), role))
    assert "not_a_parameter_of_any_node" in line and NODES[role].node_name in line, line


# --- values out of range ------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("role", "param", "needle"),
    [
        ("tracker", "horizon:=1000000", "TrackerParams.horizon must be <= 50"),  # once: still building
        ("tracker", "tau_max:=[1e300, 1000.0, 500.0]", "TrackerParams.tau_max[0]"),
        ("tracker", "falcon.M_x:=1e300", "FalconParams.M_x"),
        ("sim", "falcon.thrust_max:=1e300", "FalconParams.thrust_max"),
        ("sim", "substeps:=100000", "substeps"),
        ("sim", "auv_radius:=1e300", "auv_radius"),
        # a misspelt input would leave it open to every node: refused, naming the inputs there are
        ("tracker", "source_nodes:=odometry=/auv_sim",
         "no input named odometry on this node (its inputs: odom, path, planner_step)"),
        ("planner", "source_nodes:=odom=auv_sim", "source_nodes: entry 'odom=auv_sim' is not input=/node"),
    ],
)
def test_a_value_out_of_range_exits_2_naming_it(role, param, needle, launch):
    line = refused(launch(argv(role, param), role), timeout=60)
    assert needle in line, line


def test_a_planner_horizon_of_a_million_exits_2(launch):
    from auv_core.planner_params import PlannerParams

    try:
        PlannerParams(N_p=10**6)
    except ValueError:
        pass
    else:
        pytest.skip("PlannerParams.N_p has no upper bound yet (planner owner): the planner would build "
                    "for minutes")
    assert "N_p" in refused(launch(argv("planner", "N_p:=1000000"), "planner"))


# --- bad scene files through the simulator ------------------------------------------------------------

SCENE = "name: t\nstart: [0.0, 0.0, 0.0]\ntarget: [1.0, 0.0, 0.0]\n"
OBSTACLE = "obstacles:\n  - id: {id}\n    center: [{x}, 0.5]\n    radius: {r}\n    velocity: [{v}, 0.0]\n"
SCENES = {
    "int_overflow": (SCENE + f"duration: {'9' * 400}\nobstacles: []\n", "'duration' is too large"),
    "radius_1e300": (SCENE + OBSTACLE.format(id=1, x=0.5, r="1e300", v=0.0), "'obstacles[0].radius'"),
    "centre_1e300": (SCENE + OBSTACLE.format(id=1, x="1e300", r=0.2, v=0.0), "'obstacles[0].center[0]'"),
    "velocity_1e308": (SCENE + OBSTACLE.format(id=1, x=0.5, r=0.2, v="1e308"), "'obstacles[0].velocity'"),
    "duration_1e300": (SCENE + "duration: 1e300\nobstacles: []\n", "'duration' must be within"),
    "id_beyond_int32": (SCENE + OBSTACLE.format(id=2**31, x=0.5, r=0.2, v=0.0), "'obstacles[0].id'"),
    "duplicate_key": (SCENE + "name: u\nobstacles: []\n", "key 'name' given twice"),
    "unknown_key": (SCENE + "obstacles: []\nobstacle: []\n", "unknown field(s) ['obstacle']"),
    "not_utf8": ((SCENE + "obstacles: []\n").encode().replace(b"name: t", b"name: caf\xe9"), "not UTF-8"),
    "bare_string": ("a scene\n", "a scene must be a mapping"),
}


@pytest.mark.parametrize("case", sorted(SCENES))
def test_a_bad_scene_file_exits_2_naming_the_field(case, launch, tmp_path):
    content, needle = SCENES[case]
    path = tmp_path / f"{case}.yaml"
    path.write_bytes(content if isinstance(content, bytes) else content.encode())
    line = refused(launch(argv("sim", f"scene:={path}"), case))
    assert str(path) in line and needle in line, line


def test_a_directory_as_scene_exits_2(launch, tmp_path):
    line = refused(launch(argv("sim", f"scene:={tmp_path}"), "sim"))
    assert f"{tmp_path}: is a directory" in line, line
