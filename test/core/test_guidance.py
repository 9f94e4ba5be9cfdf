"""The global guide beside the EMPC (issue 13): reaches where the 2 s horizon alone parks, says so when
there is no way, bounded in cost, and off for the paper's method."""

import math
import time

import numpy as np
import pytest

from auv_core.closed_loop import run_closed_loop
from auv_core.geometry import obstacle_array
from auv_core.guidance import GUIDE_OFF, search_guide
from auv_core.hard_scenes import KINDS, hard_scene, way_exists
from auv_core.mission import Mission
from auv_core.planner_params import PlannerParams
from auv_core.planning_run import planning_mission, run_scene
from auv_core.scene import load_scene, parse_scene, random_scene
from auv_core.tracker import LmpcTracker

AHEAD = {"name": "ahead", "start": [-3, 0, 0], "target": [3, 0, 0], "duration": 40,
         "obstacles": [{"id": 1, "center": [0, 0], "radius": 1.0}]}


@pytest.fixture(scope="module")
def tracker():
    return LmpcTracker()


def test_one_large_obstacle_dead_ahead_is_passed_with_the_guide_and_reported_without(tracker):
    scene = parse_scene(AHEAD)
    guided = run_closed_loop(Mission(scene), tracker)
    assert guided.outcome == "reached", guided.reason
    assert guided.min_clearance > 0.0 and guided.non_finite_outputs == 0
    paper = run_closed_loop(Mission(scene, planner={"guidance": False}), tracker)
    # The SPEC's planner alone parks in front of it; the loop says so instead of timing out silently.
    assert paper.outcome == "stalled", paper.reason
    assert paper.final_distance > 2.0


def test_the_shipped_wall_scene_is_reached_round_the_wall(tracker):
    scene = load_scene("wall")
    assert way_exists(scene, PlannerParams().r_auv)
    r = run_closed_loop(Mission(scene), tracker)
    assert r.outcome == "reached", r.reason
    assert r.min_clearance > 0.0
    assert np.min(r.positions[:, 1]) < -1.2  # it went round the south end of the wall


def test_an_enclosed_target_ends_as_no_feasible_plan_not_as_a_timeout(tracker):
    ring = [{"id": k + 1, "center": [2.0 + 1.0 * math.cos(a), 1.0 * math.sin(a)], "radius": 0.25}
            for k, a in enumerate(np.linspace(0, 2 * math.pi, 14, endpoint=False))]
    scene = parse_scene({"name": "ring", "start": [-2, 0, 0], "target": [2, 0, 0], "duration": 60,
                         "obstacles": ring})
    mission = Mission(scene)
    assert not way_exists(scene, mission.planner_params.r_auv)
    r = run_closed_loop(mission, tracker)
    assert r.outcome == "no_feasible_plan", r.reason
    assert "no way" in r.reason and r.sim_time < 20.0
    assert r.min_clearance > 0.0


def test_the_paper_method_has_no_guide_and_table_1_runs_it():
    run = run_scene(planning_mission(load_scene("fig4")))
    assert all(s.guide == GUIDE_OFF for s in run.steps)
    solves = [s for s in run.steps if s.solved]
    assert solves and all(s.aim == (2.5, 2.0, 0.0) for s in solves if s.aim is not None)
    assert not any(s.cause and s.cause.startswith("guide") for s in solves)


def test_the_guide_search_is_bounded_on_a_huge_scene():
    params = PlannerParams()
    rng = np.random.default_rng(3)
    o = np.column_stack([rng.uniform(0, 800, 400), rng.uniform(-50, 50, 400), np.zeros(400), np.zeros(400),
                         rng.uniform(0.2, 1.0, 400)])
    started = time.perf_counter()
    path = search_guide(np.array([0.0, 0.0]), np.array([800.0, 0.0]), o, params)
    elapsed = time.perf_counter() - started
    assert path is not None and path.cells <= params.guide_max_cells
    assert elapsed < 1.0, elapsed  # one grid of at most guide_max_cells, whatever the scene's size


def test_the_guide_goes_round_a_wall_and_finds_no_way_into_a_closed_ring():
    params = PlannerParams()
    wall = obstacle_array(load_scene("wall").obstacles[k].state_at(0.0) for k in range(11))  # type: ignore[arg-type]
    path = search_guide(np.array([-3.0, 0.0]), np.array([3.0, 0.0]), wall, params)
    assert path is not None and path.points[:, 1].min() < -1.2 - 0.25 - params.r_auv
    d = np.hypot(path.points[:, None, 0] - wall[None, :, 0], path.points[:, None, 1] - wall[None, :, 1])
    assert np.all(d >= wall[None, :, 4] + params.r_auv - path.cell)
    ring = np.array([(1.0 * math.cos(a), 1.0 * math.sin(a), 0.0, 0.0, 0.25)
                     for a in np.linspace(0, 2 * math.pi, 14, endpoint=False)])
    assert search_guide(np.array([-3.0, 0.0]), np.array([0.0, 0.0]), ring, params) is None


