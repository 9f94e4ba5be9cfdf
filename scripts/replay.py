"""An animated replay of a recorded bag: one self-contained HTML file (no network needed to open it).

    scripts/ros_env.sh .venv/bin/python scripts/replay.py BAG --html OUT.html [--goal X Y] [--title TEXT]

Works on any bag the suite records (mcap or sqlite3, split or not, topics namespaced or not): every
nav_msgs/Odometry topic is a vehicle; everything else is drawn where present and attached to the vehicle
whose namespace it is in: true obstacles (MarkerArray: CYLINDER circles + ARROW velocities), estimated
obstacles (a MarkerArray topic whose name contains "estimat"), plans (nav_msgs/Path: the plan in force at
each time), re-solves with their cause and the tracker's fallbacks (/diagnostics), sonar returns
(sensor_msgs/LaserScan, sensor assumed at the vehicle's origin, pointing forward), a water current
(Vector3Stamped/TwistStamped topic named *current*), goals (PoseStamped topic named *goal*); time plots of
the wrench, thruster commands (Float64MultiArray/Float32MultiArray), κ and hazard, solve times, clearance.

Time axis: header stamps (sim time in a lock-step bag, whose log times are wall times), relative to the
first odometry; messages without a header are placed by their log time mapped through the odometry.
Long bags are decimated so the page stays small (Fig. 4 mission: 45 kB; an hour at 5 Hz with 8 obstacles and
a re-solve every step: about 1 MB): see Limits.

A bag that cannot be read (missing, not a bag, empty, corrupt, no odometry) is refused with exit status 2
and a message; no page is written. ``write_replay(bag_dir, out_html)`` is the function for run_mission.
"""

from __future__ import annotations

import argparse
import datetime
import html
import json
import math
import os
import sys
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

ASSETS = Path(__file__).resolve().parent / "replay_assets"

ODOMETRY = "nav_msgs/msg/Odometry"
MARKERS = "visualization_msgs/msg/MarkerArray"
PATH = "nav_msgs/msg/Path"
WRENCH = "geometry_msgs/msg/WrenchStamped"
THRUST = ("std_msgs/msg/Float64MultiArray", "std_msgs/msg/Float32MultiArray")
SCAN = "sensor_msgs/msg/LaserScan"
DIAGNOSTICS = "diagnostic_msgs/msg/DiagnosticArray"
POSE = "geometry_msgs/msg/PoseStamped"
CURRENT = ("geometry_msgs/msg/Vector3Stamped", "geometry_msgs/msg/TwistStamped")
READ_TYPES = (ODOMETRY, MARKERS, PATH, WRENCH, *THRUST, SCAN, DIAGNOSTICS, POSE, *CURRENT)

# visualization_msgs/Marker constants (the message package is not needed for these).
ARROW, SPHERE, CYLINDER = 0, 2, 3
DELETE, DELETEALL = 2, 3


@dataclass(frozen=True)
class Limits:
    """Caps that keep the page small for long bags (each applied per vehicle or per topic)."""

    poses: int = 4000  # odometry samples (uniform stride; the marker is interpolated between them)
    series_points: int = 3000  # per time-plot series: min/max per bucket, so spikes and minima survive
    snapshots: int = 1200  # obstacle snapshots per MarkerArray topic (stride + every change of the id set)
    plans: int = 600  # plan geometries (stride); every re-solve stays marked on the plots and the map
    events: int = 1500  # re-solve / fallback markers (stride: a time-triggered run re-solves every step)
    scans: int = 400  # sonar scans (stride)
    scan_points: int = 120  # returns per scan (stride over the beams)
    thrusters: int = 8  # thruster channels plotted per topic


LIMITS = Limits()


class ReplayError(Exception):
    """A bag the replay cannot be made from (the command exits with status 2)."""


# --- reading ------------------------------------------------------------------------------------


def _ns_and_name(topic: str) -> tuple[str, str]:
    """'/falcon/odom' -> ('/falcon', 'odom'); '/odom' -> ('', 'odom')."""
    head, _, name = topic.rpartition("/")
    return head, name


def _owner(ns: str, vehicles: Sequence[str]) -> str | None:
    """The vehicle namespace that is the longest prefix of ``ns`` (vehicle namespaces: '' or '/a/b')."""
    best: str | None = None
    for v in vehicles:
        if (v == "" or ns == v or ns.startswith(v + "/")) and (best is None or len(v) > len(best)):
            best = v
    return best


def _stamp_s(stamp: Any) -> float:
    return float(stamp.sec) + float(stamp.nanosec) * 1e-9


