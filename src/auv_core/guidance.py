"""Global guidance beside the event-triggered MPC (issue 13; beyond the SPEC, ``PlannerParams.guidance``).

The SPEC's OCP looks 2 s ahead and pulls straight at the target: an obstacle or a wall on the straight
line is a local minimum it parks in front of. The guide is a shortest-path search over the current
obstacle picture whose result enters the OCP as an **intermediate target** (the "aim"): while the target
is in sight (the straight segment to it clear of every inflated circle) the aim *is* the target and
the planner is the paper's; otherwise the aim is the farthest point of the guide path, within
``guide_lookahead`` of the vehicle along it, that the vehicle can see. Equations in docs/PLANNING.md.

The search (``search_guide``): a grid over the box of vehicle and target (padded), at most
``guide_max_cells`` cells, so a huge scene coarsens the grid instead of stalling a step. A cell is
blocked when its centre lies within R_j − h/2 of obstacle j's predicted sweep (the segment from its
centre now to where it will be after ``guide_sweep`` s at constant velocity), R_j = r_j + r_auv,
h the cell size (half a cell of slack so a gap the planner can pass is never closed by the
quantisation; a gap the grid lets through but the planner cannot is caught by the stall rule).
Edges join 8-neighbours, weight = length·(1 + w·(φ_a + φ_b)/2), φ = exp(−c/σ) with c the cell's
clearance to the nearest inflated sweep and w = ``guide_clearance_weight``, σ = ``guide_clearance_scale``
(so the guide prefers wide passages), plus ``guide_stall_penalty`` within ``guide_stall_radius`` of each
place the vehicle stalled. Dijkstra from the target (scipy's C implementation) gives the cost-to-go of
every cell and the path. If no path exists with the sweep, the search is repeated on the obstacles where
they are now; if none exists then either, the guide reports ``no_way``.

Clock-free and ROS-free: every call takes t [s], the pose (x, y, ψ) [m, m, rad] in the world frame ENU
and the obstacles as a ``geometry.obstacle_array`` (x, y, vx, vy, r) [m, m/s].
"""

from __future__ import annotations

import importlib.util
import math
import threading
import time
from dataclasses import dataclass

import numpy as np

from .planner_params import PlannerParams
from .trigger import CAUSE_GUIDE_BLOCKED, CAUSE_GUIDE_STALLED, CAUSE_GUIDE_WAYPOINT

#: Guide states reported with each planner step.
GUIDE_OFF = "off"          # guidance disabled (the paper's method)
GUIDE_DIRECT = "direct"    # the target is in sight: the aim is the target
GUIDE_PATH = "guided"      # the aim is a point of the guide path
GUIDE_NO_WAY = "no_way"    # the search found no way to the target on the current picture


_SNAP_CELLS = 6  # a blocked start/target cell is moved to the nearest free one within this many cells


@dataclass(frozen=True)
class GuidePath:
    """One search result. ``points`` (K, 2) [m] from the vehicle's cell to the target (the exact target
    last), ``arc`` (K,) their arc length from the first [m], ``cost_to_go`` (K,) [m, weighted];
    ``field`` the cost-to-go of every cell (inf where blocked or cut off), on the grid ``origin`` (x, y of
    cell (0, 0)'s centre) [m], ``cell`` [m]; ``swept``: found with the obstacles' sweep (else on the
    picture now); ``cells`` the grid's size; ``seconds`` the search's wall time."""

    points: np.ndarray
    arc: np.ndarray
    cost_to_go: np.ndarray
    field: np.ndarray
    origin: tuple[float, float]
    cell: float
    swept: bool
    cells: int
    seconds: float

    def cost_at(self, xy: np.ndarray) -> float:
        """Cost-to-go [m] at the position xy: the field at its cell, else the nearest path point's plus
        the straight distance to it."""
        j = int(round((xy[0] - self.origin[0]) / self.cell))
        i = int(round((xy[1] - self.origin[1]) / self.cell))
        if 0 <= i < self.field.shape[0] and 0 <= j < self.field.shape[1] and math.isfinite(self.field[i, j]):
            return float(self.field[i, j])
        d = np.hypot(self.points[:, 0] - xy[0], self.points[:, 1] - xy[1])
        k = int(np.argmin(d))
        return float(self.cost_to_go[k] + d[k])


