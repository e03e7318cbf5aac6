"""The paper's controller with its stop acting after the touch (``touch_stop_latency_s``, opt-in) beside the shipped
instant stop: Table I, and % compression measured from the physical contact (docs/results/table1.md)."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np

from vt_gym.evaluation.paper import load_table1
from vt_gym.reporting.data import read_csv
from vt_gym.reporting.fidelity import COMPRESSION_FACTOR, within_factor
from vt_gym.reporting.results_tables import TABLE1_PAPER, TABLE1_SIM, experiment_label, table1_beside

TOUCH_STOP = "baselines/variants/touch_stop_latency"
TABLE1_TOUCH_STOP = f"{TOUCH_STOP}/summary.csv"
# per subtask: the widths at the physical contact, at the grip (where the policy stopped closing) and at the end
WIDTHS_TOUCH_STOP = f"{TOUCH_STOP}/widths.csv"
WIDTHS_SHIPPED = "baselines/results/widths.csv"  # the shipped run's seven objects, re-run for the contact widths


def table1_touch_stop_latency(root: Path) -> str:
    """Table I with the stop acting 1 s after the touch beside the shipped run (an instant stop) and the paper."""
    return table1_beside(root, TABLE1_TOUCH_STOP, ("1 s", "instant", "paper"),
                         ("stop 1 s after the touch (opt-in)", "instant stop (shipped)"))


def _from_contact_pct(root: Path, widths_csv: str) -> dict[str, float]:
    """Per task, the mean over its subtasks of 100 (contact width - final width) / contact width."""
    per_task: dict[str, list[float]] = defaultdict(list)
    for r in read_csv(root / widths_csv):
        if r["contact_width_m"] and r["final_width_m"]:
            contact, final = float(r["contact_width_m"]), float(r["final_width_m"])
            per_task[r["env_id"]].append(100.0 * (contact - final) / contact)
    return {task: float(np.mean(v)) for task, v in per_task.items()}


def compression_from_contact(root: Path) -> str:
    """% compression of both runs from the physical contact, and from the grip (the env's metric), against the
    paper's (from its tactile touch), with how many objects lie within x1.5."""
    paper = load_table1(root / TABLE1_PAPER)
    # per run: its Table I rows by task (compression from the grip) and its compressions from the contact
    runs = {name: ({r["env_id"]: r for r in read_csv(root / summary)}, _from_contact_pct(root, widths))
            for name, summary, widths in (("1 s", TABLE1_TOUCH_STOP, WIDTHS_TOUCH_STOP),
                                          ("instant", TABLE1_SIM, WIDTHS_SHIPPED))}
    lines = ["| task | from the contact: 1 s / instant | from the grip: 1 s / instant | paper (from the touch) |",
             "|---|---|---|---|"]
    within = dict.fromkeys(runs, 0)
    shipped_rows, shipped_contact = runs["instant"]
    for task, row in shipped_rows.items():
        if task not in shipped_contact:
            continue
        grip = {name: float(rows[task]["compression_pct_mean"]) for name, (rows, _) in runs.items()}
        contact = {name: from_contact[task] for name, (_, from_contact) in runs.items()}
        ref = paper[task].mean["compression_pct"]
        for name in runs:
            within[name] += within_factor(contact[name], ref)
        lines.append(f"| {experiment_label(row['experiment'])} | {contact['1 s']:.1f} / {contact['instant']:.1f} "
                     f"| {grip['1 s']:.1f} / {grip['instant']:.1f} | {ref:.1f} |")
    n = len(lines) - 2
    lines += ["", f"From the contact within x{COMPRESSION_FACTOR:g} of the paper: 1 s {within['1 s']}/{n}, instant "
              f"{within['instant']}/{n}. Contact = the first control step with both fingers on the object; grip = "
              "where the policy stopped closing (Table I's reference in vt-gym); the paper's touch is its tactile "
              "detection, between the two."]
    return "\n".join(lines)
