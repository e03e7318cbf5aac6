"""PNG figures of an evaluation: the paper's Fig. 4 (force norm over time on the controller's states), sim-vs-paper
bar charts of slips and compression, and the tactile image strip. matplotlib runs on the Agg backend (headless).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from vt_gym.evaluation.selection import short_name

# Paper Fig. 4: manipulation on light red, a slip starts a yellow block; the other states' colours are ours, chosen
# so that no two states look alike (tests/test_evaluation.py checks their distance in RGB).
STATE_STYLE = {
    0: ("calibrate noise", "#d9d9d9"),  # grey
    1: ("reference", "#6baed6"),  # blue
    2: ("close", "#a1d99b"),  # light green
    3: ("holding reference", "#c994c7"),  # mauve
    4: ("manipulate", "#fc9272"),  # light red (paper)
    5: ("reverse (slip)", "#ffeda0"),  # yellow (paper)
    6: ("tighten", "#238b45"),  # dark green
    7: ("gain", "#8c6d31"),  # brown
}


def _pyplot():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def force_trace_plot(record: Mapping[str, Any], path: Path) -> Path:
    """||f_ee|| over time with the controller state of every step as the background colour (paper Fig. 4)."""
    plt = _pyplot()
    force = np.asarray(record["ee_force_norm_n"], dtype=float)
    dt = float(record.get("control_dt") or record["simulated_s"] / max(1, len(force)))
    t = (np.arange(len(force)) + 1) * dt
    fig, ax = plt.subplots(figsize=(9, 3.2))
    states = record.get("controller_state")
    if states:
        states = np.asarray(states)
        edges = np.flatnonzero(np.diff(states)) + 1
        starts, ends = np.r_[0, edges], np.r_[edges, len(states)]
        seen = set()
        for a, b in zip(starts, ends):
            label, colour = STATE_STYLE.get(int(states[a]), (str(states[a]), "#ffffff"))
            ax.axvspan(a * dt, b * dt, color=colour, lw=0, label=None if label in seen else label)
            seen.add(label)
        fig.legend(loc="lower center", fontsize=7, ncol=len(seen), frameon=False)
    ax.plot(t, force, color="black", lw=0.8)
    ax.set_xlim(0, t[-1] if len(t) else 1)
    ax.set_xlabel("time [s]")
    ax.set_ylabel(r"$\|f_{ee}\|$ [N]")
    outcome = next(
        (name for name in ("success", "damaged", "dropped", "unstable", "truncated") if record.get(name)), "failed"
    )
    ax.set_title(f"{record['env_id']}  seed {record['seed']}  ({outcome}, {record.get('slips')} slips)", fontsize=9)
    fig.tight_layout(rect=(0, 0.07 if states is not None and len(states) else 0, 1, 1))
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def sim_vs_paper_bars(rows: Sequence[Mapping[str, Any]], metric: str, ylabel: str, path: Path) -> Path:
    """Grouped bars per task: our mean +- std next to the paper's (``<metric>_mean/_std/_paper_mean/_paper_std``)."""
    plt = _pyplot()
    names = [short_name(r["env_id"]) for r in rows]
    x = np.arange(len(rows))

    def col(key: str) -> np.ndarray:
        return np.array([np.nan if r.get(key) is None else float(r[key]) for r in rows])

    fig, ax = plt.subplots(figsize=(max(5, 1.3 * len(rows) + 2), 3.5))
    ax.bar(x - 0.2, np.nan_to_num(col(f"{metric}_mean")), 0.4, yerr=np.nan_to_num(col(f"{metric}_std")), label="sim")
    ax.bar(
        x + 0.2,
        np.nan_to_num(col(f"{metric}_paper_mean")),
        0.4,
        yerr=np.nan_to_num(col(f"{metric}_paper_std")),
        label="paper (real robot)",
    )
    ax.set_xticks(x, names, rotation=20, ha="right", fontsize=8)
    ax.set_ylabel(ylabel)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def tactile_strip(frames: Mapping[str, np.ndarray], path: Path, title: str = "") -> Path:
    """Frames (uint8 HxWx3 RGB) side by side, each labelled, written as one PNG with OpenCV (no figure needed)."""
    import cv2

    if not frames:
        raise ValueError("tactile_strip needs at least one frame")
    height = max(f.shape[0] for f in frames.values())
    scale = max(1, math.ceil(160 / height))  # tiny training-size images are upscaled so the strip stays readable
    tiles = []
    for label, frame in frames.items():
        tile = cv2.resize(frame, (frame.shape[1] * scale, frame.shape[0] * scale), interpolation=cv2.INTER_NEAREST)
        tile = cv2.copyMakeBorder(tile, 22, 2, 2, 2, cv2.BORDER_CONSTANT, value=(255, 255, 255))
        cv2.putText(tile, label, (4, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
        tiles.append(tile)
    h = max(t.shape[0] for t in tiles)
    tiles = [cv2.copyMakeBorder(t, 0, h - t.shape[0], 0, 0, cv2.BORDER_CONSTANT, value=(255, 255, 255)) for t in tiles]
    strip = np.hstack(tiles)
    if title:
        strip = cv2.copyMakeBorder(strip, 22, 0, 0, 0, cv2.BORDER_CONSTANT, value=(255, 255, 255))
        cv2.putText(strip, title, (4, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    if not cv2.imwrite(str(path), cv2.cvtColor(strip, cv2.COLOR_RGB2BGR)):
        raise OSError(f"could not write {path}")
    return path


def grasp_plan_plot(plan: Mapping[str, Any], path: Path, title: str = "", max_grasps: int = 40) -> Path:
    """The pipeline's view of one berry (PickGrapeFromBunch-v0): the ROI point cloud (target and obstacles), the
    sampled grasps (approach arrows and closing-axis segments, coloured by score) and the chosen one in red.

    ``plan``: ``GraspPlan.as_dict()`` (vt_gym.grasping.pipeline), plain lists so it travels from a worker process.
    """
    plt = _pyplot()
    target = np.asarray(plan["target_points"], dtype=float).reshape(-1, 3)
    obstacles = np.asarray(plan["obstacle_points"], dtype=float).reshape(-1, 3)
    grasps = list(plan["grasps"])[:max_grasps]
    chosen = plan.get("chosen")
    fig = plt.figure(figsize=(13, 4.6))
    centre = np.asarray(plan["roi_centre_m"], dtype=float) * 1000.0
    reference = np.asarray(plan.get("reference_approach", (0.0, 1.0, 0.0)), dtype=float)
    behind = math.degrees(math.atan2(-reference[1], -reference[0]))  # azimuth of the gripper's side
    views = ((25.0, behind - 40.0, "perspective"), (0.0, behind, "along the reference approach"),
             (0.0, behind + 90.0, "side view"))
    scores = np.array([g["score"] for g in grasps]) if grasps else np.zeros(1)
    lo, hi = float(scores.min()), float(scores.max())
    cmap = plt.get_cmap("viridis")
    for k, (elev, azim, label) in enumerate(views):
        ax = fig.add_subplot(1, 3, k + 1, projection="3d")
        if len(obstacles):
            ax.scatter(*obstacles.T * 1000.0, s=1, c="0.6", alpha=0.5, label="neighbours, pedicels, rachis")
        ax.scatter(*target.T * 1000.0, s=2, c="#5b2a6e", label="target berry")
        for g in reversed(grasps):
            colour = cmap(0.0 if hi == lo else (g["score"] - lo) / (hi - lo))
            _draw_grasp(ax, g, colour, 0.8)
        if chosen is not None:
            _draw_grasp(ax, chosen, "red", 2.5)
        ax.set_xlabel("x [mm]")
        ax.set_ylabel("y [mm]")
        ax.set_zlabel("z [mm]")
        ax.view_init(elev=elev, azim=azim)
        ax.set_title(label, fontsize=9)
        half = 35.0
        ax.set_xlim(centre[0] - half, centre[0] + half)
        ax.set_ylim(centre[1] - half, centre[1] + half)
        ax.set_zlim(centre[2] - half, centre[2] + half)
        ax.set_box_aspect((1, 1, 1))
        if k == 0:
            ax.legend(loc="upper left", fontsize=7)
    n = len(plan["grasps"])
    fig.suptitle(title or f"{n} collision-free grasps in the cone (colour: score), chosen in red", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _draw_grasp(ax: Any, grasp: Mapping[str, Any], colour: Any, width: float) -> None:
    """Approach arrow (30 mm, ending at the grasp centre) and the closing axis between the two gels at the opening."""
    c = np.asarray(grasp["center_m"], dtype=float) * 1000.0
    a = np.asarray(grasp["approach"], dtype=float)
    h = np.asarray(grasp["closing_axis"], dtype=float) * float(grasp["opening_m"]) * 500.0
    tail = c - a * 30.0
    ax.plot(*np.stack([tail, c]).T, color=colour, lw=width)
    ax.plot(*np.stack([c - h, c + h]).T, color=colour, lw=width, ls="--")
