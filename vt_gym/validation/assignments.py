"""``key=value`` command-line assignments (``--set``, ``--policy-set``, ``--hp``, ``--env-kwarg``) as a dict: one
parser for the CLI and the ``python -m`` tools."""

from __future__ import annotations

import json
import math
from typing import Any


def parse_assignments(items: list[str] | None, option: str = "--set") -> dict[str, Any]:
    """``["key=value", ...]`` -> dict; values are JSON when they parse (numbers, true/false, lists), else strings."""
    out: dict[str, Any] = {}
    for item in items or []:
        key, sep, text = item.partition("=")
        if not sep or not key.strip():
            raise SystemExit(f"vt-gym: error: {option} expects key=value, got {item!r}")
        try:
            value = json.loads(text)
        except json.JSONDecodeError:
            value = {"True": True, "False": False, "None": None, "inf": math.inf}.get(text, text)
        out[key.strip()] = value
    return out