def inflated_radii(o: np.ndarray, r_auv: float) -> np.ndarray:
    """R_j = r_j + r_auv [m]: the circles the vehicle's centre must stay out of."""
    radii: np.ndarray = o[:, 4] + r_auv
    return radii


def segment_clear(a: np.ndarray, b: np.ndarray, o: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """For segments from ``a`` (2,) to each row of ``b`` (K, 2): True where the segment keeps at least
    ``radii`` (M,) from every obstacle centre of ``o`` (M rows, at their positions now)."""
    if o.shape[0] == 0:
        return np.ones(b.shape[0], dtype=bool)
    d = b - a  # (K, 2)
    length2 = np.maximum(np.einsum("ij,ij->i", d, d), 1e-18)
    rel = o[None, :, 0:2] - a[None, None, :]  # (1, M, 2)
    s = np.clip(np.einsum("kmj,kj->km", np.broadcast_to(rel, (b.shape[0], o.shape[0], 2)), d)
                / length2[:, None], 0.0, 1.0)
    px = a[0] + s * d[:, 0:1] - o[None, :, 0]
    py = a[1] + s * d[:, 1:2] - o[None, :, 1]
    ok: np.ndarray = np.all(px * px + py * py >= radii[None, :] ** 2, axis=1)
    return ok


def _sweep_distance(x: np.ndarray, y: np.ndarray, ob: np.ndarray, sweep: float) -> np.ndarray:
    """Distance [m] from the grid points (column centres x (1, n), row centres y (m, 1)) to obstacle
    ``ob``'s swept segment c → c + w·sweep: (m, n)."""
    ex, ey = x - ob[0], y - ob[1]
    dx, dy = ob[2] * sweep, ob[3] * sweep
    length2 = dx * dx + dy * dy
    if length2 <= 1e-18:  # still, or no sweep: the distance to the centre
        still: np.ndarray = np.hypot(ex, ey)
        return still
    s = np.clip((ex * dx + ey * dy) / length2, 0.0, 1.0)
    distance: np.ndarray = np.hypot(ex - s * dx, ey - s * dy)
    return distance


def _clearance_field(gx: np.ndarray, gy: np.ndarray, o: np.ndarray, radii: np.ndarray, sweep: float,
                     influence: float) -> np.ndarray:
    """(ny, nx) clearance [m] of each cell centre to the nearest inflated sweep (negative inside), each
    obstacle evaluated only over the cells within ``influence`` of its sweep (beyond, the field is
    capped at ``influence``): the cost is the cells the obstacles cover, not cells × obstacles."""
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
        d = _sweep_distance(gx[None, c0:c1], gy[r0:r1, None], o[j], sweep) - radii[j]
        np.minimum(clear[r0:r1, c0:c1], d, out=clear[r0:r1, c0:c1])
    return clear


def search_guide(start: np.ndarray, target: np.ndarray, o: np.ndarray, params: PlannerParams,
                 penalties: list[tuple[float, float]] | tuple[()] = ()) -> GuidePath | None:
    """The guide path from ``start`` (x, y) to ``target`` (x, y) [m] among the obstacle array ``o``
    (with the sweep, else as they are now), or None when there is no way. ``penalties``: (x, y) [m]
    of places the vehicle stalled, made costly within ``guide_stall_radius``. Cost bounded by
    ``guide_max_cells``: each obstacle evaluated over the cells near it, then one Dijkstra."""
    started = time.perf_counter()
    pr = params
    span = math.dist(start, target)
    pad = max(pr.guide_padding, pr.guide_span * span)
    lo = np.minimum(start, target) - pad
    hi = np.maximum(start, target) + pad
    area = float(np.prod(hi - lo))
    cell = max(pr.guide_cell, math.sqrt(area / pr.guide_max_cells))
    nx = int(math.floor((hi[0] - lo[0]) / cell)) + 1
    ny = int(math.floor((hi[1] - lo[1]) / cell)) + 1
    while nx * ny > pr.guide_max_cells:  # floor rounding can add a row or a column
        cell *= 1.01
        nx = int(math.floor((hi[0] - lo[0]) / cell)) + 1
        ny = int(math.floor((hi[1] - lo[1]) / cell)) + 1
    gx = lo[0] + cell * np.arange(nx)
    gy = lo[1] + cell * np.arange(ny)
    radii = inflated_radii(o, pr.r_auv) if o.shape[0] else np.zeros(0)
    # Only obstacles whose sweep can reach the box matter (a huge scene costs no more per cell).
    if o.shape[0]:
        reach = radii + np.hypot(o[:, 2], o[:, 3]) * pr.guide_sweep
        keep = ((o[:, 0] + reach >= lo[0]) & (o[:, 0] - reach <= hi[0])
                & (o[:, 1] + reach >= lo[1]) & (o[:, 1] - reach <= hi[1]))
        o, radii = o[keep], radii[keep]
    for swept in (True, False):
        sweep = pr.guide_sweep if swept else 0.0
        if swept and (pr.guide_sweep == 0.0 or not np.any(np.hypot(o[:, 2], o[:, 3]) > 0.0)):
            continue  # nothing moves: the second pass is the same search
        clear = _clearance_field(gx, gy, o, radii, sweep, 3.0 * pr.guide_clearance_scale + cell)
        free = clear >= -0.5 * cell
        phi = pr.guide_clearance_weight * np.exp(-np.maximum(clear, 0.0) / pr.guide_clearance_scale)
        _add_stall_penalties(phi, gx, gy, cell, penalties, pr.guide_stall_penalty, pr.guide_stall_radius)
        found = _dijkstra(start, target, free, phi, lo, cell)
        if found is not None:
            field, path_cells = found
            points = np.column_stack([gx[path_cells[:, 1]], gy[path_cells[:, 0]]])
            cost = field[path_cells[:, 0], path_cells[:, 1]]
            points = np.vstack([points, target[None, :]])
            cost = np.append(cost, 0.0)
            arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(points, axis=0).T))])
            return GuidePath(points, arc, cost, field, (float(lo[0]), float(lo[1])), cell, swept,
                             nx * ny, time.perf_counter() - started)
    return None


