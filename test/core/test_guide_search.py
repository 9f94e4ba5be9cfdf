"""The guide's search made faster (issue 16) gives the same result as before, bit for bit.

The oracle below is the search as it was (one COO entry per edge, scipy's undirected Dijkstra): every
field of the :class:`GuidePath` (points, arc, cost-to-go, the cost-to-go field, grid) must be equal,
and the "no way" cases (None) the same, on the shipped scenes, the hard scenes and random pictures
(moving and still, overlapping, start or target inside an obstacle, walled in, stall penalties)."""

import math

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from auv_core import guidance
from auv_core.geometry import obstacle_array
from auv_core.guidance import GuidePath, inflated_radii, search_guide
from auv_core.hard_scenes import HARD_DURATION, KINDS, hard_scene
from auv_core.mission import Mission
from auv_core.planner_params import PlannerParams
from auv_core.scene import load_scene, obstacles_at, shipped_scenes

# --- the oracle: the search before issue 16, kept verbatim but for names -----------------------------

_NEIGHBOURS = ((0, 1), (1, 0), (1, 1), (1, -1))
_SNAP_CELLS = 6


def _sweep_distance(cx, cy, o, sweep):
    ax, ay = o[:, 0], o[:, 1]
    dx, dy = o[:, 2] * sweep, o[:, 3] * sweep
    length2 = dx * dx + dy * dy
    safe = np.where(length2 > 1e-18, length2, 1.0)
    s = ((cx[:, None] - ax) * dx + (cy[:, None] - ay) * dy) / safe
    s = np.where(length2 > 1e-18, np.clip(s, 0.0, 1.0), 0.0)
    return np.hypot(cx[:, None] - ax - s * dx, cy[:, None] - ay - s * dy)


def _clearance_field(gx, gy, o, radii, sweep, influence):
    clear = np.full((gy.size, gx.size), influence)
    cell = gx[1] - gx[0] if gx.size > 1 else 1.0
    for j in range(o.shape[0]):
        x0, x1 = sorted((o[j, 0], o[j, 0] + o[j, 2] * sweep))
        y0, y1 = sorted((o[j, 1], o[j, 1] + o[j, 3] * sweep))
        grow = radii[j] + influence
        c0 = max(0, int(math.floor((x0 - grow - gx[0]) / cell)))
        c1 = min(gx.size, int(math.ceil((x1 + grow - gx[0]) / cell)) + 1)
        r0 = max(0, int(math.floor((y0 - grow - gy[0]) / cell)))
        r1 = min(gy.size, int(math.ceil((y1 + grow - gy[0]) / cell)) + 1)
        if c0 >= c1 or r0 >= r1:
            continue
        wx, wy = np.meshgrid(gx[c0:c1], gy[r0:r1])
        d = _sweep_distance(wx.ravel(), wy.ravel(), o[j:j + 1], sweep)[:, 0].reshape(wx.shape) - radii[j]
        np.minimum(clear[r0:r1, c0:c1], d, out=clear[r0:r1, c0:c1])
    return clear


def _snap(xy, free, lo, cell):
    ny, nx = free.shape
    j = int(round((xy[0] - lo[0]) / cell))
    i = int(round((xy[1] - lo[1]) / cell))
    i0, i1 = max(0, i - _SNAP_CELLS), min(ny, i + _SNAP_CELLS + 1)
    j0, j1 = max(0, j - _SNAP_CELLS), min(nx, j + _SNAP_CELLS + 1)
    if i0 >= i1 or j0 >= j1:
        return None
    window = free[i0:i1, j0:j1]
    if not window.any():
        return None
    ii, jj = np.nonzero(window)
    k = int(np.argmin((ii + i0 - i) ** 2 + (jj + j0 - j) ** 2))
    return int(ii[k] + i0), int(jj[k] + j0)


