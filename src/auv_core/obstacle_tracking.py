"""Obstacles from a sonar scan: segments → circles → tracks with a constant-velocity Kalman filter
(docs/SENSING.md).

One :meth:`ObstacleTracker.update` per scan, with the vehicle's pose (x, y, ψ) (ENU) at the scan's
time: the finite returns become world points q_b = p + ρ_b (cos(ψ + θ_b), sin(ψ + θ_b)); neighbouring
beams whose points lie within ``segment_gap`` form a segment (a dropped beam, NaN, does not cut one);
each segment of ≥ ``min_points`` points is fitted with a circle (centre c, radius r) by Gauss–Newton
on the geometric residuals ‖q_i − c‖ − r with a weak prior r ~ N(r₀, σ_r0²) (a sonar sees only the
near side of an obstacle: the prior keeps a short arc well posed), the fit's covariance
(JᵀWJ)⁻¹ the centre's measurement covariance R. Each track is a constant-velocity Kalman filter on
(x, y, ẋ, ẏ) with white-acceleration process noise σ_a; detections are associated to the predicted
tracks by Mahalanobis distance d² = νᵀ S⁻¹ ν (gated at ``gate_chi2``), greedily by increasing d². A
detection no track takes starts a tentative track, confirmed after ``birth_hits`` hits (at once when
its near side is within ``near_birth_range`` of the sensor; it then gets the next id; ids are never
reused) and dropped after 2 misses; a confirmed track is deleted after
``death_misses`` scans in which it should have been seen (in the field of view, within range, not
occluded by a nearer return) and was not, or when its position σ exceeds ``max_position_sigma``. A
detection whose centre lies inside a track's circle starts no track, and of two confirmed tracks whose
centres are within half the smaller radius the younger is dropped (one obstacle, one id).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .geometry import wrap_angle
from .obstacles import ObstacleState
from .sonar import Scan
from .validation import require_int_at_least, require_positive


@dataclass(frozen=True)
class ObstacleTrackingParams:
    """Tracker settings. ``segment_gap`` [m] most distance between neighbouring returns of one
    obstacle; ``min_points`` returns a segment needs; ``point_sigma`` [m] σ of one return across the
    fit (range noise and beam width); ``radius_prior`` r₀ [m] and ``radius_prior_sigma`` σ_r0 [m];
    ``accel_sigma`` σ_a [m/s²] the white-acceleration process noise; ``initial_velocity_sigma``
    [m/s] of a new track; ``gate_chi2`` [1] the association gate on d² (9.21: 99 % for 2 dof);
    ``birth_hits`` k, ``death_misses`` m; ``max_position_sigma`` [m]; ``max_radius`` [m] a fitted
    circle larger than this is split into smaller ones (a wall, overlapping obstacles);
    ``max_tracks`` at most at once; ``detection_sigma_floor`` [m] the least σ of a fitted centre (a
    partly occluded arc fits a centre worse than its residuals say); ``near_birth_range`` [m]: a new
    detection whose near side is within this of the sensor is confirmed at its first hit (an obstacle
    that appears this close cannot wait k scans: at 0.8 m/s the vehicle closes 0.32 m in two more)."""

    segment_gap: float = 0.2
    min_points: int = 2
    point_sigma: float = 0.03
    radius_prior: float = 0.25
    radius_prior_sigma: float = 0.15
    accel_sigma: float = 0.05
    initial_velocity_sigma: float = 0.3
    gate_chi2: float = 9.21
    birth_hits: int = 3
    death_misses: int = 10
    max_position_sigma: float = 1.0
    max_radius: float = 1.0
    max_tracks: int = 64
    detection_sigma_floor: float = 0.04
    near_birth_range: float = 1.0

    def __post_init__(self) -> None:
        for name in ("segment_gap", "point_sigma", "radius_prior", "radius_prior_sigma", "accel_sigma",
                     "initial_velocity_sigma", "gate_chi2", "max_position_sigma", "max_radius",
                     "detection_sigma_floor", "near_birth_range"):
            require_positive(f"ObstacleTrackingParams.{name}", getattr(self, name), maximum=1e3)
        for name, low, high in (("min_points", 1, 1000), ("birth_hits", 1, 100), ("death_misses", 1, 1000),
                                ("max_tracks", 1, 1024)):
            object.__setattr__(self, name, require_int_at_least(
                f"ObstacleTrackingParams.{name}", getattr(self, name), low, high))


@dataclass(frozen=True)
class Detection:
    """One fitted circle: ``center`` (x, y) [m] ENU, ``radius`` [m], ``cov`` the 2×2 covariance of the
    centre [m²], ``radius_var`` [m²]."""

    center: np.ndarray
    radius: float
    cov: np.ndarray
    radius_var: float


@dataclass
class Track:
    """A tracked obstacle: state (x, y, ẋ, ẏ) [m, m/s] ENU with covariance ``P``; ``radius`` [m] the
    inverse-variance mean of its fits; ``id`` 0 while tentative."""

    x: np.ndarray
    P: np.ndarray
    radius: float
    radius_var: float
    t: float
    id: int = 0
    hits: int = 1
    misses: int = 0
    born: float = 0.0
    history: list[float] = field(default_factory=list)

    @property
    def position_sigma(self) -> float:
        """√λ_max of the position covariance [m]."""
        return math.sqrt(max(float(np.linalg.eigvalsh(self.P[:2, :2])[-1]), 0.0))

    @property
    def velocity_sigma(self) -> float:
        """√λ_max of the velocity covariance [m/s]."""
        return math.sqrt(max(float(np.linalg.eigvalsh(self.P[2:, 2:])[-1]), 0.0))

    def state(self) -> ObstacleState:
        return ObstacleState(self.id, (float(self.x[0]), float(self.x[1])), self.radius,
                             (float(self.x[2]), float(self.x[3])), position_sigma=self.position_sigma,
                             velocity_sigma=self.velocity_sigma)


def scan_points(scan: Scan, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World points (K, 2) [m] of the finite returns and their beam indices (K,), from the vehicle's
    ``pose`` (x, y, ψ) at the scan's time."""
    ranges = np.asarray(scan.ranges, dtype=float)
    idx = np.flatnonzero(np.isfinite(ranges) & (ranges >= scan.range_min) & (ranges <= scan.range_max))
    phi = float(pose[2]) + scan.angle_min + scan.angle_increment * idx
    pts = np.column_stack([pose[0] + ranges[idx] * np.cos(phi), pose[1] + ranges[idx] * np.sin(phi)])
    return pts, idx