def _add_stall_penalties(phi: np.ndarray, gx: np.ndarray, gy: np.ndarray, cell: float,
                         penalties: list[tuple[float, float]] | tuple[()], penalty: float,
                         radius: float) -> None:
    """Add ``penalty`` [1] to φ (ny, nx), in place, at the cells within ``radius`` [m] of each place
    (x, y) [m] in ``penalties``: each over the cells its disc can reach (a cell further off gains
    exactly 0 from the same sum over the whole grid)."""
    for px, py in penalties:
        if not (math.isfinite(px) and math.isfinite(py)):
            continue  # no cell is within any distance of it
        c0 = max(0, int(math.floor((px - radius - gx[0]) / cell)) - 1)
        c1 = min(gx.size, int(math.ceil((px + radius - gx[0]) / cell)) + 2)
        r0 = max(0, int(math.floor((py - radius - gy[0]) / cell)) - 1)
        r1 = min(gy.size, int(math.ceil((py + radius - gy[0]) / cell)) + 2)
        if c0 < c1 and r0 < r1:
            window = phi[r0:r1, c0:c1]
            window += penalty * (np.hypot(gx[None, c0:c1] - px, gy[r0:r1, None] - py) <= radius)


def require_search() -> None:
    """Raise ImportError unless the search's graph library (scipy) is installed: checked when a guide
    is built (a planner's configure), so a missing dependency refuses the start instead of failing the
    first search mid-mission. Only looked up here; :func:`warm_search` imports it."""
    if importlib.util.find_spec("scipy") is None:
        raise ImportError("the global guide (PlannerParams.guidance true) needs scipy, which is not "
                          "installed (pip install -r requirements/requirements.txt)")


