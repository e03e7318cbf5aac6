"""The grape bunch's berries coarse and ringed around their grip poles, under both gripper commands: the committed
runs side by side, per berry (docs/bunch.md)."""

from __future__ import annotations

from pathlib import Path

from vt_gym.evaluation.paper import load_table1
from vt_gym.reporting.data import read_csv
from vt_gym.reporting.results_tables import BUNCH, TABLE1_FRANKA_GRASP, TABLE1_PAPER, TABLE1_SIM

# the berries ringed around their vertical poles (opt-in), under the shipped move and under the Franka Hand's grasp
BUNCH_RINGED = "baselines/variants/bunch_ringed_berries"
# (configuration, summary.csv, per-berry subtasks.csv or None)
RUNS = (
    ("coarse berries, move (shipped)", TABLE1_SIM, None),
    ("ringed berries, move", f"{BUNCH_RINGED}/move/summary.csv", f"{BUNCH_RINGED}/move/subtasks.csv"),
    ("coarse berries, grasp", TABLE1_FRANKA_GRASP, None),
    ("ringed berries, grasp", f"{BUNCH_RINGED}/grasp/summary.csv", f"{BUNCH_RINGED}/grasp/subtasks.csv"),
    ("ringed berries, grasp from the width", f"{BUNCH_RINGED}/grasp_width/summary.csv",
     f"{BUNCH_RINGED}/grasp_width/subtasks.csv"),
)


def _peak_strain(root: Path, subtasks_csv: str | None) -> str:
    """The largest compression strain a berry reached (it bursts past the variety's 0.30) over the run's subtasks that
    ran (a subtask after a burst never starts)."""
    if subtasks_csv is None:
        return "-"
    rows = read_csv(root / subtasks_csv)
    strains = [float(r["peak_compression_strain"]) for r in rows if r["peak_compression_strain"]]
    return f"{max(strains):.2f}"


def bunch_ringed_berries(root: Path) -> str:
    """Per configuration: episodes damaged, berries picked, and the per-berry means of Table I's bunch row."""
    lines = ["| berries, gripper | episodes damaged | berries picked | duration [s] per berry | % compression | "
             "# slips | grip force [N] | peak strain of a berry |", "|---|---|---|---|---|---|---|---|"]
    for name, summary_csv, subtasks_csv in RUNS:
        s = next(r for r in read_csv(root / summary_csv) if r["env_id"] == BUNCH)
        episodes, subtasks = int(s["episodes"]), int(s["subtasks"])
        damaged = round(float(s["damage_rate"]) * episodes)
        picked = round(float(s["subtask_success_rate"]) * subtasks)
        lines.append(f"| {name} | {damaged}/{episodes} | {picked}/{subtasks} | {float(s['duration_s_mean']):.1f} "
                     f"| {float(s['compression_pct_mean']):.1f} | {float(s['slips_mean']):.1f} "
                     f"| {float(s['peak_squeeze_force_n_mean']):.1f} | {_peak_strain(root, subtasks_csv)} |")
    paper = load_table1(root / TABLE1_PAPER)[BUNCH]
    # the paper detached three consecutive berries from one bunch, none damaged (Sec. IV-B)
    lines.append(f"| paper (one bunch, three berries in a row) | - | 3/3 | {paper.mean['duration_s']:.1f} "
                 f"| {paper.mean['compression_pct']:.1f} | {paper.mean['slips']:.1f} | - | - |")
    lines += ["", "Seeds 0-2; per berry as Table I's bunch row (duration, compression and slips of the berries whose "
              "subtask ran); grip force = the mean over episodes of the peak squeeze force; ringed = "
              "`grip_pole_rings=true`, grasp = `gripper_command=grasp solver_iterations=200`, from the width = "
              "`grasp_force_from=width` added. A berry bursts at a "
              "compression strain of 0.30."]
    return "\n".join(lines)