def segment(points: np.ndarray, beams: np.ndarray, scan: Scan, gap: float) -> list[np.ndarray]:
    """Index arrays into ``points``, one per run of neighbouring returns (beams adjacent but for dropped
    ones, points within ``gap`` [m]); a full-circle scan's last run joins its first when they meet."""
    if len(points) == 0:
        return []
    ranges = np.asarray(scan.ranges, dtype=float)
    runs: list[list[int]] = [[0]]
    for i in range(1, len(points)):
        between = ranges[beams[i - 1] + 1:beams[i]]
        adjacent = bool(np.all(np.isnan(between)))  # only dropped beams between them
        if adjacent and float(np.hypot(*(points[i] - points[i - 1]))) <= gap:
            runs[-1].append(i)
        else:
            runs.append([i])
    n = len(ranges)
    full = abs(scan.angle_increment * n - 2.0 * math.pi) < 1e-6
    if full and len(runs) > 1:
        wrap = np.concatenate([ranges[beams[-1] + 1:], ranges[:beams[0]]])
        if bool(np.all(np.isnan(wrap))) and float(np.hypot(*(points[-1] - points[0]))) <= gap:
            runs[0] = runs.pop() + runs[0]
    return [np.array(r) for r in runs]


def fit_circle(points: np.ndarray, sensor: np.ndarray, params: ObstacleTrackingParams) -> Detection | None:
    """The circle through ``points`` (K, 2) [m] seen from ``sensor`` (x, y) [m]: Gauss–Newton on
    Σ (‖q_i − c‖ − r)²/σ_q² + (r − r₀)²/σ_r0², started at r₀ behind the points' centroid. None when the
    fit fails or gives a circle that holds the sensor or exceeds ``max_radius``."""
    r0, sr0, sq = params.radius_prior, params.radius_prior_sigma, params.point_sigma
    centroid = points.mean(axis=0)
    away = centroid - sensor
    norm = float(np.hypot(*away))
    if norm < 1e-9:
        return None
    c = centroid + away / norm * r0
    r = r0
    w = np.concatenate([np.full(len(points), 1.0 / sq**2), [1.0 / sr0**2]])
    jac = np.zeros((len(points) + 1, 3))
    for _ in range(10):
        d = points - c
        dist = np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-9)
        res = np.concatenate([dist - r, [r - r0]])
        jac[:-1, 0] = -d[:, 0] / dist
        jac[:-1, 1] = -d[:, 1] / dist
        jac[:-1, 2] = -1.0
        jac[-1] = (0.0, 0.0, 1.0)
        jtw = jac.T * w
        h = jtw @ jac
        try:
            step = np.linalg.solve(h, -jtw @ res)
        except np.linalg.LinAlgError:
            return None
        c, r = c + step[:2], max(r + float(step[2]), 1e-3)
        if float(np.max(np.abs(step))) < 1e-6:
            break
    try:
        cov = np.linalg.inv(h)
    except np.linalg.LinAlgError:
        return None
    if not (np.all(np.isfinite(cov)) and np.all(np.isfinite(c))) or r > params.max_radius:
        return None
    if float(np.hypot(*(sensor - c))) <= r:
        return None
    # The residual spread: a fit worse than the points' σ widens its covariance (never narrows it).
    scale = max(1.0, float(np.sum(res[:-1] ** 2) / sq**2) / max(len(points) - 2, 1))
    cov = cov * scale + np.diag([params.detection_sigma_floor**2] * 2 + [1e-6])
    return Detection(c.copy(), float(r), cov[:2, :2].copy(), float(cov[2, 2]))


