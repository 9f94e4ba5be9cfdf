"""A lock-step simulator's step published again while its command is awaited (the simulator nodes).

A lock-step simulator publishes step k once and waits for the command stamped k. DDS delivers a
reliable message to every reader the writer has matched, but matching is two-sided and asynchronous:
a reader that has not yet matched the writer when step k goes out drops it, and a volatile reader is
not sent it again once it does. At step 0, right after the nodes come up, that happened in this
project's CI (the tracker's odometry reader, once in a run of some forty missions), and the run then
waited for a command that could not come until ``startup_timeout_s`` ended it.

:class:`StepResend` keeps the step's messages and, while no command has come, publishes them again,
byte for byte, every ``after_s`` of wall time. A reader that missed them takes them as new; one that
had them sees a repeat of its last message, which its Inbox counts and does not deliver again
(``inbox`` module doc). The tracker answers a repeat of an odometry it has answered with the same
wrench, so a command lost on its way back is covered too.

Step 0 is the step a late reader can miss, and it goes out again sooner (``first_after_s``, the
simulators' ``step0_resend_after_s``, 0.25 s): its own work takes ~20 ms here (the planner's first
guide search and solve, the tracker's first warm start), and with ``after_s`` alone a lost step 0
made start-up 2 s longer (twice in ~110 missions, docs/PERFORMANCE.md).
"""

from __future__ import annotations

import math
from typing import Any, Protocol


class _Publisher(Protocol):
    def publish(self, msg: Any) -> None: ...


def _check_wait(name: str, value: object) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0.0):
        raise ValueError(f"{name} must be >= 0 and finite, got {value!r}")


class StepResend:
    """The messages of the step being awaited, and when to publish them again.

    ``after_s``: wall s without the step's command before its messages go out again, and again each
    ``after_s`` after that (0: never). ``first_after_s``: the same wait before the first resend of the
    first step published (step 0), then ``after_s`` again (None: ``after_s``). ``sent``: times the
    current step went out again; ``count``: messages published again so far; ``steps``: steps that
    needed it.
    """

    def __init__(self, after_s: float, first_after_s: float | None = None):
        _check_wait("resend_after_s", after_s)
        if first_after_s is not None:
            _check_wait("step0_resend_after_s", first_after_s)
        self.after_s = float(after_s)
        self.first_after_s = self.after_s if first_after_s is None else float(first_after_s)
        self._messages: list[tuple[_Publisher, Any]] = []
        self._wait = self.first_after_s  # before the current step's first resend [s]
        self._since = 0.0
        self.sent = 0
        self.count = 0
        self.steps = 0

    def publish(self, messages: list[tuple[_Publisher, Any]], now: float) -> None:
        """Publish a new step's ``(publisher, message)`` pairs in order and keep them (``now``: steady
        clock [s])."""
        for publisher, msg in messages:
            publisher.publish(msg)
        self._wait = self.first_after_s if not self._messages else self.after_s
        self._messages, self._since, self.sent = messages, now, 0

    def due(self, now: float) -> bool:
        """Publish the step's messages again if ``after_s`` more has passed without its command
        (``now``: steady clock [s]); whether they went out."""
        if self.after_s <= 0.0 or not self._messages:
            return False
        if now - self._since < self._wait + self.after_s * self.sent:
            return False
        for publisher, msg in self._messages:
            publisher.publish(msg)
        self.steps += self.sent == 0
        self.sent += 1
        self.count += len(self._messages)
        return True
