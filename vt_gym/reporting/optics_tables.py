"""The docs' ``digit-optics`` tables, from the committed bench file docs/digit/optics_measurements.json
(``vt-gym bench optics``, vt_gym.bench.optics_bench)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any


def markdown(data: dict[str, Any]) -> str:
    models = data["models"]
    first = next(iter(models.values()))
    lines = ["| optics | " + " | ".join(f"saturated, {c}" for c in first["saturated_percent"]) + " |",
             "|---|" + "---|" * len(first["saturated_percent"])]
    lines += [f"| {n} | " + " | ".join(f"{v:.1f} %" for v in m["saturated_percent"].values()) + " |"
              for n, m in models.items()]
    lines += ["", "| optics | ridge contrast (levels) at press depth " +
              " | ".join(first["ridge_contrast_levels"]) + " |", "|---|" + "---|" * len(first["ridge_contrast_levels"])]
    lines += [f"| {n} | " + " | ".join(f"{v:.1f}" for v in m["ridge_contrast_levels"].values()) + " |"
              for n, m in models.items()]
    lines += ["", "| optics | " + " | ".join(f"ms/frame, {c}" for c in first["ms_per_frame"]) + " |",
              "|---|" + "---|" * len(first["ms_per_frame"])]
    lines += [f"| {n} | " + " | ".join(f"{v:.2f}" for v in m["ms_per_frame"].values()) + " |"
              for n, m in models.items()]
    return "\n".join(lines) + "\n"


def docs_block(root: Path) -> str:
    """The docs' ``digit-optics`` block, from the committed bench file docs/digit/optics_measurements.json."""
    return markdown(json.loads((root / "docs" / "digit" / "optics_measurements.json").read_text())["rows"][0])