def _yaw(q: Any) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


def _resolve_bag(path: Path) -> Path:
    if not path.exists():
        raise ReplayError(f"{path}: no such file or directory")
    if path.is_file():
        if (path.parent / "metadata.yaml").is_file():
            return path.parent  # a storage file or the metadata of a bag: the bag is its directory
        raise ReplayError(f"{path} is not a rosbag2 bag (expected a directory with metadata.yaml)")
    if not (path / "metadata.yaml").is_file():
        raise ReplayError(f"{path} is not a rosbag2 bag (no metadata.yaml)")
    return path


def _read(bag: Path) -> tuple[dict[str, Any], dict[str, list[tuple[int, Any]]]]:
    """(bag_summary, {topic: [(log_ns, msg)]}) for the topic types the replay draws."""
    from auv_msgs_py import bag_io

    try:
        summary = bag_io.bag_summary(bag)
    except Exception as err:  # a metadata.yaml that is not rosbag2's
        raise ReplayError(f"{bag}: cannot read metadata.yaml ({type(err).__name__}: {err})") from err
    if not summary["message_count"]:
        raise ReplayError(f"{bag}: the bag is empty (no messages)")
    wanted = [t for t, info in summary["topics"].items() if info["type"] in READ_TYPES and info["count"]]
    if not any(summary["topics"][t]["type"] == ODOMETRY for t in wanted):
        found = ", ".join(f"{t} ({i['type']})" for t, i in sorted(summary["topics"].items())) or "none"
        raise ReplayError(f"{bag}: no {ODOMETRY} messages, nothing to replay (topics: {found})")
    try:
        msgs = bag_io.read_bag(bag, topics=wanted)
    except Exception as err:  # truncated or corrupt storage files, unknown types
        raise ReplayError(f"{bag}: cannot read the bag ({type(err).__name__}: {err})") from err
    return summary, msgs


# --- the clock ----------------------------------------------------------------------------------


@dataclass
class Clock:
    """Times on the page: header stamps relative to t0; log times mapped through the odometry."""

    log_s: np.ndarray  # odometry log times [s]
    stamp_s: np.ndarray  # their header stamps [s]
    use_log: bool  # the odometry has no usable stamps: everything on log time
    t0: float = 0.0

    @classmethod
    def from_odometry(cls, pairs: list[tuple[int, float]]) -> Clock:
        pairs = sorted(pairs)
        log = np.array([p[0] * 1e-9 for p in pairs])
        stamp = np.array([p[1] for p in pairs])
        use_log = len(stamp) > 1 and float(np.ptp(stamp)) <= 0.0
        clock = cls(log, stamp, use_log)
        clock.t0 = float(log[0]) if use_log else float(stamp.min())
        return clock

    def of_log(self, log_ns: int) -> float:
        """A log time on the page's time axis."""
        t = log_ns * 1e-9
        if self.use_log:
            return t - self.t0
        if t <= self.log_s[0] or len(self.log_s) < 2:
            return float(self.stamp_s[0] + (t - self.log_s[0])) - self.t0
        if t >= self.log_s[-1]:
            return float(self.stamp_s[-1] + (t - self.log_s[-1])) - self.t0
        return float(np.interp(t, self.log_s, self.stamp_s)) - self.t0

    def of(self, stamp: Any, log_ns: int) -> float:
        """A header stamp (or the log time, where the stamp is unusable) on the page's time axis."""
        if self.use_log:
            return self.of_log(log_ns)
        s = _stamp_s(stamp)
        if s == 0.0 and self.t0 > 1e6:  # unset stamp in a wall-clock bag
            return self.of_log(log_ns)
        return s - self.t0


# --- decimation ---------------------------------------------------------------------------------


def _stride_indices(n: int, cap: int, keep: Iterable[int] = ()) -> list[int]:
    """Indices of a uniform stride over n items to at most ~cap, always with the last and ``keep``."""
    if n <= cap:
        return list(range(n))
    step = math.ceil(n / cap)
    return sorted(set(range(0, n, step)) | {n - 1} | set(keep))


