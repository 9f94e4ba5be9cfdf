"""Checks shared by every parameter dataclass: each error names the field and the bad value."""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any


def require_finite(name: str, value: Any) -> float:
    """Return ``value`` as a float, or raise naming ``name`` if it is not a finite number."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(number):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return number


def require_positive(name: str, value: Any) -> float:
    """Return ``value`` as a float, or raise naming ``name`` unless it is finite and > 0."""
    number = require_finite(name, value)
    if number <= 0.0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    return number


def require_non_negative(name: str, value: Any) -> float:
    """Return ``value`` as a float, or raise naming ``name`` unless it is finite and >= 0."""
    number = require_finite(name, value)
    if number < 0.0:
        raise ValueError(f"{name} must be >= 0, got {value!r}")
    return number


def require_vector(name: str, value: Any, length: int, *, positive: bool = False) -> tuple[float, ...]:
    """Return ``value`` as a tuple of ``length`` finite floats (each > 0 if ``positive``)."""
    if isinstance(value, (str, bytes)) or not isinstance(value, Iterable):
        raise ValueError(f"{name} must be a list of {length} numbers, got {value!r}")
    items = list(value)
    if len(items) != length:
        raise ValueError(f"{name} must have {length} elements, got {len(items)}: {value!r}")
    check = require_positive if positive else require_finite
    return tuple(check(f"{name}[{i}]", item) for i, item in enumerate(items))


def require_int_at_least(name: str, value: Any, minimum: int) -> int:
    """Return ``value`` as an int, or raise naming ``name`` unless it is an integer >= minimum."""
    if isinstance(value, bool) or not isinstance(value, (int,)) and not (
        isinstance(value, float) and value.is_integer()
    ):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    if int(value) < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value!r}")
    return int(value)
