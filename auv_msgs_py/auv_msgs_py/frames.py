"""The frame ids a node publishes in and checks its inputs against: settings, not constants.

``FrameParams`` (ROS parameters ``world_frame``, ``body_frame``, ``frame_prefix``,
``frames_follow_namespace``, ``world_frame_shared``, all read-only) resolve to a :class:`Frames` pair:

    prefix = (namespace without the leading "/" + "/" if frames_follow_namespace) + frame_prefix
    body   = prefix + body_frame
    world  = world_frame if world_frame_shared else prefix + world_frame

So ``__ns:=/falcon`` with ``frames_follow_namespace:=true`` and ``world_frame:=odom`` gives
``falcon/odom`` → ``falcon/base_link``; with ``world_frame_shared:=true`` and ``world_frame:=map``, every
vehicle's ``<ns>/base_link`` hangs off one shared ``map``. The defaults (``map``, ``base_link``, no
prefix) are the suite's frames of today (topics.WORLD_FRAME, topics.BODY_FRAME): nothing changes until
a node uses other settings. World frame ENU, body frame FLU (REP-103/105).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from .params import ParameterError, declare_dataclass
from .topics import BODY_FRAME, WORLD_FRAME

#: A frame id tf2 accepts: no leading "/", no whitespace; letters, digits, "_", "-", "." and "/".
FRAME_ID = re.compile(r"^[A-Za-z0-9_.\-]+(/[A-Za-z0-9_.\-]+)*$")
#: Longest frame id accepted [characters].
MAX_FRAME_ID = 256
#: The frame parameters, all read-only (a frame cannot change under a running stack).
FRAME_PARAMETERS = ("world_frame", "body_frame", "frame_prefix", "frames_follow_namespace",
                    "world_frame_shared")


def _check_frame_id(name: str, value: object, *, allow_empty: bool = False) -> str:
    if not isinstance(value, str):
        raise ValueError(f"FrameParams.{name} must be a string, got {value!r}")
    if allow_empty and value == "":
        return value
    if len(value) > MAX_FRAME_ID or not FRAME_ID.match(value):
        raise ValueError(f"FrameParams.{name} must be a tf2 frame id (letters, digits, '_', '-', '.', "
                         f"'/'-separated, no leading '/', at most {MAX_FRAME_ID} characters), got {value!r}")
    return value


@dataclass(frozen=True)
class FrameParams:
    """Frame settings (module docstring for how they combine).

    - ``world_frame``: the world frame id (ENU), default ``map``; e.g. ``odom``.
    - ``body_frame``: the vehicle's body frame id (FLU), default ``base_link``.
    - ``frame_prefix``: prepended to the frames (e.g. ``falcon/``; "" none).
    - ``frames_follow_namespace``: the node's namespace (``/falcon`` → ``falcon/``) goes before
      ``frame_prefix``.
    - ``world_frame_shared``: the world frame is not prefixed (one ``map`` for every vehicle).
    """

    world_frame: str = WORLD_FRAME
    body_frame: str = BODY_FRAME
    frame_prefix: str = ""
    frames_follow_namespace: bool = False
    world_frame_shared: bool = False

    def __post_init__(self) -> None:
        _check_frame_id("world_frame", self.world_frame)
        _check_frame_id("body_frame", self.body_frame)
        prefix = _check_frame_id("frame_prefix", self.frame_prefix.rstrip("/") if isinstance(
            self.frame_prefix, str) else self.frame_prefix, allow_empty=True)
        object.__setattr__(self, "frame_prefix", f"{prefix}/" if prefix else "")
        for name in ("frames_follow_namespace", "world_frame_shared"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"FrameParams.{name} must be true or false, got {getattr(self, name)!r}")

    def resolve(self, namespace: str = "/") -> Frames:
        """The frame ids for a node in ``namespace`` (e.g. ``/falcon``)."""
        ns = namespace.strip("/")
        prefix = (f"{ns}/" if ns and self.frames_follow_namespace else "") + self.frame_prefix
        body = prefix + self.body_frame
        world = self.world_frame if self.world_frame_shared else prefix + self.world_frame
        if world == body:
            raise ValueError(f"FrameParams: world frame and body frame are both {world!r}")
        return Frames(world=world, body=body)


@dataclass(frozen=True)
class Frames:
    """The resolved frame ids: ``world`` (ENU, the header.frame_id of odometry, paths, obstacles,
    goals) and ``body`` (FLU, odometry's child_frame_id, the wrench's frame)."""

    world: str = WORLD_FRAME
    body: str = BODY_FRAME


#: The suite's frames of today.
DEFAULT_FRAMES = Frames()


def declare_frames(node) -> Frames:
    """Declare the frame parameters on ``node`` (read-only) and return its resolved frames; a bad
    value raises ``params.ParameterError`` naming it."""
    params = declare_dataclass(node, FrameParams, read_only=FRAME_PARAMETERS)
    try:
        return params.resolve(node.get_namespace())
    except ValueError as err:
        raise ParameterError(f"invalid parameters (FrameParams): {err}") from None