def detect(scan: Scan, pose: np.ndarray, params: ObstacleTrackingParams) -> list[Detection]:
    """The circles in one scan, from the vehicle's ``pose`` (x, y, ψ) ENU at the scan's time."""
    pts, beams = scan_points(scan, pose)
    sensor = np.asarray(pose[:2], dtype=float)
    found: list[Detection] = []
    for run in segment(pts, beams, scan, params.segment_gap):
        _fit_or_split(pts[run], sensor, params, found)
    return found


def _fit_or_split(points: np.ndarray, sensor: np.ndarray, params: ObstacleTrackingParams,
                  found: list[Detection]) -> None:
    """Fit one circle to a segment; if it fits badly (RMS residual > 2 σ_q), not at all, or larger than
    ``max_radius`` (overlapping obstacles seen as one run, a wall), split the run in halves and fit each:
    a wall becomes a chain of overlapping circles through its returns."""
    if len(points) < params.min_points:
        return
    det = fit_circle(points, sensor, params)
    if det is not None:
        rms = float(np.sqrt(np.mean((np.hypot(*(points - det.center).T) - det.radius) ** 2)))
        if rms <= 2.0 * params.point_sigma or len(points) < 2 * max(params.min_points, 2):
            found.append(det)
            return
    if len(points) < 2 * max(params.min_points, 2):
        return
    half = len(points) // 2
    _fit_or_split(points[:half], sensor, params, found)
    _fit_or_split(points[half:], sensor, params, found)


