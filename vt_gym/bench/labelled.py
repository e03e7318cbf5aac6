"""Bench files that hold several labelled configurations: a new run replaces the rows of its own label only."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any


def merge_labelled(new: list[dict[str, Any]], label: str, out: Path | None) -> tuple[list[dict[str, Any]], list[str]]:
    """(rows, labels): the rows of ``out`` (if it exists) with those labelled ``label`` replaced by ``new``, in the
    order the labels first appeared; ``label`` goes last if it is new."""
    old = json.loads(out.read_text())["rows"] if out is not None and out.exists() else []
    labels = list(dict.fromkeys([*(r["label"] for r in old), label]))
    rows = [r for name in labels for r in (new if name == label else [r for r in old if r["label"] == name])]
    return rows, labels