_WARMING: threading.Thread | None = None


def warm_search(params: PlannerParams | None = None) -> threading.Thread:
    """Import scipy.sparse.csgraph and run one full-size search (:func:`warm_up_search`) in a
    background thread, once per process; the thread is returned. ``params``: the planner's (their
    ``guide_max_cells`` sizes the search; None: the defaults).

    The import costs ~0.25-0.45 s of CPU. With the guide on, the first solve always searches (its aim
    at the initial solve), so paid there it lengthened a Fig. 4 lock-step mission's first step from
    ~10 ms to ~330 ms (0.3 s of its 0.8 s of stepping). Paid at the planner's configure, it lengthened
    the start-up. Started when a guide is built, it overlaps the rest of the bring-up (the other nodes'
    configure, DDS discovery); the planner node starts it when constructed and waits for it in its
    configure (:func:`wait_search_ready`). A search that comes before it ends waits for it on the
    import lock. The search after the import takes the process's first-search work (numpy's and
    scipy's first calls, the allocator's growth to a search's size) off the first step: fig4's first
    search 5.0-5.9 ms with it, 11.9-16.3 ms without, 4.0-4.2 ms when repeated (docs/PERFORMANCE.md
    "Guide search")."""
    global _WARMING
    if _WARMING is None:
        size = params if params is not None else PlannerParams()

        def load() -> None:
            try:
                import scipy.sparse.csgraph  # type: ignore[import-untyped]  # noqa: F401

                warm_up_search(size)
            except Exception:  # noqa: BLE001 - a broken scipy fails the first search, with its own error
                pass

        _WARMING = threading.Thread(target=load, name="guide-search-import", daemon=True)
        _WARMING.start()
    return _WARMING


def warm_up_search(params: PlannerParams) -> GuidePath | None:
    """One search on a made-up picture as large as ``params`` allow (``guide_max_cells``): a moving
    circle across a straight line of 2·√(guide_max_cells)·guide_cell. Pure warm-up: the search keeps
    no state, so no later result depends on it."""
    length = 2.0 * math.sqrt(params.guide_max_cells) * params.guide_cell
    start, target = np.array([0.0, 0.0]), np.array([length, 0.0])
    circle = np.array([[0.5 * length, 0.0, 0.0, 0.1, 0.1 * length]])
    return search_guide(start, target, circle, params)


def wait_search_ready(timeout: float = 10.0) -> None:
    """Wait up to ``timeout`` [s] for :func:`warm_search`'s import, if one was started: a planner node
    starts it when it is constructed and waits for it in its configure, so the import is done before
    its first step and not in it."""
    if _WARMING is not None:
        _WARMING.join(timeout)


def _dijkstra(start: np.ndarray, target: np.ndarray, free: np.ndarray, phi: np.ndarray, lo: np.ndarray,
              cell: float) -> tuple[np.ndarray, np.ndarray] | None:
    """(cost-to-go field (ny, nx), path cells (K, 2) as (row, column) from start to target), or None.

    One scipy Dijkstra from the target cell over the graph of :func:`_graph`. Guaranteed: the same
    field and the same path, bit for bit, as scipy's undirected search over the graph given once per
    edge (the implementation before issue 16; the oracle of test/core/test_guide_search.py). The
    field depends on the weights only (each distance is a minimum of sums along paths); the path on
    scipy's order of relaxations only where two sums tie exactly (rare: none of the test's pictures
    has one whose path depends on the slot order), and that order is kept (``_SLOTS``)."""
    from scipy.sparse import csr_matrix  # lazily: see warm_search
    from scipy.sparse.csgraph import dijkstra

    ny, nx = free.shape
    s = _snap(start, free, lo, cell)
    g = _snap(target, free, lo, cell)
    if s is None or g is None:
        return None
    weights, neighbours, first = _graph(free, phi, cell)
    graph = csr_matrix((weights, neighbours, first), shape=(ny * nx, ny * nx))
    # The largest finite limit: a missing edge's ∞ weight exceeds it, so scipy never relaxes along it.
    dist, pred = dijkstra(graph, directed=True, indices=g[0] * nx + g[1], return_predecessors=True,
                          limit=_LIMIT)
    node = s[0] * nx + s[1]
    if not math.isfinite(dist[node]):
        return None
    path = [node]
    goal = g[0] * nx + g[1]
    while path[-1] != goal:
        path.append(int(pred[path[-1]]))
    cells = np.column_stack(np.divmod(np.array(path), nx))
    return np.asarray(dist).reshape(ny, nx), cells


