"""PNG figures of the detection report: one episode's timeline (true slip speed per finger against the detections and
the thresholds) and precision/recall over the sweep. matplotlib on the Agg backend (the ``plots`` extra)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from vt_gym.evaluation.detection_summary import detector_traces
from vt_gym.evaluation.plots import STATE_STYLE, _pyplot

__all__ = ["sweep_plot", "timeline_plot"]

FINGER_COLOURS = ("#1f77b4", "#d62728")  # left, right
DETECTOR_MARKERS = {"paper": ("v", "black"), "flow": ("^", "#2ca02c")}


def timeline_plot(record: Mapping[str, Any], path: Path) -> Path:
    """Top: true slip speed per finger (mm/s), the truth's threshold, the true slip intervals and each detector's
    detections (markers per sensor). Bottom: the paper's change ratio per sensor against its tau_d. The controller's
    states shade the background."""
    plt = _pyplot()
    s = record["series"]
    t = np.asarray(s["time_s"], dtype=float)
    states = np.asarray(s["state"])
    speed = np.asarray(s["slip_speed_m_s"], dtype=float) * 1000.0
    ratio = np.asarray(s["ratio"], dtype=float)
    tau = np.asarray([np.nan if v is None else v for v in s["tau_d"]], dtype=float)
    threshold = 1000.0 * float(record["slip_speed_threshold_m_s"])
    first = int(np.argmax(states >= 2)) if np.any(states >= 2) else 0
    lo = t[max(0, first - 30)]
    fig, (ax, bx) = plt.subplots(2, 1, figsize=(13, 5.6), sharex=True, gridspec_kw={"height_ratios": (3, 2)})
    _shade_states(ax, t, states)
    _shade_states(bx, t, states)
    top = max(4 * threshold, float(np.nanpercentile(speed[:, first:], 99.5)) if speed[:, first:].size else 1.0)
    for i, name in enumerate(("left", "right")):
        ax.plot(t, speed[i], color=FINGER_COLOURS[i], lw=0.8, label=f"slip speed, {name} finger")
        for a, b in s["slipping_runs"][i]:
            ax.axvspan(t[a], t[b], ymin=0.94 - 0.05 * i, ymax=0.98 - 0.05 * i, color=FINGER_COLOURS[i], lw=0)
    ax.axhline(threshold, color="0.3", ls="--", lw=0.8, label=f"truth threshold {threshold:g} mm/s")
    traces = detector_traces(record)
    for j, (name, trace) in enumerate(traces.items()):
        marker, colour = DETECTOR_MARKERS.get(name, ("o", f"C{j + 4}"))
        for i in range(2):
            steps = [k for k, f in enumerate(trace.fires[i]) if f and (k == 0 or not trace.fires[i][k - 1])]
            if steps:
                y = top * (0.84 - 0.07 * (2 * j + i))
                ax.scatter(t[steps], np.full(len(steps), y), marker=marker, s=28, color=colour,
                           edgecolors=FINGER_COLOURS[i], linewidths=1.0,
                           label=f"{name} detects slip ({('left', 'right')[i]} sensor)")
        if trace.touch_steps is not None:
            for i, k in enumerate(trace.touch_steps):
                if k is not None:
                    ax.axvline(t[k], color=colour, lw=0.8, ls=":", label=f"{name} touch" if i == 0 else None)
    for i, runs in enumerate(s["touching_runs"]):
        if runs:
            ax.axvline(t[runs[0][0]], color=FINGER_COLOURS[i], lw=0.8, ls="-.",
                       label="first pad contact" if i == 0 else None)
    ax.set_ylim(0, top)
    ax.set_ylabel("slip speed [mm/s]")
    ax.legend(fontsize=6.5, loc="upper left", bbox_to_anchor=(1.005, 1.0), frameon=False)
    for i in range(2):
        bx.plot(t, ratio[i], color=FINGER_COLOURS[i], lw=0.8, label=f"paper's change ratio, {('left', 'right')[i]}")
    bx.step(t, tau, where="post", color="black", lw=0.9, label=r"$\tau_d$")
    bx.set_ylim(0, max(0.05, float(np.nanmax(np.r_[ratio[:, first:].ravel(), 0.0])) * 1.15,
                       float(np.nanmin(np.r_[tau[np.isfinite(tau)], 1.0])) * 1.5))
    bx.set_ylabel("changed pixel fraction")
    bx.set_xlabel("time [s]")
    bx.legend(fontsize=6.5, loc="upper left", bbox_to_anchor=(1.005, 1.0), frameon=False)
    ax.set_xlim(lo, t[-1])
    outcome = "success" if record["success"] else ("damaged" if record["damaged"] else "failed")
    ax.set_title(f"{record['env_id']} seed {record['seed']} ({outcome}; controller: "
                 f"{record['controller']['slip_count']} slips); bars at the top: true slip per finger", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _shade_states(ax: Any, t: np.ndarray, states: np.ndarray) -> None:
    edges = np.flatnonzero(np.diff(states)) + 1
    starts, ends = np.r_[0, edges], np.r_[edges, len(states) - 1]
    for a, b in zip(starts, ends):
        if int(states[a]) in (2, 4):  # the states in which the detectors run: CLOSE, MANIPULATE
            ax.axvspan(t[a], t[b], color=STATE_STYLE[int(states[a])][1], lw=0, alpha=0.6)


def _tau_values(row: Mapping[str, Any], defaults: Mapping[str, Any]) -> list[float]:
    if row["point"] == "default":
        return [float(defaults["tau_d_ini"])]
    if row["point"].startswith("tau_d_ini="):
        return [float(row["point"].split("=", 1)[1])]
    return []


def sweep_plot(rows: Sequence[Mapping[str, Any]], path: Path, defaults: Mapping[str, Any] | None = None) -> Path:
    """Precision and recall (per grasp, pooled over the sweep's tasks) against each swept parameter, one panel per
    axis, one line style per detector; the default point sits on every axis."""
    plt = _pyplot()
    defaults = dict(defaults or {"tau_d_ini": 0.01, "noise": 7.0, "resolution": "320x240"})
    axes = [a for a in ("tau_d_ini", "noise", "resolution") if any(r["point"].startswith(f"{a}=") for r in rows)]
    fig, panels = plt.subplots(1, max(1, len(axes)), figsize=(4.2 * max(1, len(axes)), 3.4), squeeze=False)
    detectors = list(dict.fromkeys(r["detector"] for r in rows))
    titles = {"tau_d_ini": r"$\tau_{d,ini}$", "noise": "DIGIT noise std [grey levels]",
              "resolution": "image size (width)"}
    for ax, axis in zip(panels[0], axes):
        for name in detectors:
            points = []
            for r in rows:
                if r["detector"] != name:
                    continue
                if r["point"] == "default":
                    value = defaults[axis]
                elif r["point"].startswith(f"{axis}="):
                    value = r["point"].split("=", 1)[1]
                else:
                    continue
                if axis != "resolution":
                    x = float(value)
                else:
                    x = float(value[0] if isinstance(value, (tuple, list)) else str(value).split("x")[0])
                points.append((x, r["precision"], r["recall"]))
            points.sort()
            if not points:
                continue
            x, p, rc = (np.array(v, dtype=float) for v in zip(*points))
            style = "-" if name == "paper" else "--"
            ax.plot(x, p, style, marker="o", color="C0", label=f"precision ({name})")
            ax.plot(x, rc, style, marker="s", color="C3", label=f"recall ({name})")
        if axis == "tau_d_ini":
            ax.set_xscale("log")
            values = sorted({x for r in rows for x in _tau_values(r, defaults)})
            ax.set_xticks(values, [f"{v:g}" for v in values])
            ax.xaxis.set_minor_formatter(plt.NullFormatter())
        ax.set_ylim(-0.03, 1.03)
        ax.set_xlabel(titles[axis])
        ax.grid(alpha=0.3)
    panels[0][0].set_ylabel("per grasp")
    panels[0][0].legend(fontsize=7)
    fig.suptitle(f"slip detection over the sweep ({rows[0]['env_id'] if rows else ''})", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
