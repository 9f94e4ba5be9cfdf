"""Harder random scenes for the soak (issue 13) and an independent check that a way exists.

``hard_scene(kind, seed)`` draws one scene of a kind (:data:`KINDS`), start on the west, target on the
east, ENU [m, m, rad], duration ``HARD_DURATION`` s:

- ``crossing``: 3–6 obstacles crossing the start–target line at 0.1–0.3 m/s, timed to cross it near
  where the vehicle will be;
- ``dense``: 15–30 obstacles (r 0.1–0.3 m), a third of them drifting at ≤ 0.1 m/s;
- ``fast``: 3–6 obstacles at 0.4–0.8 m/s across the line;
- ``start_near``: an obstacle 0.08–0.2 m (hull to surface) from the start, ahead or beside, plus a few;
- ``narrow``: the target inside a ring of overlapping circles with one gap, its width (surface to
  surface) drawn around the planner's diameter 2·r_auv: from 0.8· to 1.5· of it — some scenes have no
  way in, and the check says so;
- ``wall``: a wall of overlapping circles across the line, one end leaving a way round;
- ``trap``: a U-shaped pocket of overlapping circles between start and target, open towards the start.

``way_exists(scene, r_auv)`` is the independent check: a visibility-graph search (no grid, no code shared
with the planner's guide) on the final obstacle picture (``scene.obstacles_at`` at the scene's end) for
a disc of radius r_auv: nodes are start, target and the vertices of a 16-gon circumscribed about each
inflated circle r_j + r_auv (vertices inside another inflated circle dropped), edges the segments that
keep ≥ r_j + r_auv from every centre, Dijkstra over them. The polygon lies outside its circle, so a way it
finds is a way for the disc. Each gap of ≤ 2 m between two inflated circles adds its middle and two
points on the line through it perpendicular to the centres' line, so a narrow gap is found. An
obstacle whose inflated circle holds the start only has to be left (the start's own edges ignore it).
"""

from __future__ import annotations

import heapq
import math

import numpy as np

from .scene import ObstacleSpec, Scene, obstacles_at

#: The kinds of :func:`hard_scene`.
KINDS = ("crossing", "dense", "fast", "start_near", "narrow", "wall", "trap")
HARD_DURATION = 60.0  # [s]: a detour round a wall or out of a pocket takes longer than the direct way
_HALF = 3.0           # start and target at x = ∓_HALF [m]
_POLYGON = 16
_GAP_RANGE = 2.0      # [m] gaps between inflated circles up to this wide get their own nodes