class ObstacleTracker:
    """Tracks of the obstacles a sonar sees (seeded by nothing: deterministic for the same scans)."""

    def __init__(self, params: ObstacleTrackingParams | None = None) -> None:
        self.params = params or ObstacleTrackingParams()
        if not isinstance(self.params, ObstacleTrackingParams):
            raise ValueError(f"ObstacleTracker needs ObstacleTrackingParams, got "
                             f"{type(self.params).__name__}")
        self.tracks: list[Track] = []
        self._next_id = 1
        self.t: float | None = None
        self.scans = 0

    def reset(self) -> None:
        self.tracks, self._next_id, self.t, self.scans = [], 1, None, 0

    def _predict(self, track: Track, t: float) -> None:
        dt = t - track.t
        if dt <= 0.0:
            return
        f = np.eye(4)
        f[0, 2] = f[1, 3] = dt
        qa = self.params.accel_sigma**2
        q1 = np.array([[dt**4 / 4, dt**3 / 2], [dt**3 / 2, dt**2]]) * qa
        q = np.zeros((4, 4))
        q[np.ix_([0, 2], [0, 2])] = q1
        q[np.ix_([1, 3], [1, 3])] = q1
        track.x = f @ track.x
        track.P = f @ track.P @ f.T + q
        track.t = t

    def update(self, scan: Scan, pose: np.ndarray) -> list[ObstacleState]:
        """Take one scan with the vehicle's ``pose`` (x, y, ψ) ENU at ``scan.t``; return the confirmed
        tracks (:meth:`estimates`). A scan older than the last one is ignored."""
        t = float(scan.t)
        pose = np.asarray(pose, dtype=float).reshape(3)
        if not np.all(np.isfinite(pose)):
            raise ValueError(f"ObstacleTracker.update: pose must be finite, got {pose.tolist()}")
        if self.t is not None and t < self.t:
            return self.estimates()
        self.t = t
        self.scans += 1
        p = self.params
        detections = detect(scan, pose, p)
        for tr in self.tracks:
            self._predict(tr, t)
        # Gated Mahalanobis distances, assigned greedily from the smallest.
        pairs = []
        for i, tr in enumerate(self.tracks):
            for j, det in enumerate(detections):
                nu = det.center - tr.x[:2]
                s = tr.P[:2, :2] + det.cov
                d2 = float(nu @ np.linalg.solve(s, nu))
                if d2 <= p.gate_chi2:
                    pairs.append((d2, -tr.hits, i, j))
        pairs.sort()
        taken_t: set[int] = set()
        taken_d: set[int] = set()
        for _, _, i, j in pairs:
            if i in taken_t or j in taken_d:
                continue
            taken_t.add(i)
            taken_d.add(j)
            self._correct(self.tracks[i], detections[j])
        survivors = []
        for i, tr in enumerate(self.tracks):
            if i not in taken_t:
                if tr.id == 0:
                    tr.misses += 1
                    if tr.misses >= 2:
                        continue
                elif self._should_see(tr, scan, pose):
                    tr.misses += 1
            if tr.id == 0 and tr.hits >= p.birth_hits:
                tr.id = self._next_id
                self._next_id += 1
            if tr.id != 0 and (tr.misses >= p.death_misses or tr.position_sigma > p.max_position_sigma):
                continue
            survivors.append(tr)
        self.tracks = survivors
        # Two confirmed tracks on one obstacle (centres within half the smaller radius): the older id stays.
        for tr in sorted((x for x in self.tracks if x.id), key=lambda x: x.id):
            if any(o.id and o.id < tr.id and math.dist(o.x[:2], tr.x[:2]) < 0.5 * min(o.radius, tr.radius)
                   for o in self.tracks):
                tr.id = -1
        self.tracks = [tr for tr in self.tracks if tr.id != -1]
        for j, det in enumerate(detections):
            # A second detection of a tracked obstacle (a split arc) starts no track.
            inside = any(math.dist(det.center, tr.x[:2]) < tr.radius for tr in self.tracks)
            if j not in taken_d and not inside and len(self.tracks) < p.max_tracks:
                x = np.array([det.center[0], det.center[1], 0.0, 0.0])
                cov = np.zeros((4, 4))
                cov[:2, :2] = det.cov
                cov[2, 2] = cov[3, 3] = p.initial_velocity_sigma**2
                self.tracks.append(Track(x, cov, det.radius, det.radius_var, t, born=t))
                near = float(np.hypot(*(det.center - pose[:2]))) - det.radius <= p.near_birth_range
                if p.birth_hits <= 1 or near:
                    self.tracks[-1].id = self._next_id
                    self._next_id += 1
        return self.estimates()

    def _correct(self, tr: Track, det: Detection) -> None:
        h = np.zeros((2, 4))
        h[0, 0] = h[1, 1] = 1.0
        s = tr.P[:2, :2] + det.cov
        k = tr.P[:, :2] @ np.linalg.inv(s)
        tr.x = tr.x + k @ (det.center - tr.x[:2])
        ikh = np.eye(4) - k @ h
        tr.P = ikh @ tr.P @ ikh.T + k @ det.cov @ k.T  # Joseph form: stays symmetric positive
        tr.P = 0.5 * (tr.P + tr.P.T)
        wsum = 1.0 / tr.radius_var + 1.0 / det.radius_var
        tr.radius = (tr.radius / tr.radius_var + det.radius / det.radius_var) / wsum
        tr.radius_var = max(1.0 / wsum, 1e-4)
        tr.hits += 1
        tr.misses = 0

    def _should_see(self, tr: Track, scan: Scan, pose: np.ndarray) -> bool:
        """The track lies in the field of view and range, and no nearer return hides it."""
        dx, dy = tr.x[0] - pose[0], tr.x[1] - pose[1]
        dist = math.hypot(dx, dy)
        near = dist - tr.radius
        if near > scan.range_max or near < scan.range_min:
            return False
        n = len(scan.ranges)
        bearing = wrap_angle(math.atan2(dy, dx) - float(pose[2]))
        half = math.asin(min(1.0, tr.radius / max(dist, 1e-9)))
        lo = int(math.ceil((bearing - half - scan.angle_min) / scan.angle_increment))
        hi = int(math.floor((bearing + half - scan.angle_min) / scan.angle_increment))
        full = abs(scan.angle_increment * n - 2.0 * math.pi) < 1e-6
        beams = [b % n for b in range(lo, hi + 1)] if full else [b for b in range(lo, hi + 1) if 0 <= b < n]
        if not beams:
            return False
        seen = np.asarray(scan.ranges, dtype=float)[beams]
        valid = seen[~np.isnan(seen)]
        if valid.size == 0:
            return False
        # Occluded: every valid beam towards it returns from well in front of its near side.
        return not bool(np.all(valid < near - 2.0 * self.params.segment_gap))

    def estimates(self, t: float | None = None) -> list[ObstacleState]:
        """The confirmed tracks as obstacles (track id, centre, fitted radius, velocity, σ), by id;
        predicted at constant velocity to ``t`` [s] (covariance too) when given and later than the
        last scan (the tracks themselves are not changed)."""
        out = []
        for tr in self.tracks:
            if tr.id == 0:
                continue
            if t is not None and t > tr.t:
                ahead = Track(tr.x.copy(), tr.P.copy(), tr.radius, tr.radius_var, tr.t, tr.id)
                self._predict(ahead, float(t))
                out.append(ahead.state())
            else:
                out.append(tr.state())
        return sorted(out, key=lambda o: o.id)


__all__ = ["Detection", "ObstacleTracker", "ObstacleTrackingParams", "Track", "detect", "fit_circle",
           "scan_points", "segment"]
