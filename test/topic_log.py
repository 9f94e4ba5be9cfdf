"""Test support shared by the DDS tests that watch topics: what a subscription received, and a wait
for a condition on it (a condition variable, never a sleep)."""

from __future__ import annotations

import threading

WAIT_S = 60.0  # [s] a wait that fails only when the event does not come


class Seen:
    """Messages received on one topic, with a wait for a condition on them."""

    def __init__(self):
        self.items: list = []
        self._cv = threading.Condition()

    def __call__(self, msg):
        with self._cv:
            self.items.append(msg)
            self._cv.notify_all()

    def mark(self) -> int:
        with self._cv:
            return len(self.items)

    def since(self, mark: int) -> list:
        with self._cv:
            return list(self.items[mark:])

    def wait_for(self, predicate, timeout=WAIT_S, since: int | None = None):
        """The first message received after ``since`` (a ``mark()``; default: from now on) for which
        ``predicate`` holds, or None after ``timeout`` [s]."""
        with self._cv:
            start = len(self.items) if since is None else since
            found: list = []

            def check():
                found[:] = [m for m in self.items[start:] if predicate(m)]
                return bool(found)

            return found[0] if self._cv.wait_for(check, timeout) else None


class Capture(list):
    """Stands in for a node's publisher of ``msg_type`` in a node built in the test's process: keeps
    what is published as a subscriber gets it (the nodes publish their per-step messages as serialized
    bytes, auv_msgs_py.wire: those are deserialized)."""

    def __init__(self, msg_type):
        super().__init__()
        self.msg_type = msg_type

    def publish(self, msg):
        from rclpy.serialization import deserialize_message

        self.append(deserialize_message(msg, self.msg_type) if isinstance(msg, bytes) else msg)