def _dijkstra(start, target, free, phi, lo, cell):
    ny, nx = free.shape
    s = _snap(start, free, lo, cell)
    g = _snap(target, free, lo, cell)
    if s is None or g is None:
        return None
    rows, cols, weights = [], [], []
    index = np.arange(ny * nx).reshape(ny, nx)
    for di, dj in _NEIGHBOURS:
        i0, i1 = 0, ny - di
        j0, j1 = max(0, -dj), nx - max(0, dj)
        a = (slice(i0, i1), slice(j0, j1))
        b = (slice(i0 + di, i1 + di), slice(j0 + dj, j1 + dj))
        both = free[a] & free[b]
        length = cell * math.hypot(di, dj)
        rows.append(index[a][both])
        cols.append(index[b][both])
        weights.append(length * (1.0 + 0.5 * (phi[a][both] + phi[b][both])))
    graph = coo_matrix((np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))),
                       shape=(ny * nx, ny * nx)).tocsr()
    dist, pred = dijkstra(graph, directed=False, indices=g[0] * nx + g[1], return_predecessors=True)
    node = s[0] * nx + s[1]
    if not math.isfinite(dist[node]):
        return None
    path = [node]
    while path[-1] != g[0] * nx + g[1]:
        path.append(int(pred[path[-1]]))
    cells = np.array([(k // nx, k % nx) for k in path], dtype=int)
    return np.asarray(dist).reshape(ny, nx), cells


def oracle_search_guide(start, target, o, pr, penalties=()):
    span = math.dist(start, target)
    pad = max(pr.guide_padding, pr.guide_span * span)
    lo = np.minimum(start, target) - pad
    hi = np.maximum(start, target) + pad
    area = float(np.prod(hi - lo))
    cell = max(pr.guide_cell, math.sqrt(area / pr.guide_max_cells))
    nx = int(math.floor((hi[0] - lo[0]) / cell)) + 1
    ny = int(math.floor((hi[1] - lo[1]) / cell)) + 1
    while nx * ny > pr.guide_max_cells:
        cell *= 1.01
        nx = int(math.floor((hi[0] - lo[0]) / cell)) + 1
        ny = int(math.floor((hi[1] - lo[1]) / cell)) + 1
    gx = lo[0] + cell * np.arange(nx)
    gy = lo[1] + cell * np.arange(ny)
    radii = inflated_radii(o, pr.r_auv) if o.shape[0] else np.zeros(0)
    if o.shape[0]:
        reach = radii + np.hypot(o[:, 2], o[:, 3]) * pr.guide_sweep
        keep = ((o[:, 0] + reach >= lo[0]) & (o[:, 0] - reach <= hi[0])
                & (o[:, 1] + reach >= lo[1]) & (o[:, 1] - reach <= hi[1]))
        o, radii = o[keep], radii[keep]
    for swept in (True, False):
        sweep = pr.guide_sweep if swept else 0.0
        if swept and (pr.guide_sweep == 0.0 or not np.any(np.hypot(o[:, 2], o[:, 3]) > 0.0)):
            continue
        clear = _clearance_field(gx, gy, o, radii, sweep, 3.0 * pr.guide_clearance_scale + cell)
        free = clear >= -0.5 * cell
        phi = pr.guide_clearance_weight * np.exp(-np.maximum(clear, 0.0) / pr.guide_clearance_scale)
        for px, py in penalties:
            phi = phi + pr.guide_stall_penalty * (np.hypot(gx[None, :] - px, gy[:, None] - py)
                                                  <= pr.guide_stall_radius)
        found = _dijkstra(start, target, free, phi, lo, cell)
        if found is not None:
            field, path_cells = found
            points = np.column_stack([gx[path_cells[:, 1]], gy[path_cells[:, 0]]])
            cost = field[path_cells[:, 0], path_cells[:, 1]]
            points = np.vstack([points, target[None, :]])
            cost = np.append(cost, 0.0)
            arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(points, axis=0).T))])
            return GuidePath(points, arc, cost, field, (float(lo[0]), float(lo[1])), cell, swept,
                             nx * ny, 0.0)
    return None


# --- the pictures ---------------------------------------------------------------------------------

def _scene_pictures():
    """(label, start, target, obstacles, params, penalties) of every shipped and hard scene."""
    for name in shipped_scenes():
        scene = load_scene(name)
        params = Mission(scene).planner_params
        for t in (0.0, 0.4 * scene.duration):
            yield (f"{name}@{t:g}", np.array(scene.start[:2]), np.array(scene.target[:2]),
                   obstacle_array(obstacles_at(scene, t)), params, ())
    for kind in KINDS:
        for seed in range(2):
            scene = hard_scene(kind, seed)
            for t in (0.0, 0.5 * HARD_DURATION):
                yield (f"{kind}-{seed}@{t:g}", np.array(scene.start[:2]), np.array(scene.target[:2]),
                       obstacle_array(obstacles_at(scene, t)), PlannerParams(), ())