def hard_scene(kind: str, seed: int, r_auv: float = 0.17) -> Scene:
    """One scene of ``kind`` from ``seed`` (reproducible). ``r_auv`` [m]: the radius the planner plans
    with (vehicle + tracking margin), which sizes the ``narrow`` gap."""
    if kind not in KINDS:
        raise ValueError(f"hard scene kind must be one of {KINDS}, got {kind!r}")
    rng = np.random.default_rng([KINDS.index(kind), seed])
    y0 = float(rng.uniform(-0.5, 0.5))
    y1 = float(rng.uniform(-0.5, 0.5))
    start = (-_HALF, y0, 0.0)
    target = (_HALF, y1, 0.0)
    obs: list[ObstacleSpec] = []

    def add(center: tuple[float, float], radius: float, velocity: tuple[float, float] = (0.0, 0.0),
            moves_at: float = 0.0) -> None:
        obs.append(ObstacleSpec(len(obs) + 1, (float(center[0]), float(center[1])), float(radius),
                                (float(velocity[0]), float(velocity[1])), float(moves_at)))

    if kind in ("crossing", "fast"):
        lo, hi = (0.1, 0.3) if kind == "crossing" else (0.4, 0.8)
        for _ in range(int(rng.integers(3, 7))):
            x = float(rng.uniform(-2.0, 2.0))
            speed = float(rng.uniform(lo, hi))
            side = 1.0 if rng.random() < 0.5 else -1.0
            # Crossing the line about when a vehicle at ~0.6 m/s arrives there, give or take 2 s.
            t_cross = max(0.5, (x + _HALF) / 0.6 + float(rng.uniform(-2.0, 2.0)))
            yl = y0 + (y1 - y0) * (x + _HALF) / (2 * _HALF)
            add((x, yl - side * speed * t_cross), float(rng.uniform(0.15, 0.35)), (0.0, side * speed))
    elif kind == "dense":
        count = int(rng.integers(15, 31))
        attempts = 0
        while len(obs) < count and attempts < 2000:
            attempts += 1
            r = float(rng.uniform(0.1, 0.3))
            c = (float(rng.uniform(-2.4, 2.4)), float(rng.uniform(-2.5, 2.5)))
            if any(math.dist(c, p[:2]) < r + r_auv + 0.4 for p in (start, target)):
                continue
            if any(math.dist(c, o.center) < r + o.radius + 0.05 for o in obs):
                continue
            v = (0.0, 0.0)
            if rng.random() < 1 / 3:
                a = float(rng.uniform(-math.pi, math.pi))
                s = float(rng.uniform(0.0, 0.1))
                v = (s * math.cos(a), s * math.sin(a))
            add(c, r, v)
    elif kind == "start_near":
        gap = float(rng.uniform(0.08, 0.2))  # hull (0.1 m) to surface [m]
        r = float(rng.uniform(0.2, 0.5))
        bearing = float(rng.uniform(-math.pi / 2, math.pi / 2))
        d = 0.1 + gap + r
        add((start[0] + d * math.cos(bearing), start[1] + d * math.sin(bearing)), r)
        for _ in range(int(rng.integers(1, 4))):
            c = (float(rng.uniform(-1.5, 2.0)), float(rng.uniform(-2.0, 2.0)))
            rr = float(rng.uniform(0.15, 0.4))
            if math.dist(c, target[:2]) > rr + r_auv + 0.4 and math.dist(c, start[:2]) > rr + r_auv + 0.4:
                add(c, rr)
    elif kind == "narrow":
        ring, rc = 1.1, 0.2
        gap = 2.0 * r_auv * float(rng.uniform(0.8, 1.5))  # surface to surface [m]
        # The gap faces the start, give or take 60°; the ring's circles overlap elsewhere.
        facing = math.pi + float(rng.uniform(-math.pi / 3, math.pi / 3))
        half_gap = math.asin(min(1.0, (gap / 2 + rc) / ring))  # angle from the gap's axis to its edges
        step = 2 * math.asin(0.8 * rc / ring)                 # neighbours 1.6·rc apart: they overlap
        n = int(math.ceil((2 * math.pi - 2 * half_gap) / step))
        for k in range(n + 1):
            a = facing + half_gap + k * (2 * math.pi - 2 * half_gap) / n
            add((target[0] + ring * math.cos(a), target[1] + ring * math.sin(a)), rc)
    elif kind == "wall":
        rc = 0.25
        x = float(rng.uniform(-0.8, 0.8))
        up = rng.random() < 0.5
        near_end = float(rng.uniform(0.8, 2.0))   # the open end, this far off the line [m]
        far_end = float(rng.uniform(3.0, 5.0))    # the closed one
        lo_y, hi_y = (-near_end, far_end) if up else (-far_end, near_end)
        for yk in np.arange(lo_y, hi_y + 1e-9, 1.6 * rc):
            add((x, float(yk) + 0.5 * (y0 + y1)), rc)
    else:  # trap: a U open towards the start (west), its bottom on the line
        rc = 0.2
        xb = float(rng.uniform(-0.5, 1.0))   # the bottom of the U
        half = float(rng.uniform(0.8, 1.3))  # its half width
        depth = float(rng.uniform(1.2, 2.0))
        ym = 0.5 * (y0 + y1)
        for yk in np.arange(-half, half + 1e-9, 1.6 * rc):
            add((xb, ym + float(yk)), rc)
        for xk in np.arange(xb - 1.6 * rc, xb - depth - 1e-9, -1.6 * rc):
            add((float(xk), ym - half), rc)
            add((float(xk), ym + half), rc)
    return Scene(f"hard-{kind}-{seed}", start, target, tuple(obs), HARD_DURATION, None,
                 source=f"hard_scene({kind!r}, seed={seed})")


