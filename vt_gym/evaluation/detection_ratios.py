"""The paper's change ratio while a grasp truly slips and while it holds: what a slip threshold has to separate.

A detection threshold tau_d tells slips from a held object only if the held frames' ratios stay below it while the
slips' rise above it. Per task (the report's default point, its seeds pooled), over the controller's MANIPULATE
frames: the change ratio of the frame (the larger of the two sensors', as the controller reacts to either) where the
ground truth says a finger slips, and where neither does. The bound of the controller's raised threshold
(``tau_d_max``, baselines/paper_controller.toml) is read against these (docs/controller.md).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from vt_gym.evaluation.detection_scoring import flags_from_runs
from vt_gym.evaluation.selection import short_name
from vt_gym.policies.paper_controller import ControllerState

RATIO_FIELDS = ("env_id", "episodes", "slipping_frames", "holding_frames", "slipping_max", "slipping_p99",
                "holding_max", "holding_p99")


def frame_ratios(record: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """(ratios of the MANIPULATE frames in which a finger truly slips, ratios of those in which neither does); a
    frame's ratio is the larger of its two sensors' (a sensor without one, before its reference, counts as 0)."""
    s = record["series"]
    n = int(record["steps"])
    ratio = np.array([[0.0 if v is None else float(v) for v in sensor] for sensor in s["ratio"]]).max(axis=0)
    slipping = np.logical_or.reduce([np.array(flags_from_runs(runs, n)) for runs in s["slipping_runs"]])
    active = np.asarray(s["state"]) == int(ControllerState.MANIPULATE)
    return ratio[active & slipping], ratio[active & ~slipping]


def ratio_spread(records: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """One row per task at the default point (first-seen order), its episodes pooled: frames, max and 99th
    percentile of the change ratio while slipping and while holding (NaN where there are no such frames)."""
    by_task: dict[str, list[Mapping[str, Any]]] = {}
    for r in records:
        if r["point"] == "default":
            by_task.setdefault(r["env_id"], []).append(r)
    rows = []
    for env_id, episodes in by_task.items():
        pairs = [frame_ratios(r) for r in episodes]
        slipping = np.concatenate([p[0] for p in pairs])
        holding = np.concatenate([p[1] for p in pairs])
        rows.append({"env_id": env_id, "episodes": len(episodes), "slipping_frames": int(slipping.size),
                     "holding_frames": int(holding.size), **_spread("slipping", slipping),
                     **_spread("holding", holding)})
    return rows


def _spread(name: str, values: np.ndarray) -> dict[str, float]:
    if values.size == 0:
        return {f"{name}_max": math.nan, f"{name}_p99": math.nan}
    return {f"{name}_max": float(values.max()), f"{name}_p99": float(np.percentile(values, 99))}


def write_ratios_csv(path: Path, rows: Sequence[Mapping[str, Any]]) -> None:
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=RATIO_FIELDS)
        writer.writeheader()
        for row in rows:
            writer.writerow({k: (f"{v:.4f}" if isinstance(v, float) and not math.isnan(v) else
                                 ("" if isinstance(v, float) else v)) for k, v in row.items()})


def ratio_markdown(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """The report's table of the change ratio while slipping and while holding."""
    def cell(v: Any) -> str:
        return "-" if v in ("", None) or (isinstance(v, float) and math.isnan(v)) else f"{float(v):.3f}"

    lines = ["| task | episodes | slipping frames | ratio max / p99, slipping | holding frames "
             "| ratio max / p99, holding |", "|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {short_name(r['env_id'])} | {r['episodes']} | {r['slipping_frames']} "
                     f"| {cell(r['slipping_max'])} / {cell(r['slipping_p99'])} | {r['holding_frames']} "
                     f"| {cell(r['holding_max'])} / {cell(r['holding_p99'])} |")
    return lines