def _random_picture(seed):
    """A random picture: 0-25 circles (some overlapping, some moving) about the start-target segment,
    the start or the target sometimes inside or beside one, sometimes walled in, sometimes open water
    (equal costs: Dijkstra's ties decide the path), stall penalties."""
    rng = np.random.default_rng([16, seed])
    start = rng.uniform(-4.0, 4.0, 2)
    target = start + rng.uniform(2.0, 8.0) * np.array([math.cos(a := rng.uniform(-math.pi, math.pi)),
                                                       math.sin(a)])
    m = int(rng.integers(0, 26))
    t = rng.uniform(0.0, 1.0, m)[:, None]
    centres = start + t * (target - start) + rng.normal(0.0, 1.0, (m, 2))
    moving = rng.random(m) < 0.5
    velocity = np.where(moving[:, None], rng.uniform(-0.3, 0.3, (m, 2)), 0.0)
    o = np.column_stack([centres, velocity, rng.uniform(0.1, 0.8, m)]).reshape(m, 5)
    kind = seed % 5
    if kind == 1 and m:      # the start inside an obstacle (snapped out, or no way when deep inside)
        o[0, 0:2] = start + rng.uniform(-0.2, 0.2, 2)
    elif kind == 2 and m:    # the target beside an obstacle's surface
        o[0, 0:2] = target + (o[0, 4] + 0.1) * np.array([1.0, 0.0])
    elif kind == 3:          # the target walled in by a ring of still circles: no way
        ring = [(target[0] + 1.0 * math.cos(b), target[1] + 1.0 * math.sin(b), 0.0, 0.0, 0.3)
                for b in np.linspace(0.0, 2.0 * math.pi, 16, endpoint=False)]
        o = np.vstack([o, np.array(ring)])
    elif kind == 4:          # open water but for one circle: uniform edge costs, many equal-cost paths
        o = o[:1]
    penalties = [tuple(start + s * (target - start)) for s in rng.uniform(0.2, 0.8, int(rng.integers(0, 4)))]
    if seed % 3 == 0:        # anywhere: near the box's border, or outside it
        penalties.append(tuple(rng.uniform(-15.0, 15.0, 2)))
    params = PlannerParams(guide_max_cells=int(rng.choice([400, 3000, 20000])),
                           guide_sweep=float(rng.choice([0.0, 2.0, 6.0])))
    return f"random-{seed}", start, target, o, params, penalties


def _same(new: GuidePath | None, old: GuidePath | None) -> bool:
    if new is None or old is None:
        return new is old
    arrays = ("points", "arc", "cost_to_go", "field")
    return (all(np.array_equal(getattr(new, f), getattr(old, f)) for f in arrays)
            and (new.origin, new.cell, new.swept, new.cells) == (old.origin, old.cell, old.swept, old.cells))


def _check(pictures):
    outcomes = []
    for label, start, target, o, params, penalties in pictures:
        new = search_guide(start, target, o, params, penalties)
        old = oracle_search_guide(start, target, o, params, penalties)
        assert _same(new, old), label
        outcomes.append(None if new is None else (new.swept, bool(penalties)))
    return outcomes


def test_the_search_gives_the_old_result_bit_for_bit_on_every_shipped_and_hard_scene():
    outcomes = _check(_scene_pictures())
    assert len(outcomes) >= 40 and any(o is not None for o in outcomes)


def test_the_search_gives_the_old_result_bit_for_bit_on_random_pictures():
    outcomes = _check(_random_picture(seed) for seed in range(60))
    # The pictures reach every case: no way, found with the sweep, found only without it, penalties.
    assert None in outcomes
    assert any(o is not None and o[0] for o in outcomes) and any(o is not None and not o[0] for o in outcomes)
    assert any(o is not None and o[1] for o in outcomes)