# A cell's 8 edge slots (row, column steps) in the order scipy's undirected Dijkstra relaxed them when
# the graph held each edge once, from the cell with the lower index (before issue 16): the edges to the
# 4 later neighbours by increasing index, then the edges from the 4 earlier ones by increasing index.
# The same relaxations in the same order make the same heap, so the same distances and predecessors,
# ties included. Slot 7 - k is slot k's reverse.
_SLOTS = ((0, 1), (1, -1), (1, 0), (1, 1), (-1, -1), (-1, 0), (-1, 1), (0, -1))
_LIMIT = float(np.finfo(float).max)


def _graph(free: np.ndarray, phi: np.ndarray, cell: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The search graph in compressed-sparse-row form (weights [m], neighbour cells, each cell's first
    slot): 8 slots per cell in the order of ``_SLOTS``, both directions of each edge stored (so the
    search needs no transpose). An edge joins 8-neighbours a, b when both are free, weight =
    length·(1 + (φ_a + φ_b)/2); a slot without an edge (a blocked cell, the grid's border) has weight ∞
    (and, beyond the border, some cell of the grid as its neighbour), which the search's finite limit
    never takes. Fixed 8 slots: no pass to drop the missing edges or count them per cell."""
    ny, nx = free.shape
    cost = np.where(free, phi, np.inf)  # φ, ∞ at a blocked cell: then so is every edge it is an end of
    # Filled one slot at a time (8, ny, nx), then transposed to the cell-major order once: cheaper than
    # writing every slot with a stride of 8.
    slots = np.full((8, ny, nx), np.inf)
    for k, (di, dj) in enumerate(_SLOTS[:4]):
        a, b = _shifted(ny, nx, di, dj)
        length = cell * math.hypot(di, dj)
        # φ_a + φ_b seen from either end: addition commutes, so both directions carry the same weight.
        w = length * (1.0 + 0.5 * (cost[a] + cost[b]))
        slots[k][a] = w
        slots[7 - k][b] = w
    weights = np.ascontiguousarray(slots.reshape(8, ny * nx).T)
    step = np.array([di * nx + dj for di, dj in _SLOTS], dtype=np.int32)  # neighbour's index − cell's
    neighbours = np.ascontiguousarray((np.arange(ny * nx, dtype=np.int32) + step[:, None]).T)
    np.clip(neighbours, 0, ny * nx - 1, out=neighbours)  # scipy does not check the indices' range
    first = np.arange(0, 8 * ny * nx + 1, 8, dtype=np.int32)
    return weights.ravel(), neighbours.ravel(), first


def _shifted(ny: int, nx: int, di: int, dj: int) -> tuple[tuple[slice, slice], tuple[slice, slice]]:
    """Slices (a, b) of an (ny, nx) grid such that b[k] is a[k]'s neighbour (di, dj) rows, columns on."""
    a = (slice(max(0, -di), ny - max(0, di)), slice(max(0, -dj), nx - max(0, dj)))
    b = (slice(max(0, di), ny - max(0, -di)), slice(max(0, dj), nx - max(0, -dj)))
    return a, b


def _snap(xy: np.ndarray, free: np.ndarray, lo: np.ndarray, cell: float) -> tuple[int, int] | None:
    """The free cell (row, column) nearest to xy within _SNAP_CELLS cells, or None."""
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


class GlobalGuide:
    """The guide's state between planner steps: the current path, the progress made along it, stalls.

    ``observe(t, pose, o)`` every step (progress, stall, blocked, waypoint events); ``aim(t, pose, o,
    recompute)`` at every solve: the target pose the OCP pulls towards. Off (``guidance`` false): the aim
    is always the target and no event fires — the paper's method."""

    def __init__(self, params: PlannerParams) -> None:
        if params.guidance:
            require_search()
            warm_search(params)
        self.params = params
        self.target: np.ndarray | None = None
        self.reset(None)

    def reset(self, target: np.ndarray | None) -> None:
        """A new goal (x, y, ψ): forget the path, the stalls and the progress."""
        self.target = None if target is None else np.asarray(target, dtype=float).copy()
        self.path: GuidePath | None = None
        self.state = GUIDE_OFF if not self.params.guidance else GUIDE_DIRECT
        self.aim_point: np.ndarray | None = None
        self.aim_is_target = True
        self._k = 0                      # index of the path point nearest the vehicle (never decreases)
        # Least progress measure [m] per guide state since the last real progress: one per state, so
        # flipping between states (a gap judged passable from one cell and not from the next) is never
        # counted as progress; the guided one restarts with each new path (a new cost-to-go).
        self._best: dict[str, float] = {}
        self._best_t: float | None = None  # when it was seen [s]
        self.replans = 0                 # stall re-plans since the last real progress
        self.stalled = False             # re-plans exhausted without progress
        self.penalties: list[tuple[float, float]] = []
        self.searches = 0
        self.last_search_s = 0.0
        self._need_search = True

    # -- every step --------------------------------------------------------------------------------
    def progress_measure(self, pose: np.ndarray) -> float:
        """The distance left [m]: the guide's cost-to-go when guided, else straight to the target."""
        assert self.target is not None, "reset(target) first"
        if self.state == GUIDE_PATH and self.path is not None:
            return self.path.cost_at(pose[:2])
        return math.dist(pose[:2], self.target[:2])

    def observe(self, t: float, pose: np.ndarray, o: np.ndarray) -> str | None:
        """Progress bookkeeping at t; the guide's event, if any (stalled, blocked, waypoint reached)."""
        pr = self.params
        if not pr.guidance or self.target is None:
            return None
        measure = self.progress_measure(pose)
        if self._best_t is None:
            self._best_t = t
        best = self._best.get(self.state)
        if best is None:
            self._best[self.state] = measure  # a new measure: the clock runs on
        elif measure < best - pr.guide_stall_progress:
            self._best[self.state], self._best_t = measure, t
            self.replans, self.stalled = 0, False
        elif t - self._best_t >= pr.guide_stall_time:
            self.replans += 1
            self.stalled = self.replans > pr.guide_stall_replans
            self.penalties = (self.penalties + [(float(pose[0]), float(pose[1]))])[-8:]
            self._best_t = t
            self._need_search = True
            return CAUSE_GUIDE_STALLED
        if self.state != GUIDE_PATH or self.path is None:
            return None
        ahead = self._ahead(pose)
        pts = self.path.points[ahead]
        if math.dist(pose[:2], self.path.points[self._k]) > pr.guide_off_path:
            # The vehicle left the path (it took a shortcut to an aim, or an escape): the stored path's
            # visible points may now lie behind an obstacle it passed on the other side. Search again
            # from where it is at the next solve (no solve of its own).
            self._need_search = True
        if o.shape[0] and pts.shape[0]:
            d = np.hypot(pts[:, 0:1] - o[None, :, 0], pts[:, 1:2] - o[None, :, 1])
            if np.any(d < inflated_radii(o, pr.r_auv)[None, :] - 0.5 * self.path.cell):
                self._need_search = True
                return CAUSE_GUIDE_BLOCKED
        if (not self.aim_is_target and self.aim_point is not None
                and math.dist(pose[:2], self.aim_point[:2]) <= pr.guide_waypoint_radius):
            return CAUSE_GUIDE_WAYPOINT
        return None

    def _ahead(self, pose: np.ndarray) -> np.ndarray:
        """Indices of the path from the point nearest the vehicle to 2·lookahead beyond it."""
        assert self.path is not None, "called when guided"
        p = self.path
        window = np.arange(self._k, p.points.shape[0])
        d = np.hypot(p.points[window, 0] - pose[0], p.points[window, 1] - pose[1])
        self._k = int(window[int(np.argmin(d))])
        reach = p.arc[self._k] + 2.0 * self.params.guide_lookahead
        return np.arange(self._k, int(np.searchsorted(p.arc, reach, side="right")))

    # -- every solve -------------------------------------------------------------------------------
    def aim(self, t: float, pose: np.ndarray, o: np.ndarray, recompute: bool) -> np.ndarray:
        """The pose (x, y, ψ) the OCP pulls towards at this solve. ``recompute``: the picture changed
        (a trigger cause that is one): search again if guided. The target when guidance is off, when
        it is in sight, or when there is no way (the state says which)."""
        assert self.target is not None, "reset(target) first"
        pr = self.params
        target = self.target
        if not pr.guidance:
            return target
        radii = inflated_radii(o, pr.r_auv)
        if segment_clear(pose[:2], target[None, :2], o, radii)[0]:
            self._set_direct()
            if self.replans > 0:
                # Stalled with the target in sight: not the route but the OCP's own minimum — typically
                # short of the target, where turning to reach it costs more heading error than the
                # remaining distance. The heading is not part of "reached": aim with the bearing to it.
                bearing = math.atan2(target[1] - pose[1], target[0] - pose[0])
                self.aim_point = np.array([target[0], target[1], bearing])
                return self.aim_point
            return target
        if self.path is None or recompute or self._need_search:
            path = search_guide(pose[:2], target[:2], o, pr, self.penalties)
            self.searches += 1
            self._need_search = False
            self.last_search_s = path.seconds if path is not None else 0.0
            self.path, self._k = path, 0
            if path is None:
                self.state = GUIDE_NO_WAY
                self.aim_point, self.aim_is_target = target, True
                return target
            self._best.pop(GUIDE_PATH, None)  # a new path: its cost-to-go counts from here
            self.state = GUIDE_PATH
        assert self.path is not None, "searched above"
        p = self.path
        ahead = self._ahead(pose)
        within = ahead[p.arc[ahead] <= p.arc[self._k] + pr.guide_lookahead]
        candidates = within[1:] if within.size > 1 else ahead[1:2] if ahead.size > 1 else within
        if candidates.size == 0:
            self._set_direct()
            return target
        # An intermediate aim must be in sight with a margin: a straight line grazing an inflated circle
        # makes the OCP's plan graze it too, with no room left if that obstacle starts to move.
        # Where that aim would be less than half as far along as the farthest point in sight at all (a
        # dense field, a narrow gap: the margin would hide every way through), the latter.
        seen = segment_clear(pose[:2], p.points[candidates], o, radii)
        k = int(candidates[np.flatnonzero(seen)[-1]]) if seen.any() else int(candidates[0])
        wide = segment_clear(pose[:2], p.points[candidates], o, radii + pr.guide_sight_margin)
        if wide.any():
            k_wide = int(candidates[np.flatnonzero(wide)[-1]])
            if p.arc[k_wide] - p.arc[self._k] >= 0.5 * (p.arc[k] - p.arc[self._k]):
                k = k_wide
        if k == p.points.shape[0] - 1:
            self.aim_point, self.aim_is_target = target, True
            return target
        nxt = p.points[min(k + 1, p.points.shape[0] - 1)]
        heading = math.atan2(nxt[1] - p.points[k - 1][1], nxt[0] - p.points[k - 1][0])
        self.aim_point = np.array([p.points[k][0], p.points[k][1], heading])
        self.aim_is_target = False
        return self.aim_point

    def _set_direct(self) -> None:
        self.state = GUIDE_DIRECT
        self.aim_point, self.aim_is_target = self.target, True


__all__ = [
    "GUIDE_DIRECT",
    "GUIDE_NO_WAY",
    "GUIDE_OFF",
    "GUIDE_PATH",
    "GlobalGuide",
    "GuidePath",
    "inflated_radii",
    "search_guide",
    "segment_clear",
]
