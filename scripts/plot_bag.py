"""Plots of a recorded mission, like the paper's Fig. 11-12: scene and paths, inputs over time.

    scripts/ros_env.sh .venv/bin/python scripts/plot_bag.py out/mission/bag [--out DIR]

Works on any bag with the suite's topics (odom, obstacles, plan, cmd_wrench): the scene is read
from the recorded obstacle markers, so no scene file is needed. Real water (issue 11): when the
simulator's diagnostics carry its ``true_state`` the path plot shows the true path and the measured
odometry apart, and ``water.png`` plots the ocean current (the sim's ``current`` key, ENU m/s) and,
when the tracker publishes it, its ``disturbance_estimate`` (body FLU, N, N, N m). Sensing (issue 14,
docs/SENSING.md): a bag with ``/sonar`` or ``/obstacles_estimated`` also gets ``sensing.png``, the
sonar's returns (placed with the odometry of their stamp), the true obstacles and the planner's
estimated ones side by side.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from auv_msgs_py import bag_io  # noqa: E402
from auv_msgs_py import conversions as cv  # noqa: E402


class BagUnreadable(RuntimeError):
    """A bag this script cannot draw: not a bag, unreadable, or without any vehicle's odometry."""


#: plot_bag draws the returns of every this many sonar scans.
SCAN_EVERY = 5


class _Series:
    """What the plots need, collected in one streaming pass over the bag (no message is kept: only
    floats, and for obstacles their first and last circle and their centre track)."""

    def __init__(self):
        self.odom_xy: list[tuple[float, float]] = []
        self.paths: list[np.ndarray] = []
        self.wrench_t: list[float] = []
        self.wrench: list[tuple[float, float, float]] = []
        self.first: dict[int, tuple] = {}
        self.last: dict[int, tuple] = {}
        self.track: dict[int, list] = {}
        self.true_xy: list[tuple[float, float]] = []
        self.current_t: list[float] = []
        self.current: list[tuple[float, float]] = []
        self.estimate_t: list[float] = []
        self.estimate: list[tuple[float, float, float]] = []
        # Sensing (docs/SENSING.md): the planner's tracks and every SCAN_EVERY-th sonar scan.
        self.est_last: dict[int, tuple] = {}
        self.est_track: dict[int, list] = {}
        self.poses: dict[int, tuple[float, float, float]] = {}  # odometry by stamp [ns]
        self.scans: list = []
        self.scan_count = 0

    def add(self, topic: str, msg) -> None:
        try:
            if topic == "/odom":
                x = cv.state_from_odometry(msg)
                self.odom_xy.append((float(x[0]), float(x[1])))
                self.poses[bag_io.stamp_ns(msg.header.stamp)] = (float(x[0]), float(x[1]), float(x[2]))
            elif topic == "/sonar":
                if self.scan_count % SCAN_EVERY == 0:
                    self.scans.append((bag_io.stamp_ns(msg.header.stamp), cv.scan_from_laserscan(msg)))
                self.scan_count += 1
            elif topic == "/obstacles_estimated":
                for ob in cv.obstacles_from_markers(msg):
                    self.est_last[ob.id] = (tuple(ob.center), ob.radius)
                    self.est_track.setdefault(ob.id, []).append(tuple(ob.center))
            elif topic == "/plan":
                self.paths.append(np.asarray(cv.path_poses_from_msg(msg)[1])[:, :2])
            elif topic == "/cmd_wrench":
                tau = cv.tau_from_wrench(msg)
                self.wrench_t.append(cv.time_to_sec(msg.header.stamp))
                self.wrench.append((float(tau[0]), float(tau[1]), float(tau[2])))
            elif topic == "/obstacles":
                for ob in cv.obstacles_from_markers(msg):
                    entry = (tuple(ob.center), ob.radius)
                    self.first.setdefault(ob.id, entry)
                    self.last[ob.id] = entry
                    self.track.setdefault(ob.id, []).append(entry[0])
            elif topic == "/diagnostics":
                self._diagnostics(msg)
        except cv.MessageRejected:
            pass  # a rejected message in the bag is not part of the run

    def _diagnostics(self, msg) -> None:
        t = cv.time_to_sec(msg.header.stamp)
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            try:
                if "true_state" in values:
                    x = [float(v) for v in values["true_state"].split(",")]
                    self.true_xy.append((x[0], x[1]))
                if "current" in values:
                    vx, vy = (float(v) for v in values["current"].split(","))
                    self.current_t.append(t)
                    self.current.append((vx, vy))
                if "disturbance_estimate" in values:
                    fx, fy, mz = (float(v) for v in values["disturbance_estimate"].split(","))
                    self.estimate_t.append(t)
                    self.estimate.append((fx, fy, mz))
            except ValueError:
                continue  # a malformed value is not part of the run