def test_guide_parameters_are_validated_naming_the_field():
    with pytest.raises(ValueError, match="guide_max_cells"):
        PlannerParams(guide_max_cells=10)
    with pytest.raises(ValueError, match="guide_lookahead"):
        PlannerParams(guide_lookahead=-1.0)
    with pytest.raises(ValueError, match="guidance"):
        PlannerParams(guidance="yes")  # type: ignore[arg-type]


def test_hard_scenes_are_reproducible_and_the_check_tells_a_narrow_gap_from_a_closed_one():
    for kind in KINDS:
        assert hard_scene(kind, 5) == hard_scene(kind, 5)
    gaps = {}
    for seed in range(20):
        scene = hard_scene("narrow", seed)
        a, b = scene.obstacles[0], scene.obstacles[-1]  # the two circles either side of the gap
        gaps[seed] = (math.dist(a.center, b.center) - a.radius - b.radius, way_exists(scene, 0.17))
    assert all(ok == (gap >= 0.34) for gap, ok in gaps.values()), gaps
    assert any(ok for _, ok in gaps.values()) and not all(ok for _, ok in gaps.values())
    with pytest.raises(ValueError, match="kind"):
        hard_scene("maze", 0)


@pytest.mark.parametrize("name", ["fig4", "fig6", "fig7"])
def test_with_the_defaults_the_trigger_costs_no_path_length_and_saves_solves(name):
    """Issue 13's path-quality target on the Table 1 scenes: the planner's defaults (guide on, event
    solves with event_rti_iterations Gauss-Newton QPs), trigger on vs off."""
    defaults = PlannerParams()
    scene = load_scene(name)
    kw = {"guidance": True, "event_rti_iterations": defaults.event_rti_iterations}
    off = run_scene(planning_mission(scene, event_triggered=False, **kw))
    on = run_scene(planning_mission(scene, event_triggered=True, **kw))
    assert on.reached and off.reached
    assert on.path_length <= 1.05 * off.path_length, (on.path_length, off.path_length)
    assert off.solves >= 7 * on.solves, (off.solves, on.solves)
    assert on.min_clearance_between > 0.0


def test_event_iterations_are_validated():
    with pytest.raises(ValueError, match="event_rti_iterations"):
        PlannerParams(event_rti_iterations=0)


def test_soak_seed_424309_an_obstacle_starting_to_move_beside_a_guided_pass_is_not_hit(tracker):
    """The guide once aimed along a line grazing a resting obstacle, which then moved into the vehicle
    (−0.005 m): intermediate aims now need guide_sight_margin."""
    scene = random_scene(424309, appear_probability=0.0)
    r = run_closed_loop(Mission(scene), tracker)
    assert r.outcome == "reached", r.reason
    assert r.min_clearance > 0.0


def test_a_planner_process_loads_scipy_in_the_background_of_building_a_guide_and_a_missing_one_refuses_it(
        monkeypatch):
    """Importing scipy.sparse.csgraph costs ~0.25-0.45 s CPU: not at import, not in the way of the
    configure (a background thread started by building a guide) and not on the first solve's step. Its
    absence must still refuse the guide when it is built (configure)."""
    import subprocess
    import sys

    from auv_core import guidance

    code = ("import sys, auv_core.planner, auv_core.fleet; assert 'scipy' not in sys.modules, 'loaded'; "
            "from auv_core.guidance import search_guide; import numpy as np; "
            "from auv_core.planner_params import PlannerParams; "
            "assert search_guide(np.array([-3.0, 0.0]), np.array([3.0, 0.0]), "
            "np.array([[0.0, 0.0, 0.0, 0.0, 1.0]]), PlannerParams(), []) is not None; "
            "assert 'scipy.sparse.csgraph' in sys.modules")
    warm = ("import sys, auv_core.guidance as g; from auv_core.planner_params import PlannerParams; "
            "g.GlobalGuide(PlannerParams(guidance=False)); assert g._WARMING is None, 'warmed, no guide'; "
            "g.GlobalGuide(PlannerParams()); t = g.warm_search(); assert t.name == 'guide-search-import'; "
            "t.join(60); assert 'scipy.sparse.csgraph' in sys.modules")
    proc = subprocess.run([sys.executable, "-c", warm], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    monkeypatch.setattr(guidance.importlib.util, "find_spec", lambda name: None)
    with pytest.raises(ImportError, match="needs scipy"):
        guidance.GlobalGuide(PlannerParams())
    assert guidance.GlobalGuide(PlannerParams(guidance=False)).state == GUIDE_OFF
