"""Plan sharing in a fleet (docs/FLEETS.md): the other vehicles' plans, heard and judged.

A planner with ``plan_sharing.enabled`` subscribes to ``/<other>/plan`` of every other vehicle of
``fleet.vehicles`` (the scene's vehicle names, in order, comma-separated; its own is its namespace), each
through an ``Inbox`` (size bound, stamp window, one source, rejections counted in its input status).
:meth:`PeerPlans.refine` replaces each other vehicle's obstacle (id ``VEHICLE_OBSTACLE_ID_BASE + i``, as
the fleet simulator publishes it at constant velocity) by ``auv_core.fleet.vehicle_obstacle``'s
prediction along that vehicle's last plan — or leaves it at constant velocity when the plan is stale,
over, disagrees with where the vehicle is seen (a forged plan), bends too much, or none was heard.
"""

from __future__ import annotations

import re
from collections import Counter
from dataclasses import dataclass
from functools import partial
from typing import Any

from nav_msgs.msg import Path

from auv_core.fleet import PlanSharingParams, vehicle_obstacle, vehicle_obstacle_id
from auv_core.obstacles import ObstacleState

from . import conversions as cv
from . import topics
from .inbox import HEADER_MAX_BYTES, PER_POSE_MAX_BYTES, path_pose_count
from .params import declare_dataclass

_NAME = re.compile(r"^[a-z][a-z0-9_]{0,31}$")
#: A peer plan with more poses is rejected before it is read (flood bound).
MAX_PEER_PLAN_POSES = 1000


@dataclass(frozen=True)
class FleetParams:
    """``vehicles``: the fleet's vehicle names in scene order, comma-separated ("" : no fleet); a vehicle's
    index in it gives its obstacle id. Names as in the scene format ([a-z][a-z0-9_]*)."""

    vehicles: str = ""

    def __post_init__(self) -> None:
        for name in self.names:
            if not _NAME.match(name):
                raise ValueError(f"fleet.vehicles: {name!r} is not a vehicle name ([a-z][a-z0-9_]*)")
        if len(set(self.names)) != len(self.names):
            raise ValueError(f"fleet.vehicles names a vehicle twice: {self.vehicles!r}")

    @property
    def names(self) -> list[str]:
        return [n.strip() for n in self.vehicles.split(",") if n.strip()]


class PeerPlans:
    """The other vehicles' plans for one planner node (module docstring)."""

    def __init__(self, node, inputs, world_frame: str, limits) -> None:
        self.sharing = declare_dataclass(node, PlanSharingParams, prefix="plan_sharing.", read_only=("*",))
        fleet = declare_dataclass(node, FleetParams, prefix="fleet.", read_only=("*",))
        own = node.get_namespace().strip("/").rpartition("/")[2]
        self.inboxes: dict[int, Any] = {}  # vehicle index -> its plan Inbox
        self.used: Counter[str] = Counter()
        if not self.sharing.enabled:
            return
        for i, name in enumerate(fleet.names):
            if name == own:
                continue
            self.inboxes[i] = inputs.inbox(
                Path, f"/{name}/{topics.PLAN}",
                partial(cv.plan_from_path_msg, world_frame=world_frame, limits=limits),
                topics.INPUT_QOS, name=f"peer_plan.{name}", ordered=False,
                count=("poses", "max_peer_plan_poses", path_pose_count, MAX_PEER_PLAN_POSES),
                max_bytes=HEADER_MAX_BYTES + MAX_PEER_PLAN_POSES * PER_POSE_MAX_BYTES)

    def refine(self, t: float, obstacles: list[ObstacleState], horizon: float) -> list[ObstacleState]:
        """``obstacles`` with each other vehicle predicted along its plan where that plan passes."""
        if not self.inboxes:
            return obstacles
        by_id = {vehicle_obstacle_id(i): i for i in self.inboxes}
        out = []
        for ob in obstacles:
            index = by_id.get(ob.id)
            if index is None:
                out.append(ob)
                continue
            refined, how = vehicle_obstacle(index, t, ob.center, ob.velocity, ob.radius,
                                            self.inboxes[index].value, horizon, self.sharing)
            self.used[how] += 1
            out.append(refined)
        return out

    def values(self) -> dict[str, str]:
        """For the planner's diagnostics: how the others were predicted so far (PRED_* → count)."""
        return {"peer_predictions": ",".join(f"{k}={v}" for k, v in sorted(self.used.items()))} \
            if self.inboxes else {}