def _minmax_indices(y: np.ndarray, cap: int) -> list[int]:
    """Indices keeping, per bucket, the first, min and max samples: the shape (and spikes) of a series."""
    n = len(y)
    if n <= cap:
        return list(range(n))
    buckets = max(1, cap // 3)
    keep = {0, n - 1}
    yy = np.where(np.isfinite(y), y, np.nan)
    for chunk in np.array_split(np.arange(n), buckets):
        keep.add(int(chunk[0]))
        seg = yy[chunk]
        if np.all(np.isnan(seg)):
            continue
        keep.add(int(chunk[int(np.nanargmin(seg))]))
        keep.add(int(chunk[int(np.nanargmax(seg))]))
    return sorted(keep)


def _r(value: float, digits: int) -> float | None:
    """Rounded for the page; non-finite -> null (JSON has no NaN)."""
    if not math.isfinite(value):
        return None
    out = round(value, digits)
    return 0.0 if out == 0 else out


def _sig(value: float, digits: int = 4) -> float | None:
    """Rounded to ``digits`` significant digits; non-finite -> null."""
    if not math.isfinite(value):
        return None
    if value == 0.0:
        return 0.0
    return float(f"{value:.{digits}g}")


# --- the page's data ----------------------------------------------------------------------------


@dataclass
class Series:
    name: str
    t: list[float]
    y: list[float]
    mode: str = "line"  # line | step | points
    group: str = ""  # vehicle label

    def page(self, limits: Limits, t_end: float) -> tuple[dict[str, Any], int]:
        """The decimated series in time order, and how many samples lay outside the odometry's time span
        (e.g. a wall-clock stamp in a sim-time bag), which are left out."""
        margin = max(1.0, 0.05 * t_end)
        inside = [i for i in np.argsort(self.t, kind="stable")
                  if math.isfinite(self.t[i]) and -margin <= self.t[i] <= t_end + margin]
        t = [self.t[i] for i in inside]
        y = [self.y[i] for i in inside]
        keep = _minmax_indices(np.array(y, dtype=float), limits.series_points)
        return ({"name": self.name, "mode": self.mode, "group": self.group,
                 "t": [_r(t[i], 3) for i in keep], "y": [_sig(y[i]) for i in keep]}, len(self.t) - len(t))


@dataclass
class Vehicle:
    ns: str
    topic: str
    label: str
    log_stamp: list[tuple[int, float]] = field(default_factory=list)
    t: list[float] = field(default_factory=list)
    xy_psi: list[tuple[float, float, float]] = field(default_factory=list)
    speed: list[float] = field(default_factory=list)
    t_arr: np.ndarray = field(default_factory=lambda: np.zeros(0))  # t and xy_psi as arrays, for lookups
    pose_arr: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))


def _parse_markers(entries: list[tuple[int, Any]], clock: Clock) -> tuple[list[float], list[list[list[Any]]]]:
    """Incremental MarkerArray state -> snapshots [[id, x, y, r, vx, vy], ...] at each message time."""
    circles: dict[tuple[str, int], tuple[float, float, float]] = {}
    arrows: dict[int, tuple[float, float]] = {}
    times: list[float] = []
    snaps: list[list[list[Any]]] = []
    for log_ns, msg in entries:
        stamp = None
        for m in msg.markers:
            if m.action == DELETEALL:
                circles.clear()
                arrows.clear()
                continue
            if stamp is None:
                stamp = m.header.stamp
            key = (str(m.ns), int(m.id))
            if m.action == DELETE:
                circles.pop(key, None)
                if "veloc" in m.ns:
                    arrows.pop(int(m.id), None)
                continue
            if m.type in (CYLINDER, SPHERE):
                x, y, r = m.pose.position.x, m.pose.position.y, 0.5 * max(m.scale.x, m.scale.y)
                if _finite(x, y, r) and r > 0.0:
                    circles[key] = (x, y, r)
            elif m.type == ARROW and len(m.points) >= 2:
                a, b = m.points[0], m.points[1]
                vx, vy = b.x - a.x, b.y - a.y
                if _finite(vx, vy):
                    arrows[int(m.id)] = (vx, vy)  # README convention: points = [c, c + w * 1 s]
        t = clock.of(stamp, log_ns) if stamp is not None else clock.of_log(log_ns)
        snap = []
        for (_, oid), (x, y, r) in sorted(circles.items(), key=lambda kv: kv[0][1]):
            vx, vy = arrows.get(oid, (0.0, 0.0))
            snap.append([oid, _r(x, 3), _r(y, 3), _r(r, 3), _r(vx, 3), _r(vy, 3)])
        times.append(t)
        snaps.append(snap)
    return times, snaps


def _decimate_snapshots(times: list[float], snaps: list[list[list[Any]]], cap: int) -> dict[str, Any]:
    ids = [tuple(o[0] for o in s) for s in snaps]
    changes = [i for i in range(1, len(ids)) if ids[i] != ids[i - 1]]
    keep = _stride_indices(len(snaps), cap, keep=changes[:cap])
    return {"t": [_r(times[i], 3) for i in keep], "snaps": [snaps[i] for i in keep]}


