"""Validated subscriptions: what every node does with what arrives (DEVELOPERS.md, issue 6).

An ``Inbox`` converts each message with a ``conversions`` function; a message that is rejected
(non-finite numbers, wrong or empty frame, zero-norm quaternion, stamps going backwards or
duplicated, ...) is dropped with one rate-limited warning naming the topic, field and value, and
counted. The last good value stays available, with the time it arrived.
"""

from __future__ import annotations

import math
import time
from collections import Counter
from collections.abc import Callable

from .conversions import MessageRejected, time_to_sec

WARN_PERIOD_S = 5.0  # at most one warning per topic and field in this many seconds


class Inbox:
    """A subscription that only ever hands out validated values."""

    def __init__(
        self,
        node,
        msg_type,
        topic: str,
        convert: Callable,
        qos,
        on_value: Callable | None = None,
        stamp_of: Callable | None = lambda msg: msg.header.stamp,
    ):
        self._node = node
        self.topic = topic
        self._convert = convert
        self._on_value = on_value
        self._stamp_of = stamp_of
        self.value = None
        self.stamp: float | None = None  # header stamp of the last good message [s]
        self.received_at: float | None = None  # node clock time it arrived [s]
        self.received_wall: float | None = None  # steady clock time it arrived [s]
        self.accepted = 0
        self.rejections: Counter = Counter()  # field -> count
        self._warned_at: dict[str, float] = {}
        self.subscription = node.create_subscription(msg_type, topic, self._callback, qos)

    @property
    def rejected(self) -> int:
        return sum(self.rejections.values())

    def _callback(self, msg):
        try:
            stamp = None
            raw_stamp = self._stamp_of(msg) if self._stamp_of is not None else None
            if raw_stamp is not None:
                stamp = time_to_sec(raw_stamp)
                if self.stamp is not None and stamp <= self.stamp:
                    word = "duplicated" if stamp == self.stamp else "going backwards"
                    raise MessageRejected(
                        "header.stamp", stamp, f"stamp {word} (last good {self.stamp:.9f})"
                    )
            value = self._convert(msg)
        except MessageRejected as err:
            self._reject(err)
            return
        except (AttributeError, TypeError, ValueError, IndexError) as err:
            # A malformed message must never take the node down: count it like any rejection.
            self._reject(MessageRejected("<message>", type(err).__name__, str(err)))
            return
        self.value = value
        if stamp is not None:
            self.stamp = stamp
        self.received_at = self._node.get_clock().now().nanoseconds * 1e-9
        self.received_wall = time.monotonic()
        self.accepted += 1
        if self._on_value is not None:
            self._on_value(value)

    def _reject(self, err: MessageRejected):
        self.rejections[err.field] += 1
        # Rate-limited per field (rclpy's own throttle is per call site, so one bad field would
        # hide every other): the first of each field at once, then at most one per WARN_PERIOD_S.
        now = time.monotonic()
        if now - self._warned_at.get(err.field, -math.inf) >= WARN_PERIOD_S:
            self._warned_at[err.field] = now
            self._node.get_logger().warning(
                f"rejected message on {self._node.resolve_topic_name(self.topic)}: {err} "
                f"({self.rejections[err.field]} so far for this field)"
            )

    def reset_stamp(self):
        """Forget the last stamp (e.g. when sim time restarts) so the next message is accepted."""
        self.stamp = None