def bag_vehicles(bag: Path) -> list[str]:
    """The vehicles a bag holds odometry of: [""] for the single-vehicle form (``/odom``), else the
    namespaces of ``/<name>/odom`` (a fleet, docs/FLEETS.md), sorted. Raises BagUnreadable if the bag
    cannot be read or holds no odometry messages at all."""
    if not (Path(bag) / "metadata.yaml").exists():
        raise BagUnreadable(f"{bag} is not a rosbag2 directory (no metadata.yaml)")
    try:
        info = bag_io.bag_summary(bag)
    except Exception as err:  # a corrupt or foreign bag: whatever the reader raises
        raise BagUnreadable(f"{bag}: cannot read the bag: {type(err).__name__}: {err}") from None
    counts = {t: int(v["count"]) for t, v in info["topics"].items()}
    if counts.get("/odom", 0) > 0:
        return [""]
    names = sorted(t[1:-len("/odom")] for t, n in counts.items()
                   if n > 0 and t.endswith("/odom") and t.count("/") == 2)
    if not names:
        raise BagUnreadable(f"{bag}: no odometry of any vehicle (neither /odom nor /<vehicle>/odom "
                            f"messages; topics: {sorted(counts)})")
    return names


def plot_mission(bag: Path, out_dir: Path, scene=None) -> list[Path]:
    """Write path.png and inputs.png for ``bag`` into ``out_dir``; return their paths. The bag is read
    once, one message at a time. A fleet bag (``/<name>/odom``): every vehicle in ``fleet.png``.
    Raises BagUnreadable for a bag without any vehicle's odometry (never an empty plot)."""
    vehicles = bag_vehicles(bag)
    if vehicles != [""]:
        return [plot_fleet(bag, out_dir / "fleet.png", scene, vehicles)]
    series = _Series()
    for topic, _t, msg in bag_io.iter_messages(bag, ["/odom", "/plan", "/cmd_wrench", "/obstacles",
                                                     "/diagnostics", "/sonar", "/obstacles_estimated"]):
        series.add(topic, msg)
    out_dir.mkdir(parents=True, exist_ok=True)

    fig, ax = plt.subplots(figsize=(7, 6))
    for oid, (c0, r0) in series.first.items():
        c1, r1 = series.last[oid]
        centers = np.array(series.track[oid])
        ax.add_patch(plt.Circle(c0, r0, fill=False, color="k", ls=":", lw=1))
        ax.add_patch(plt.Circle(c1, r1, color="tab:green", alpha=0.5))
        ax.plot(centers[:, 0], centers[:, 1], color="tab:green", lw=1)
        ax.annotate(str(oid), c1, ha="center", va="center", fontsize=8)
    for i, poses in enumerate(series.paths):
        label = "planned (each solve)" if i == 0 else None
        ax.plot(poses[:, 0], poses[:, 1], "r--", lw=1.0, zorder=3, label=label)
    if series.odom_xy:
        xy = np.array(series.odom_xy)
        if series.true_xy:
            true_xy = np.array(series.true_xy)
            ax.plot(true_xy[:, 0], true_xy[:, 1], "b-", lw=1.6, label="vehicle (true)")
            ax.plot(xy[:, 0], xy[:, 1], ".", color="0.3", ms=3, zorder=4, label="odometry (measured)")
        else:
            ax.plot(xy[:, 0], xy[:, 1], "b-", lw=1.6, label="vehicle")
        ax.plot(*xy[0], "r^", ms=9, label="start")
    if series.current and np.any(series.current):
        mean = np.mean(series.current, axis=0)
        x0, y0 = ax.get_xlim()[0], ax.get_ylim()[1]
        ax.quiver([x0 + 0.6], [y0 - 0.6], [mean[0]], [mean[1]], color="tab:cyan", angles="xy",
                  scale_units="xy", scale=0.4, label=f"mean current {np.hypot(*mean):.2f} m/s")
    if scene is not None:
        ax.plot(scene.target[0], scene.target[1], "g^", ms=10, label="target")
    ax.set_aspect("equal")
    ax.set_xlabel("x east [m]")
    ax.set_ylabel("y north [m]")
    ax.set_title(f"{scene.name if scene else bag.name}: {len(series.paths)} planned segments")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    path_png = out_dir / "path.png"
    fig.savefig(path_png, dpi=120, bbox_inches="tight")
    plt.close(fig)

    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    if series.wrench:
        t = np.array(series.wrench_t)
        tau = np.array(series.wrench)
        for k, (ax, label) in enumerate(zip(axes, ["τ_u [N]", "τ_v [N]", "τ_r [N m]"], strict=True)):
            ax.step(t, tau[:, k], where="post", lw=1)
            ax.set_ylabel(label)
            ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    axes[0].set_title("tracker inputs (body frame)")
    inputs_png = out_dir / "inputs.png"
    fig.savefig(inputs_png, dpi=120, bbox_inches="tight")
    plt.close(fig)
    pngs = [path_png, inputs_png]
    if (series.current and np.any(series.current)) or series.estimate:
        pngs.append(_plot_water(series, out_dir / "water.png"))
    if series.scans or series.est_track:
        pngs.append(_plot_sensing(series, out_dir / "sensing.png", scene))
    return pngs