def _vehicle_pose(v: Vehicle, t: float) -> tuple[float, float, float] | None:
    """Pose of a vehicle at page time t, interpolated from the full-rate odometry."""
    if not v.t or t < v.t[0] - 1.0 or t > v.t[-1] + 1.0:
        return None
    ts, arr = v.t_arr, v.pose_arr
    i = int(np.clip(np.searchsorted(ts, t), 1, len(ts) - 1)) if len(ts) > 1 else 0
    if len(ts) == 1:
        return float(arr[0, 0]), float(arr[0, 1]), float(arr[0, 2])
    t_a, t_b = ts[i - 1], ts[i]
    w = 0.0 if t_b <= t_a else float(np.clip((t - t_a) / (t_b - t_a), 0.0, 1.0))
    x = arr[i - 1, 0] + w * (arr[i, 0] - arr[i - 1, 0])
    y = arr[i - 1, 1] + w * (arr[i, 1] - arr[i - 1, 1])
    psi = arr[i - 1, 2] if w < 0.5 else arr[i, 2]
    return float(x), float(y), float(psi)


def _sidecar(bag: Path) -> dict[str, Any]:
    """What run_mission writes next to the bag (summary.json, params/*.yaml), where present."""
    out: dict[str, Any] = {}
    root = bag.parent
    try:
        summary = json.loads((root / "summary.json").read_text())
        keys = ("scene", "reason", "reached", "collisions", "min_clearance_m", "planner_solves", "steps",
                "mode")
        out["summary"] = {k: summary[k] for k in keys if k in summary}
    except (OSError, ValueError):
        pass
    for path in sorted(root.glob("params/*.yaml")):
        try:
            doc = yaml.safe_load(path.read_text())
            params = next(iter(doc.values()))["ros__parameters"]
        except Exception:  # not a ROS params file: ignore
            continue
        if "goal" in params and "goal" not in out:
            out["goal"] = [float(params["goal"][0]), float(params["goal"][1])]
            out["goal_tolerance"] = float(params.get("goal_tolerance", 0.0))
        if "r_auv" in params:
            out["planning_radius"] = float(params["r_auv"])
        if "auv_radius" in params:
            out["radius"] = float(params["auv_radius"])
    return out


def _diag_float(values: dict[str, str], key: str) -> float | None:
    try:
        return float(values[key])
    except (KeyError, ValueError):
        return None


