"""PNG figures of an evaluation: the paper's Fig. 4 (force norm over time on the controller's states), sim-vs-paper
bar charts of slips and compression, and the tactile image strip. matplotlib runs on the Agg backend (headless).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

# Paper Fig. 4: manipulation on light red, a slip starts a yellow block; the rest are ours.
STATE_STYLE = {
    0: ("calibrate noise", "#dddddd"),
    1: ("reference", "#c6dbef"),
    2: ("close", "#c7e9c0"),
    3: ("holding reference", "#dadaeb"),
    4: ("manipulate", "#fcbba1"),
    5: ("reverse (slip)", "#ffeda0"),
    6: ("tighten", "#fdd0a2"),
    7: ("gain", "#bcbddc"),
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
    names = [r["env_id"].split("/")[-1].removesuffix("-v0") for r in rows]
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