def _plot_sensing(series: _Series, png: Path, scene=None) -> Path:
    """The sonar's returns (every SCAN_EVERY-th scan, placed with the odometry of its stamp), the true
    obstacles (their centre tracks, last circle) and the planner's estimates (track centres, last
    circle dashed), world frame."""
    from auv_core.obstacle_tracking import scan_points

    fig, ax = plt.subplots(figsize=(7, 6))
    pts = [scan_points(scan, np.asarray(series.poses[stamp]))[0] for stamp, scan in series.scans
           if stamp in series.poses]
    if pts:
        xy = np.vstack(pts)
        ax.plot(xy[:, 0], xy[:, 1], ".", color="tab:orange", ms=1.5, alpha=0.4,
                label=f"sonar returns (every {SCAN_EVERY}th scan)")
    for i, oid in enumerate(series.last):
        c, r = series.last[oid]
        ax.add_patch(plt.Circle(c, r, fill=False, color="k", lw=1.2, label="true (last)" if i == 0 else None))
        track = np.array(series.track[oid])
        ax.plot(track[:, 0], track[:, 1], color="k", lw=0.8)
    for i, oid in enumerate(series.est_track):
        c, r = series.est_last[oid]
        ax.add_patch(plt.Circle(c, r, fill=False, color="tab:purple", ls="--", lw=1.2,
                                label="estimated (last)" if i == 0 else None))
        track = np.array(series.est_track[oid])
        ax.plot(track[:, 0], track[:, 1], color="tab:purple", lw=0.8)
        ax.annotate(str(oid), c, color="tab:purple", ha="center", va="center", fontsize=7)
    if series.odom_xy:
        xy = np.array(series.odom_xy)
        ax.plot(xy[:, 0], xy[:, 1], "b-", lw=1.2, label="vehicle")
    ax.set_aspect("equal")
    ax.set_xlabel("x east [m]")
    ax.set_ylabel("y north [m]")
    ax.set_title(f"{scene.name + ': ' if scene else ''}sonar returns, true and estimated obstacles "
                 f"({len(series.est_track)} track ids)")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.savefig(png, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return png


def plot_fleet(bag: Path, png: Path, scene=None, vehicles: list[str] | None = None) -> Path:
    """Every vehicle of a fleet bag in one plot: its path (``/<name>/odom``), start and end, its plans
    (``/<name>/plan``), and the scene's obstacles as the first vehicle saw them (``/<name>/obstacles``,
    the other vehicles' own circles left out). Raises BagUnreadable without any vehicle's odometry."""
    from auv_core.fleet import is_vehicle_obstacle

    names = vehicles or bag_vehicles(bag)
    series = {name: _Series() for name in names}
    wanted = [f"/{n}/{leaf}" for n in names for leaf in ("odom", "plan")] + [f"/{names[0]}/obstacles"]
    for topic, _t, msg in bag_io.iter_messages(bag, wanted):
        name, _, leaf = topic[1:].partition("/")
        series[name].add(f"/{leaf}", msg)
    drawn = {n: s for n, s in series.items() if s.odom_xy}
    if not drawn:
        raise BagUnreadable(f"{bag}: no readable odometry of the vehicles {names}")
    png.parent.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(7, 6))
    obstacles = series[names[0]]
    for oid, (c0, r0) in obstacles.first.items():
        if is_vehicle_obstacle(oid):
            continue
        c1, r1 = obstacles.last[oid]
        centers = np.array(obstacles.track[oid])
        ax.add_patch(plt.Circle(c0, r0, fill=False, color="k", ls=":", lw=1))
        ax.add_patch(plt.Circle(c1, r1, color="tab:green", alpha=0.5))
        ax.plot(centers[:, 0], centers[:, 1], color="tab:green", lw=1)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for k, (name, s) in enumerate(drawn.items()):
        colour = colours[k % len(colours)]
        for poses in s.paths:
            ax.plot(poses[:, 0], poses[:, 1], "--", color=colour, lw=0.6, alpha=0.5)
        xy = np.array(s.odom_xy)
        ax.plot(xy[:, 0], xy[:, 1], "-", color=colour, lw=1.6, label=f"{name} ({len(s.paths)} plans)")
        ax.plot(*xy[0], "^", color=colour, ms=9)
        ax.plot(*xy[-1], "o", color=colour, ms=7)
    if scene is not None:
        for v in scene.fleet:
            ax.plot(v.target[0], v.target[1], "kx", ms=8)
    ax.set_aspect("equal")
    ax.set_xlabel("x east [m]")
    ax.set_ylabel("y north [m]")
    ax.set_title(f"{scene.name if scene else bag.name}: {len(drawn)} vehicles (^ start, o end, x target)")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.savefig(png, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return png


def _plot_water(series: _Series, png: Path) -> Path:
    """The current (ENU, m/s) and the tracker's disturbance estimate (body FLU) over time."""
    rows = 1 + (3 if series.estimate else 0)
    fig, axes = plt.subplots(rows, 1, figsize=(8, 2.2 * rows), sharex=True, squeeze=False)
    ax = axes[0, 0]
    if series.current:
        t, c = np.array(series.current_t), np.array(series.current)
        ax.plot(t, c[:, 0], label="v_c,x (east)")
        ax.plot(t, c[:, 1], label="v_c,y (north)")
        ax.plot(t, np.hypot(c[:, 0], c[:, 1]), "k--", lw=1, label="speed")
        ax.legend(fontsize=8, loc="best")
    ax.set_ylabel("current [m/s]")
    ax.set_title("ocean current (world ENU, the plant's truth)")
    ax.grid(alpha=0.3)
    if series.estimate:
        t, d = np.array(series.estimate_t), np.array(series.estimate)
        for k, label in enumerate(["d̂_u [N]", "d̂_v [N]", "d̂_r [N m]"]):
            a = axes[k + 1, 0]
            a.plot(t, d[:, k], color="tab:purple", lw=1)
            a.set_ylabel(label)
            a.grid(alpha=0.3)
        axes[1, 0].set_title("tracker's disturbance estimate (body FLU)")
    axes[-1, 0].set_xlabel("time [s]")
    fig.savefig(png, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return png


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="plot a recorded auv-mpc mission")
    ap.add_argument("bag", type=Path)
    ap.add_argument("--out", type=Path, help="directory for the PNGs (default: next to the bag)")
    args = ap.parse_args(argv)
    try:
        pngs = plot_mission(args.bag, args.out or args.bag.parent)
    except BagUnreadable as err:
        print(f"plot_bag: {err}", file=sys.stderr)
        return 2
    for png in pngs:
        print(png)
    return 0


if __name__ == "__main__":
    sys.exit(main())