def build_replay(bag_dir: str | os.PathLike[str], goal: Sequence[float] | None = None,
                 limits: Limits = LIMITS) -> dict[str, Any]:
    """The data the page draws, from a bag (raises ReplayError for a bag it cannot be made from)."""
    bag = _resolve_bag(Path(bag_dir))
    summary, msgs = _read(bag)
    types = {t: summary["topics"][t]["type"] for t in msgs}
    skipped: dict[str, int] = {}

    def skip(topic: str) -> None:
        skipped[topic] = skipped.get(topic, 0) + 1

    # Vehicles: one per odometry topic.
    vehicles: dict[str, Vehicle] = {}
    for topic in sorted(t for t, ty in types.items() if ty == ODOMETRY):
        ns, name = _ns_and_name(topic)
        v = Vehicle(ns, topic, (ns.lstrip("/") or "vehicle") if name == "odom" else topic.lstrip("/"))
        for log_ns, m in msgs[topic]:
            p, q = m.pose.pose.position, m.pose.pose.orientation
            u, vv = m.twist.twist.linear.x, m.twist.twist.linear.y
            if not _finite(p.x, p.y, q.x, q.y, q.z, q.w):
                skip(topic)
                continue
            v.log_stamp.append((log_ns, _stamp_s(m.header.stamp)))
            v.xy_psi.append((p.x, p.y, _yaw(q)))
            v.speed.append(math.hypot(u, vv) if _finite(u, vv) else math.nan)
        if v.xy_psi:
            vehicles[topic] = v
    if not vehicles:
        raise ReplayError(f"{bag}: no usable {ODOMETRY} message (all non-finite)")
    clock = Clock.from_odometry([p for v in vehicles.values() for p in v.log_stamp])
    for v in vehicles.values():
        order = np.argsort([clock.of_log(ln) if clock.use_log else s - clock.t0 for ln, s in v.log_stamp],
                           kind="stable")
        v.t = [(clock.of_log(v.log_stamp[i][0]) if clock.use_log else v.log_stamp[i][1] - clock.t0)
               for i in order]
        v.xy_psi = [v.xy_psi[i] for i in order]
        v.speed = [v.speed[i] for i in order]
        v.t_arr, v.pose_arr = np.asarray(v.t, dtype=float), np.asarray(v.xy_psi, dtype=float)
    by_ns: dict[str, Vehicle] = {}
    for v in vehicles.values():
        by_ns.setdefault(v.ns, v)  # two odometry topics in one namespace: the first owns the rest
    ns_list = list(by_ns)

    def owner_of(topic: str) -> Vehicle | None:
        o = _owner(_ns_and_name(topic)[0], ns_list)
        if o is None and len(vehicles) == 1:
            return next(iter(vehicles.values()))
        return by_ns.get(o) if o is not None else None

    def group_of(topic: str) -> str:
        v = owner_of(topic)
        return v.label if v is not None and len(vehicles) > 1 else ""

    def label(group: str, name: str) -> str:
        return f"{group} {name}" if group else name

    panels: dict[str, list[Series]] = {k: [] for k in ("wrench", "thrusters", "hazard", "solve", "clearance",
                                                        "lyapunov")}
    page_vehicles: list[dict[str, Any]] = []
    plans_of: dict[str, list[dict[str, Any]]] = {v.topic: [] for v in vehicles.values()}
    events_of: dict[str, list[dict[str, Any]]] = {v.topic: [] for v in vehicles.values()}
    scans_of: dict[str, list[dict[str, Any]]] = {v.topic: [] for v in vehicles.values()}
    obstacle_layers: list[dict[str, Any]] = []
    currents: list[dict[str, Any]] = []
    goals: list[dict[str, Any]] = []
    notes: list[str] = []

    for topic in sorted(msgs):
        ty, entries = types[topic], msgs[topic]
        owner = owner_of(topic)
        group = group_of(topic)
        if ty == MARKERS:
            times, snaps = _parse_markers(entries, clock)
            if not any(snaps):
                continue
            kind = "estimated" if "estimat" in topic else "true"
            layer = {"topic": topic, "kind": kind, "vehicle": owner.label if owner else ""}
            layer.update(_decimate_snapshots(times, snaps, limits.snapshots))
            obstacle_layers.append(layer)
        elif ty == PATH:
            if owner is None:
                notes.append(f"{topic}: no vehicle in its namespace, not drawn")
                continue
            for log_ns, m in entries:
                pts = [(p.pose.position.x, p.pose.position.y, _stamp_s(p.header.stamp)) for p in m.poses]
                if not pts or not all(_finite(*p) for p in pts):
                    skip(topic)
                    continue
                t = clock.of(m.header.stamp, log_ns)
                plans_of[owner.topic].append({
                    "t": _r(t, 3), "topic": topic,
                    "xy": [c for x, y, _ in pts for c in (_r(x, 3), _r(y, 3))],
                    "ts": [_r(s - clock.t0, 3) if s > 0 or clock.t0 < 1e6 else None for *_, s in pts],
                })
        elif ty == WRENCH:
            ts: list[float] = []
            cols: list[list[float]] = [[], [], []]
            for log_ns, m in entries:
                ts.append(clock.of(m.header.stamp, log_ns))
                for k, val in enumerate((m.wrench.force.x, m.wrench.force.y, m.wrench.torque.z)):
                    cols[k].append(val)
            suffix = "" if _ns_and_name(topic)[1] == "cmd_wrench" else f" ({topic})"
            for name, col in zip(("τ_u [N]", "τ_v [N]", "τ_r [N m]"), cols, strict=True):
                panels["wrench"].append(Series(label(group, name + suffix), ts, col, "step", group))
        elif ty in THRUST:
            ts, rows = [], []
            for log_ns, m in entries:
                ts.append(clock.of_log(log_ns))
                rows.append([float(x) for x in m.data])
            width = max((len(r) for r in rows), default=0)
            if width > limits.thrusters:
                notes.append(f"{topic}: {width} channels, the first {limits.thrusters} plotted")
            for k in range(min(width, limits.thrusters)):
                col = [r[k] if k < len(r) else math.nan for r in rows]
                panels["thrusters"].append(Series(label(group, f"{_ns_and_name(topic)[1]}[{k}]"), ts, col,
                                                  "step", group))
        elif ty == SCAN:
            if owner is None:
                notes.append(f"{topic}: no vehicle in its namespace, sonar not drawn")
                continue
            keep = _stride_indices(len(entries), limits.scans)
            for i in keep:
                log_ns, m = entries[i]
                t = clock.of(m.header.stamp, log_ns)
                pose = _vehicle_pose(owner, t)
                if pose is None:
                    continue
                x0, y0, psi = pose
                returns: list[float | None] = []
                for j in _stride_indices(len(m.ranges), limits.scan_points):
                    rng = float(m.ranges[j])
                    if not (math.isfinite(rng) and m.range_min <= rng <= m.range_max):
                        continue
                    a = psi + m.angle_min + j * m.angle_increment
                    returns += [_r(x0 + rng * math.cos(a), 2), _r(y0 + rng * math.sin(a), 2)]
                scans_of[owner.topic].append({"t": _r(t, 3), "xy": returns, "topic": topic})
        elif ty in CURRENT:
            ts, vx, vy = [], [], []
            for log_ns, m in entries:
                vec = m.vector if hasattr(m, "vector") else m.twist.linear
                if _finite(vec.x, vec.y):
                    ts.append(clock.of(m.header.stamp, log_ns))
                    vx.append(vec.x)
                    vy.append(vec.y)
            if "current" in topic and ts:
                keep = _stride_indices(len(ts), limits.series_points)
                currents.append({"topic": topic, "t": [_r(ts[i], 3) for i in keep],
                                 "v": [[_r(vx[i], 3), _r(vy[i], 3)] for i in keep]})
        elif ty == POSE and "goal" in _ns_and_name(topic)[1]:
            for log_ns, m in entries:
                p = m.pose.position
                if _finite(p.x, p.y):
                    goals.append({"t": _r(clock.of(m.header.stamp, log_ns), 3), "x": _r(p.x, 3),
                                  "y": _r(p.y, 3), "vehicle": owner.label if owner else ""})
        elif ty == DIAGNOSTICS:
            _diagnostics(entries, clock, vehicles, ns_list, by_ns, panels, events_of, limits)

    side = _sidecar(bag)
    if goal is not None:
        goals.append({"t": None, "x": float(goal[0]), "y": float(goal[1]), "vehicle": "",
                      "tolerance": side.get("goal_tolerance")})
    elif not goals and "goal" in side and len(vehicles) == 1:
        goals.append({"t": None, "x": side["goal"][0], "y": side["goal"][1], "vehicle": "",
                      "tolerance": side.get("goal_tolerance")})

    for v in vehicles.values():
        keep = _stride_indices(len(v.t), limits.poses)
        plans = sorted(plans_of[v.topic], key=lambda p: p["t"] if p["t"] is not None else -1e300)
        if len(plans) > limits.plans:
            every = math.ceil(len(plans) / limits.plans)
            notes.append(f"{v.label}: {len(plans)} plans, every {every}th drawn")
            plans = [plans[i] for i in _stride_indices(len(plans), limits.plans)]
        events = sorted(events_of[v.topic], key=lambda e: e["t"])
        if len(events) > limits.events:
            notes.append(f"{v.label}: {len(events)} events, every "
                         f"{math.ceil(len(events) / limits.events)}th marked")
            events = [events[i] for i in _stride_indices(len(events), limits.events)]
        for e in events:
            pose = _vehicle_pose(v, e["t"])
            e["x"], e["y"] = (_r(pose[0], 3), _r(pose[1], 3)) if pose else (None, None)
        page_vehicles.append({
            "label": v.label, "topic": v.topic,
            "radius": side.get("radius") if len(vehicles) == 1 else None,
            "planning_radius": side.get("planning_radius") if len(vehicles) == 1 else None,
            "t": [_r(v.t[i], 3) for i in keep],
            "x": [_r(v.xy_psi[i][0], 3) for i in keep],
            "y": [_r(v.xy_psi[i][1], 3) for i in keep],
            "psi": [_r(v.xy_psi[i][2], 3) for i in keep],
            "speed": [_r(v.speed[i], 3) for i in keep],
            "plans": plans, "events": events,
            "scans": sorted(scans_of[v.topic], key=lambda s: s["t"]),
        })

    titles = {"wrench": "wrench τ (body frame)", "thrusters": "thruster commands",
              "hazard": "κ and hazard (planner)", "solve": "solve time [ms]",
              "clearance": "clearance [m]", "lyapunov": "tracker Lyapunov V"}
    t_end = max(v.t[-1] for v in vehicles.values())
    page_panels = []
    for panel_id, panel_title in titles.items():
        if not panels[panel_id]:
            continue
        series = []
        for one in panels[panel_id]:
            page, outside = one.page(limits, t_end)
            series.append(page)
            if outside:
                notes.append(f"{one.name}: {outside} sample(s) outside the odometry's time span left out")
        page_panels.append({"id": panel_id, "title": panel_title, "series": series})
    for topic, n in sorted(skipped.items()):
        notes.append(f"{topic}: {n} message(s) with non-finite or empty content skipped")
    return {
        "bag": str(bag), "storage": summary["storage"], "files": summary["files"],
        "messages": summary["message_count"],
        "topics": {t: {"type": i["type"], "count": i["count"]} for t, i in sorted(summary["topics"].items())},
        "time_base": "log time (odometry has no stamps)" if clock.use_log else "header stamps",
        "t0": clock.t0, "t_end": _r(t_end, 3), "dt": _r(_median_dt(vehicles), 4),
        "vehicles": page_vehicles, "obstacles": obstacle_layers, "currents": currents, "goals": goals,
        "panels": page_panels, "notes": notes, "run": side.get("summary", {}),
    }


