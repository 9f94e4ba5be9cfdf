"""Plots of a recorded mission, like the paper's Fig. 11-12: scene and paths, inputs over time.

    scripts/ros_env.sh .venv/bin/python scripts/plot_bag.py out/mission/bag [--out DIR]

Works on any bag with the suite's topics (odom, obstacles, plan, cmd_wrench): the scene is read
from the recorded obstacle markers, so no scene file is needed.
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


def _series(msgs, topic, convert):
    out = []
    for _, m in msgs.get(topic, []):
        try:
            out.append(convert(m))
        except cv.MessageRejected:
            continue  # a rejected message in the bag is not part of the run
    return out


def plot_mission(bag: Path, out_dir: Path, scene=None) -> list[Path]:
    """Write path.png and inputs.png for ``bag`` into ``out_dir``; return their paths."""
    msgs = bag_io.read_bag(bag)
    out_dir.mkdir(parents=True, exist_ok=True)
    odom = _series(msgs, "/odom", lambda m: (cv.time_to_sec(m.header.stamp), cv.state_from_odometry(m)))
    obstacles = _series(msgs, "/obstacles", lambda m: cv.obstacles_from_markers(m))
    paths = _series(msgs, "/plan", lambda m: cv.path_poses_from_msg(m))
    wrench = _series(msgs, "/cmd_wrench", lambda m: (cv.time_to_sec(m.header.stamp), cv.tau_from_wrench(m)))

    fig, ax = plt.subplots(figsize=(7, 6))
    traces: dict[int, list] = {}
    for snapshot in obstacles:
        for ob in snapshot:
            traces.setdefault(ob.id, []).append((ob.center, ob.radius))
    for oid, trace in traces.items():
        centers = np.array([c for c, _ in trace])
        (c0, r0), (c1, r1) = trace[0], trace[-1]
        ax.add_patch(plt.Circle(c0, r0, fill=False, color="k", ls=":", lw=1))
        ax.add_patch(plt.Circle(c1, r1, color="tab:green", alpha=0.5))
        ax.plot(centers[:, 0], centers[:, 1], color="tab:green", lw=1)
        ax.annotate(str(oid), c1, ha="center", va="center", fontsize=8)
    for i, (_, poses) in enumerate(paths):
        label = "planned (each solve)" if i == 0 else None
        ax.plot(poses[:, 0], poses[:, 1], "r--", lw=1.0, zorder=3, label=label)
    if odom:
        xy = np.array([x[:2] for _, x in odom])
        ax.plot(xy[:, 0], xy[:, 1], "b-", lw=1.6, label="vehicle")
        ax.plot(*xy[0], "r^", ms=9, label="start")
    if scene is not None:
        ax.plot(scene.target[0], scene.target[1], "g^", ms=10, label="target")
    ax.set_aspect("equal")
    ax.set_xlabel("x east [m]")
    ax.set_ylabel("y north [m]")
    ax.set_title(f"{scene.name if scene else bag.name}: {len(paths)} planned segments")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    path_png = out_dir / "path.png"
    fig.savefig(path_png, dpi=120, bbox_inches="tight")
    plt.close(fig)

    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    if wrench:
        t = np.array([w[0] for w in wrench])
        tau = np.array([w[1] for w in wrench])
        for k, (ax, label) in enumerate(zip(axes, ["τ_u [N]", "τ_v [N]", "τ_r [N m]"], strict=True)):
            ax.step(t, tau[:, k], where="post", lw=1)
            ax.set_ylabel(label)
            ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    axes[0].set_title("tracker inputs (body frame)")
    inputs_png = out_dir / "inputs.png"
    fig.savefig(inputs_png, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return [path_png, inputs_png]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="plot a recorded auv-mpc mission")
    ap.add_argument("bag", type=Path)
    ap.add_argument("--out", type=Path, help="directory for the PNGs (default: next to the bag)")
    args = ap.parse_args(argv)
    if not (args.bag / "metadata.yaml").exists():
        print(f"plot_bag: {args.bag} is not a rosbag2 directory (no metadata.yaml)", file=sys.stderr)
        return 2
    for png in plot_mission(args.bag, args.out or args.bag.parent):
        print(png)
    return 0


if __name__ == "__main__":
    sys.exit(main())
