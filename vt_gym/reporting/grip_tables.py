"""Markdown table of the committed grip measurements (benchmarks/grip.json, ``vt-gym bench grip``).

One row per configuration and object: how hard the gripper squeezes it at the end of its command (a move's stroke
or a grasp's force limit), how far apart the two fingers' forces are, and whether the object stayed between them.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from vt_gym.reporting.data import read_json, short_task

GRIP_FILE = "benchmarks/grip.json"


def overlaps_mm(overlaps_m: list[float | None]) -> str:
    """Each pad's mean overlap, left / right, in mm ("-" where the pad touches nothing)."""
    return " / ".join("-" if d is None else f"{1e3 * d:.2f}" for d in overlaps_m)


def _row(r: dict[str, Any]) -> str:
    left, right = r["grip_n"]
    apart = f"x{max(left, right) / min(left, right):.2f}" if min(left, right) > 0 else "-"
    outcome = "held" if r["held"] else "not held"
    if r["damaged"]:
        outcome += ", damaged"
    return (f"| {r['label']} | {short_task(r['env_id'])} | {left:.1f} / {right:.1f} | {apart} | "
            f"{overlaps_mm(r['pad_overlap_m'])} | "
            f"{r['grasp_force_n']:.1f} | {1e3 * r['width_m']:.2f} | {1e3 * r['width_command_m']:.2f} | {outcome} |")


def grip_markdown(data: dict[str, Any]) -> str:
    lines = ["| configuration | object | grip left / right [N] | fingers apart | pad overlap left / right [mm] | "
             "grasp force [N] | width [mm] | width command [mm] | object |", "|---|---|---|---|---|---|---|---|---|"]
    lines += [_row(r) for r in data["rows"]]
    return "\n".join(lines) + "\n"


def grip(root: Path) -> str:
    """The docs block ``grip-force``."""
    return grip_markdown(read_json(root / GRIP_FILE))