def _median_dt(vehicles: dict[str, Vehicle]) -> float:
    diffs = [d for v in vehicles.values() for d in np.diff(v.t) if d > 0]
    return float(np.median(diffs)) if diffs else 0.1


def _diagnostics(entries: list[tuple[int, Any]], clock: Clock, vehicles: dict[str, Vehicle],
                 ns_list: list[str], by_ns: dict[str, Vehicle], panels: dict[str, list[Series]],
                 events_of: dict[str, list[dict[str, Any]]], limits: Limits) -> None:
    """Planner / tracker / simulator statuses (recognised by their keys) -> plot series and events."""
    from auv_msgs_py.diagnostics import status_namespace, status_owner

    rows: dict[tuple[str, str], dict[str, list[float]]] = {}  # (status name, key) -> t, y

    def add(name: str, key: str, t: float, value: float | None) -> None:
        if value is None:
            return
        series = rows.setdefault((name, key), {"t": [], "y": []})
        series["t"].append(t)
        series["y"].append(value)

    kinds: dict[str, str] = {}
    collided: set[str] = set()
    for log_ns, arr in entries:
        for st in arr.status:
            values = {kv.key: kv.value for kv in st.values}
            name = str(st.name)
            t = clock.of(arr.header.stamp, log_ns)
            if "t" in values or "sim_time_s" in values:
                sim_t = _diag_float(values, "t" if "t" in values else "sim_time_s")
                if sim_t is not None and not clock.use_log:
                    t = sim_t - clock.t0
            if "kappa" in values or "cause" in values:
                kinds[name] = "planner"
                for key in ("kappa", "hazard", "hazard_rate"):
                    add(name, key, t, _diag_float(values, key))
                if values.get("solved") == "True":
                    add(name, "solve_ms", t, _diag_float(values, "solve_ms"))
                    ms = _diag_float(values, "solve_ms")
                    _event(events_of, name, ns_list, by_ns, vehicles,
                           {"t": t, "kind": "solve", "cause": values.get("cause") or "?",
                            "status": str(st.message), "ms": _sig(math.nan if ms is None else ms, 3)})
                elif st.message == "no_feasible_plan" or values.get("solver_status", "").startswith("failed"):
                    _event(events_of, name, ns_list, by_ns, vehicles,
                           {"t": t, "kind": "no_plan", "cause": str(st.message), "status": str(st.message)})
            elif "lyapunov_V" in values or "fallback" in values:
                kinds[name] = "tracker"
                add(name, "solve_ms", t, _diag_float(values, "solve_ms"))
                add(name, "lyapunov_V", t, _diag_float(values, "lyapunov_V"))
                if values.get("fallback") == "True":
                    _event(events_of, name, ns_list, by_ns, vehicles,
                           {"t": t, "kind": "fallback", "cause": "tracker fallback",
                            "status": str(st.message)})
            elif "clearance_m" in values:
                kinds[name] = "sim"
                add(name, "clearance_m", t, _diag_float(values, "clearance_m"))
                add(name, "min_clearance_m", t, _diag_float(values, "min_clearance_m"))
                if values.get("collided") == "True" and name not in collided:
                    collided.add(name)
                    _event(events_of, name, ns_list, by_ns, vehicles,
                           {"t": t, "kind": "collision", "cause": "collision", "status": str(st.message)})
    multi = len(vehicles) > 1
    plan: list[tuple[str, str, str, str]] = [  # (node kind, key, panel, series label)
        ("planner", "kappa", "hazard", "κ"), ("planner", "hazard", "hazard", "hazard"),
        ("planner", "hazard_rate", "hazard", "hazard rate [1/s]"),
        ("planner", "solve_ms", "solve", "planner (re-solves)"), ("tracker", "solve_ms", "solve", "tracker"),
        ("tracker", "lyapunov_V", "lyapunov", "V"),
        ("sim", "clearance_m", "clearance", "clearance"),
        ("sim", "min_clearance_m", "clearance", "min so far"),
    ]
    modes = {"kappa": "step", "solve_ms": "line"}
    for (name, key), data in sorted(rows.items()):
        for kind, k, panel, text in plan:
            if kinds.get(name) != kind or k != key:
                continue
            v = by_ns.get(_owner(status_namespace(name), ns_list) or "") if multi else None
            group = v.label if v is not None else (status_owner(name)[0] if multi else "")
            mode = "points" if kind == "planner" and key == "solve_ms" else modes.get(key, "line")
            order = np.argsort(data["t"], kind="stable")
            panels[panel].append(Series(f"{group} {text}".strip(), [data["t"][i] for i in order],
                                        [data["y"][i] for i in order], mode, group))


