"""Validation helpers so bad input fails early with a message naming the parameter and what is allowed."""

from __future__ import annotations

import dataclasses
import math
from typing import Any, TypeVar

T = TypeVar("T")


def check_range(name: str, value: float, low: float, high: float, *, low_open: bool = False) -> float:
    """Return ``value`` as float if ``low <= value <= high`` (``low < value`` if low_open), else raise ValueError."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number in [{low}, {high}], got {value!r}") from None
    below = number <= low if low_open else number < low
    if math.isnan(number) or below or number > high:
        bracket = "(" if low_open else "["
        raise ValueError(f"{name} must be in {bracket}{low}, {high}], got {value!r}")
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
