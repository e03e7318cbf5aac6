"""Markdown table of the committed held-fruit drift (benchmarks/drift.json, ``vt-gym bench drift``).

One row per configuration and fruit: the pads' contact points when the hold starts, and the fruit's drift in the
hand's frame held still and carried up at 1 mm/s (vt_gym.bench.held_drift).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from vt_gym.reporting.data import read_json, short_task

DRIFT_FILE = "benchmarks/drift.json"


def _phase(row: dict[str, Any], name: str) -> str:
    phase = row.get("phases", {}).get(name)
    if phase is None:
        return "-"
    return f"{1e3 * phase['speed_m_s']:.3f}" + ("" if phase["held"] else " (dropped)")


def drift_markdown(data: dict[str, Any]) -> str:
    lines = ["| configuration | fruit | detached after [s] | contact points per pad | drift held still [mm/s] | "
             "drift carried [mm/s] |", "|---|---|---|---|---|---|"]
    for r in data["rows"]:
        if not r["detached"]:
            lines.append(f"| {r['label']} | {short_task(r['env_id'])} | not detached ({r['end']}) | - | - | - |")
            continue
        points = " / ".join(str(n) for n in r["pad_contact_points"])
        lines.append(f"| {r['label']} | {short_task(r['env_id'])} | {r['pull_s']:.1f} | {points} "
                     f"| {_phase(r, 'still')} | {_phase(r, 'carried')} |")
    return "\n".join(lines)


def held_drift(root: Path) -> str:
    """The docs block ``held-drift``."""
    data = read_json(root / DRIFT_FILE)
    w = data["workload"]
    return "\n".join([drift_markdown(data), "", f"Seed {data['rows'][0]['seed']}; the paper's controller detaches the "
                      f"fruit, then the hand holds it {w['hold_s']:g} s and carries it up {w['carry_s']:g} s at "
                      f"{1e3 * w['carry_speed_m_s']:g} mm/s; drift = the least-squares slope of the fruit's node "
                      f"centroid in the hand's frame over each phase. `{data['command']}`, {data['date_utc'][:10]}."])