def _event(events_of: dict[str, list[dict[str, Any]]], status_name: str, ns_list: list[str],
           by_ns: dict[str, Vehicle], vehicles: dict[str, Vehicle], event: dict[str, Any]) -> None:
    """Attach an event to the vehicle of the node's namespace (the only vehicle, if just one)."""
    from auv_msgs_py.diagnostics import status_namespace

    o = _owner(status_namespace(status_name), ns_list)
    v = by_ns.get(o) if o is not None else None
    if v is None and len(vehicles) == 1:
        v = next(iter(vehicles.values()))
    if v is None:
        return
    event["t"] = _r(event["t"], 3)
    if event.get("status") == "solved":
        del event["status"]  # the common case, implied by kind "solve"
    if event.get("ms", 0) is None:
        del event["ms"]
    events_of[v.topic].append(event)


# --- the page -----------------------------------------------------------------------------------


def render_html(data: dict[str, Any], title: str | None = None) -> str:
    """The self-contained page: the template with the stylesheet, the script and the data inlined."""
    template = (ASSETS / "replay.html").read_text()
    css = (ASSETS / "replay.css").read_text()
    js = (ASSETS / "replay.js").read_text()
    # Inside <script>, only "</" can end the element early: escape it (and U+2028/9 for old parsers).
    payload = (json.dumps(data, separators=(",", ":"), ensure_ascii=False, allow_nan=False)
               .replace("</", "<\\/").replace("\u2028", "\\u2028").replace("\u2029", "\\u2029"))
    bag = Path(data["bag"])
    title = title or f"replay: {data['run'].get('scene') or f'{bag.parent.name}/{bag.name}'.lstrip('/')}"
    made = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC")
    subs = {"TITLE": html.escape(title), "CSS": css, "JS": js.replace("</script", "<\\/script"),
            "DATA": payload, "MADE": made}
    out = template
    for key, value in subs.items():
        out = out.replace("{{" + key + "}}", value)
    return out


