"""Validation helpers so bad input fails early with a message naming the parameter and what is allowed."""

from __future__ import annotations

import dataclasses
import math
from typing import Any, TypeVar

T = TypeVar("T")


def check_range(
    name: str, value: Any, low: float, high: float, *, low_open: bool = False, integer: bool = False
) -> float:
    """Return ``value`` as float if ``low <= value <= high`` (``low < value`` if low_open), else raise ValueError.

    ``value`` must be a real number (not a bool, not NaN); ``integer``: also a whole number.
    """
    kind = "an integer" if integer else "a number"
    bracket = "(" if low_open else "["
    allowed = f"{name} must be {kind} in {bracket}{low:g}, {high:g}], got {value!r}"
    if isinstance(value, bool):
        raise ValueError(allowed)
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(allowed) from None
    below = number <= low if low_open else number < low
    if math.isnan(number) or below or number > high or (integer and not number.is_integer()):
        raise ValueError(allowed)
    return number


def check_positive(name: str, value: float) -> float:
    return check_range(name, value, 0.0, math.inf, low_open=True)


def build_dataclass(cls: type[T], values: dict[str, Any], what: str) -> T:
    """``cls(**values)`` with an error listing the allowed keys when one is unknown."""
    allowed = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(values) - allowed)
    if unknown:
        raise TypeError(f"unknown {what} parameter(s) {unknown}; allowed: {sorted(allowed)}")
    return cls(**values)