@pytest.mark.parametrize("shape", [(1, 7), (7, 1), (2, 2), (2, 3), (3, 2), (5, 9)])
def test_the_graph_on_thin_and_tiny_grids_gives_the_old_distances_and_path(shape):
    """Grids of 1-3 rows or columns, where a cell's slots meet the border on both sides."""
    rng = np.random.default_rng(sum(shape))
    free = rng.random(shape) < 0.85
    free.flat[0] = free.flat[-1] = True
    phi = rng.uniform(0.0, 2.0, shape)
    lo, cell = np.zeros(2), 0.1
    start, target = lo.copy(), lo + cell * np.array([shape[1] - 1, shape[0] - 1])
    new = guidance._dijkstra(start, target, free, phi, lo, cell)
    old = _dijkstra(start, target, free, phi, lo, cell)
    assert (new is None) == (old is None)
    if new is not None:
        assert np.array_equal(new[0], old[0]) and np.array_equal(new[1], old[1])


@pytest.mark.parametrize("shape", [(1, 1), (1, 5), (4, 1), (3, 3), (40, 57)])
def test_every_slot_of_the_graph_points_into_the_grid(shape):
    """scipy does not check a sparse graph's indices: a slot beyond the border must still name a cell
    (with weight ∞), or the search reads outside its arrays."""
    free = np.ones(shape, dtype=bool)
    weights, neighbours, first = guidance._graph(free, np.zeros(shape), 0.1)
    assert neighbours.min() >= 0 and neighbours.max() < free.size
    assert weights.size == neighbours.size == first[-1] == 8 * free.size
    m, n = shape  # every slot with a neighbour is an edge: 8 per cell less the border's
    assert np.isfinite(weights).sum() == 8 * m * n - 6 * (m + n) + 4


@pytest.mark.parametrize("cells", [3000, 20000])
def test_the_warm_up_is_a_full_size_search_and_changes_no_result(cells):
    pictures = [_random_picture(seed) for seed in range(8)]
    before = [search_guide(start, target, o, params, penalties)
              for _, start, target, o, params, penalties in pictures]
    warmed = guidance.warm_up_search(PlannerParams(guide_max_cells=cells))
    assert warmed is not None and 0.95 * cells <= warmed.cells <= cells
    after = [search_guide(start, target, o, params, penalties)
             for _, start, target, o, params, penalties in pictures]
    assert all(_same(a, b) for a, b in zip(after, before, strict=True))


def test_the_background_warm_up_imports_and_searches_with_the_planners_grid_size(monkeypatch):
    seen = []
    monkeypatch.setattr(guidance, "_WARMING", None)
    monkeypatch.setattr(guidance, "warm_up_search", lambda params: seen.append(params.guide_max_cells))
    params = PlannerParams(guide_max_cells=5000)
    guidance.GlobalGuide(params)
    guidance.wait_search_ready()
    assert seen == [5000]
    assert guidance.warm_search(PlannerParams()) is guidance._WARMING and seen == [5000]  # once a process


def test_the_benchmark_compares_two_trees_and_refuses_different_results(tmp_path, capsys):
    import importlib.util
    import shutil
    import sys
    from pathlib import Path

    repo = Path(__file__).resolve().parents[2]
    spec = importlib.util.spec_from_file_location("bench_guide", repo / "scripts" / "bench_guide.py")
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    other = tmp_path / "auv_core"
    shutil.copytree(repo / "src" / "auv_core", other, ignore=shutil.ignore_patterns("__pycache__"))

    def run():
        try:
            return bench.main(["--scenes", "wall", "--repeats", "2", "--against", str(other)])
        finally:  # the other tree is imported under one name: forget it before the next run
            for name in [m for m in sys.modules if m.startswith(bench.OTHER)]:
                del sys.modules[name]

    assert run() == 0 and "results identical" in capsys.readouterr().out
    guide = other / "guidance.py"  # the other tree blocks a little less of each obstacle's rim
    source = guide.read_text()
    assert "free = clear >= -0.5 * cell" in source
    guide.write_text(source.replace("free = clear >= -0.5 * cell", "free = clear >= -0.4 * cell"))
    assert run() == 1 and "differ" in capsys.readouterr().err