def write_replay(bag_dir: str | os.PathLike[str], out_html: str | os.PathLike[str],
                 goal: Sequence[float] | None = None, title: str | None = None) -> Path:
    """Write the replay of ``bag_dir`` to ``out_html`` (atomically) and return its path.

    Raises ReplayError (nothing written) for a bag that cannot be replayed.
    """
    data = build_replay(bag_dir, goal=goal)
    page = render_html(data, title)
    out = Path(out_html)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.tmp")
    tmp.write_text(page, encoding="utf-8")
    tmp.replace(out)
    return out


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="an animated, self-contained HTML replay of a recorded bag")
    ap.add_argument("bag", type=Path, help="the bag directory (with metadata.yaml)")
    ap.add_argument("--html", type=Path, help="output file (default: replay.html next to the bag)")
    ap.add_argument("--goal", type=float, nargs=2, metavar=("X", "Y"),
                    help="draw this goal (default: a goal topic in the bag, or the mission's params file)")
    ap.add_argument("--title", help="page title")
    args = ap.parse_args(argv)
    out = args.html or args.bag.parent / "replay.html"
    try:
        path = write_replay(args.bag, out, goal=args.goal, title=args.title)
    except ReplayError as err:
        print(f"replay: {err}", file=sys.stderr)
        return 2
    print(f"{path} ({path.stat().st_size / 1024:.0f} kB)")
    return 0


__all__ = ["LIMITS", "Limits", "ReplayError", "build_replay", "main", "render_html", "write_replay"]
if __name__ == "__main__":
    sys.exit(main())