def way_exists(scene: Scene, r_auv: float, t: float | None = None) -> bool:
    """Whether a disc of radius ``r_auv`` [m] can go from the scene's start to its target among the
    obstacles as they are at ``t`` [s] (default: the scene's end), by the visibility-graph search of
    the module docstring. Independent of the planner's guide (guidance.py)."""
    when = scene.duration if t is None else t
    o = obstacles_at(scene, when)
    start = np.array(scene.start[:2], dtype=float)
    goal = np.array(scene.target[:2], dtype=float)
    if not o:
        return True
    centres = np.array([ob.center for ob in o], dtype=float)
    reach = np.array([ob.radius for ob in o], dtype=float) + r_auv
    if np.any(np.hypot(*(centres - goal).T) < reach):
        return False  # the target itself is covered
    angles = 2 * math.pi * np.arange(_POLYGON) / _POLYGON
    outer = reach / math.cos(math.pi / _POLYGON) * (1.0 + 1e-9)
    vertices = (centres[:, None, :] + outer[:, None, None]
                * np.stack([np.cos(angles), np.sin(angles)], axis=-1)[None]).reshape(-1, 2)
    vertices = np.vstack([vertices, _gap_points(centres, reach)])
    inside = np.any(np.hypot(vertices[:, None, 0] - centres[None, :, 0],
                             vertices[:, None, 1] - centres[None, :, 1]) < reach[None, :], axis=1)
    nodes = np.vstack([start, goal, vertices[~inside]])
    start_dist = np.hypot(*(centres - start).T)
    holds_start = start_dist < reach
    n = nodes.shape[0]
    adjacent: list[list[tuple[int, float]]] = [[] for _ in range(n)]
    for a in range(n):
        b = np.arange(a + 1, n)
        if b.size == 0:
            break
        limit = np.where(holds_start, start_dist, reach) if a == 0 else reach
        ok = _segments_avoid(nodes[a], nodes[b], centres, limit * (1.0 - 1e-9))
        for k in b[ok]:
            w = float(np.hypot(*(nodes[k] - nodes[a])))
            adjacent[a].append((int(k), w))
            adjacent[int(k)].append((a, w))
    best = [math.inf] * n
    best[0] = 0.0
    queue = [(0.0, 0)]
    while queue:
        d, a = heapq.heappop(queue)
        if a == 1:
            return True
        if d > best[a]:
            continue
        for k, w in adjacent[a]:
            if d + w < best[k]:
                best[k] = d + w
                heapq.heappush(queue, (d + w, k))
    return False


def _gap_points(centres: np.ndarray, reach: np.ndarray) -> np.ndarray:
    """For every pair of inflated circles with a free gap of at most _GAP_RANGE between them: the middle
    of the gap and two points on the line through it perpendicular to the centres' line, ±(the larger
    radius) away — a way through the gap runs along that line, which is farthest from both centres at
    the middle (the polygons' vertices alone would miss narrow gaps)."""
    i, j = np.triu_indices(centres.shape[0], 1)
    d = np.hypot(*(centres[j] - centres[i]).T)
    free = d - reach[i] - reach[j]
    pick = (free >= 0.0) & (free <= _GAP_RANGE)
    i, j, d = i[pick], j[pick], d[pick]
    if i.size == 0:
        return np.zeros((0, 2))
    unit = (centres[j] - centres[i]) / d[:, None]
    middle = centres[i] + unit * (reach[i] + 0.5 * (d - reach[i] - reach[j]))[:, None]
    normal = np.column_stack([-unit[:, 1], unit[:, 0]])
    off = np.maximum(reach[i], reach[j])[:, None] * normal
    return np.vstack([middle, middle + off, middle - off])


def _segments_avoid(a: np.ndarray, ends: np.ndarray, centres: np.ndarray, limit: np.ndarray) -> np.ndarray:
    """For each segment a → ends[k]: its closest approach to every centre is ≥ that centre's limit."""
    seg = ends - a                                   # (K, 2)
    rel = centres - a                                # (M, 2)
    length2 = np.maximum((seg * seg).sum(axis=1), 1e-18)
    u = np.clip(seg @ rel.T / length2[:, None], 0.0, 1.0)  # (K, M): where along each segment
    cx = a[0] + u * seg[:, 0:1]
    cy = a[1] + u * seg[:, 1:2]
    result: np.ndarray = np.all((cx - centres[None, :, 0]) ** 2 + (cy - centres[None, :, 1]) ** 2
                                >= limit[None, :] ** 2, axis=1)
    return result


__all__ = ["HARD_DURATION", "KINDS", "hard_scene", "way_exists"]
