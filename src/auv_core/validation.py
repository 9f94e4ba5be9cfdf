"""Checks shared by every parameter dataclass: each error names the field and the bad value.

Every magnitude check takes an optional upper ``maximum`` (``require_positive(name, v, maximum=1e6)``):
a parameter must be finite *and* sane, so ``N: 1e6`` or ``tau_max: 1e300`` is refused at construction
instead of hanging a solver build or poisoning a plant. Values are echoed shortened (a 400-digit
integer is not printed whole)."""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any


def shorten(value: Any, limit: int = 60) -> str:
    """``repr(value)`` of at most ``limit`` characters, for error messages."""
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) >= 10**limit:
        digits = str(value)
        return f"{digits[:12]}... (an integer of {len(digits.lstrip('-'))} digits)"
    text = repr(value)
    return text if len(text) <= limit else f"{text[:limit]}... ({len(text)} characters)"


def require_finite(name: str, value: Any, *, maximum: float | None = None) -> float:
    """Return ``value`` as a float, or raise naming ``name`` if it is not a finite number (or, with
    ``maximum``, if its magnitude exceeds it)."""
    if isinstance(value, bool):
        raise ValueError(f"{name} must be a number, got {value!r}")
    try:
        number = float(value)
    except OverflowError:
        raise ValueError(f"{name} is too large, got {shorten(value)}") from None
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {shorten(value)}") from None
    if not math.isfinite(number):
        raise ValueError(f"{name} must be finite, got {shorten(value)}")
    if maximum is not None and abs(number) > maximum:
        raise ValueError(f"{name} must be within ±{maximum:g}, got {shorten(value)}")
    return number


def require_at_most(name: str, number: float, maximum: float) -> float:
    """Return ``number`` unless it exceeds ``maximum`` (raise naming ``name``)."""
    if number > maximum:
        raise ValueError(f"{name} must be <= {maximum:g}, got {shorten(number)}")
    return number


def require_positive(name: str, value: Any, *, maximum: float | None = None) -> float:
    """Return ``value`` as a float, or raise naming ``name`` unless it is finite, > 0 (and <= maximum)."""
    number = require_finite(name, value)
    if number <= 0.0:
        raise ValueError(f"{name} must be > 0, got {shorten(value)}")
    return number if maximum is None else require_at_most(name, number, maximum)


def require_non_negative(name: str, value: Any, *, maximum: float | None = None) -> float:
    """Return ``value`` as a float, or raise naming ``name`` unless it is finite, >= 0 (and <= maximum)."""
    number = require_finite(name, value)
    if number < 0.0:
        raise ValueError(f"{name} must be >= 0, got {shorten(value)}")
    return number if maximum is None else require_at_most(name, number, maximum)


def require_in_range(name: str, value: Any, low: float, high: float) -> float:
    """Return ``value`` as a float, or raise naming ``name`` unless it is finite and in [low, high]."""
    number = require_finite(name, value)
    if not low <= number <= high:
        raise ValueError(f"{name} must be in [{low:g}, {high:g}], got {shorten(value)}")
    return number


def require_vector(name: str, value: Any, length: int, *, positive: bool = False,
                   maximum: float | None = None) -> tuple[float, ...]:
    """Return ``value`` as a tuple of ``length`` finite floats (each > 0 if ``positive``; each of
    magnitude <= ``maximum`` if given)."""
    if isinstance(value, (str, bytes)) or not isinstance(value, Iterable):
        raise ValueError(f"{name} must be a list of {length} numbers, got {shorten(value)}")
    items = list(value)
    if len(items) != length:
        raise ValueError(f"{name} must have {length} elements, got {len(items)}: {shorten(value)}")
    if positive:
        return tuple(require_positive(f"{name}[{i}]", item, maximum=maximum) for i, item in enumerate(items))
    return tuple(require_finite(f"{name}[{i}]", item, maximum=maximum) for i, item in enumerate(items))


def require_int_at_least(name: str, value: Any, minimum: int, maximum: int | None = None) -> int:
    """Return ``value`` as an int, or raise naming ``name`` unless it is an integer >= minimum (and
    <= maximum when given)."""
    if isinstance(value, bool) or not isinstance(value, (int,)) and not (
        isinstance(value, float) and value.is_integer()
    ):
        raise ValueError(f"{name} must be an integer, got {shorten(value)}")
    if int(value) < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {shorten(value)}")
    if maximum is not None and int(value) > maximum:
        raise ValueError(f"{name} must be <= {maximum}, got {shorten(value)}")
    return int(value)
