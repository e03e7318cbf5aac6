"""From recorded detection episodes (:mod:`vt_gym.evaluation.detection_episode`) to scores: per episode, per task and
detector, and the Markdown tables of the detection report. The rules are :mod:`vt_gym.evaluation.detection_scoring`'s.

Detector names: ``paper`` is the controller's own detector (its touches and the slips it reacted to, from its
``touch_steps`` and ``slip_log``); every other name is a plug-in run alongside (the ``paper`` plug-in, a re-run of
the paper's detector on the same frames and references, is only used to check that it reproduces the controller's
detections, and reported as ``replica_agrees``).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from vt_gym.evaluation.detection_scoring import (
    DEFAULT_LATE_S,
    DEFAULT_MERGE_GAP_S,
    MatchResult,
    TouchScore,
    detection_steps,
    either,
    flags_from_runs,
    latency_stats,
    match_detections,
    precision_recall_f1,
    score_touch,
    scored_intervals,
    true_intervals,
)
from vt_gym.evaluation.selection import short_name
from vt_gym.policies.paper_controller import ControllerState

__all__ = ["ROW_FIELDS", "DetectorTrace", "detector_traces", "pooled", "replica_agrees", "score_episode", "summarize",
           "summary_markdown", "sweep_markdown", "write_rows_csv"]

PAPER = "paper"
REPLICA = "paper"  # the plug-in name of the re-run paper detector
MANIPULATE = int(ControllerState.MANIPULATE)


@dataclass(frozen=True)
class DetectorTrace:
    """One detector's decisions in one episode: per sensor, the touch step (None: none, or not a touch detector) and a
    fire flag per step (slip frames only)."""

    name: str
    touch_steps: list[int | None] | None
    fires: list[list[bool]]


def detector_traces(record: Mapping[str, Any]) -> dict[str, DetectorTrace]:
    """The controller's own detections as ``paper`` and every plug-in but the replica by its name."""
    n = int(record["steps"])
    ctrl = record["controller"]
    fires = [[False] * n for _ in range(2)]
    for step, fired in ctrl["slip_steps"]:
        for i, f in enumerate(fired):
            fires[i][int(step)] = bool(f)
    out = {PAPER: DetectorTrace(PAPER, list(ctrl["touch_steps"]), fires)}
    for name, p in record.get("plugins", {}).items():
        if name == REPLICA:
            continue
        out[name] = DetectorTrace(name, list(p["touch_steps"]) if p["detects_touch"] else None,
                                  [flags_from_runs(r, n) for r in p["fire_runs"]])
    return out


def replica_agrees(record: Mapping[str, Any]) -> bool | None:
    """Does the re-run paper detector reproduce the controller's touch steps and per-sensor slip steps exactly?"""
    p = record.get("plugins", {}).get(REPLICA)
    if p is None:
        return None
    ctrl = record["controller"]
    n = int(record["steps"])
    own = [[int(k) for k, fired in ctrl["slip_steps"] if fired[i]] for i in range(2)]
    replica = [[k for k, f in enumerate(flags_from_runs(r, n)) if f] for r in p["fire_runs"]]
    return list(p["touch_steps"]) == list(ctrl["touch_steps"]) and own == replica


def _truth(record: Mapping[str, Any]) -> tuple[list[float], list[list[bool]], list[list[bool]], list[bool]]:
    s = record["series"]
    n = int(record["steps"])
    time_s = [float(t) for t in s["time_s"]]
    slipping = [flags_from_runs(r, n) for r in s["slipping_runs"]]
    touching = [flags_from_runs(r, n) for r in s["touching_runs"]]
    active = [st == MANIPULATE for st in s["state"]]
    return time_s, slipping, touching, active


def score_episode(
    record: Mapping[str, Any],
    trace: DetectorTrace,
    *,
    late_s: float = DEFAULT_LATE_S,
    merge_gap_s: float = DEFAULT_MERGE_GAP_S,
    early_s: float | None = None,
) -> dict[str, Any]:
    """Slip (per grasp and per finger) and touch scores of one detector in one episode.

    ``early_s`` defaults to the episode's ``slip_min_duration_s`` (the truth flag's own delay).
    """
    time_s, slipping, touching, active = _truth(record)
    early = float(record["slip_min_duration_s"]) if early_s is None else early_s

    def slip_score(flags: Sequence[bool], fires: Sequence[bool]) -> tuple[MatchResult, int]:
        every = true_intervals(time_s, flags, merge_gap_s)
        scored = scored_intervals(time_s, every, active, early)
        return match_detections(time_s, scored, detection_steps(fires), early_s=early, late_s=late_s), len(every)

    grasp, grasp_all = slip_score(either(*slipping), either(*trace.fires))
    fingers = [slip_score(slipping[i], trace.fires[i])[0] for i in range(2)]
    touch: list[TouchScore] = []
    grasp_touch = None
    if trace.touch_steps is not None:
        touch = [score_touch(time_s, touching[i], trace.touch_steps[i]) for i in range(2)]
        contacts = [t.contact_step for t in touch]
        both_contact = None if None in contacts else max(c for c in contacts if c is not None)
        both_detect = None if None in trace.touch_steps else max(k for k in trace.touch_steps if k is not None)
        if both_contact is None:  # a finger never touched: any touch of the grasp is a false one
            grasp_touch = TouchScore(None, both_detect, math.nan, None, both_detect is not None, False)
        else:
            grasp_touch = score_touch(time_s, either(*touching), both_detect, contact_step=both_contact)
    slipping_time_s = sum(
        time_s[k + 1] - time_s[k] for k in range(len(time_s) - 1) if active[k] and (slipping[0][k] or slipping[1][k]))
    return {"grasp": grasp, "grasp_intervals_all": grasp_all, "fingers": fingers, "touch": touch,
            "grasp_touch": grasp_touch, "slipping_time_active_s": slipping_time_s}


ROW_FIELDS = (
    "point", "env_id", "detector", "episodes", "success_rate", "controller_slips_mean",
    "true_slips_all", "true_slips", "detections", "tp", "fp", "misses", "duplicates", "precision", "recall", "f1",
    "latency_median_ms", "latency_p90_ms", "latency_median_frames", "latency_p90_frames",
    "finger_true_slips", "finger_tp", "finger_fp", "finger_misses", "finger_precision", "finger_recall", "finger_f1",
    "finger_latency_median_ms",
    "touch_latency_median_ms", "touch_latency_p90_ms", "touch_latency_median_frames", "touch_latency_p90_frames",
    "grasp_touch_latency_median_ms", "false_touches", "missed_touches", "touch_fingers",
    "slipping_time_active_s_mean", "replica_agrees", "tau_d_ini", "tactile_noise_std", "tactile_size",
)


def summarize(records: Sequence[Mapping[str, Any]], **score_kwargs: Any) -> list[dict[str, Any]]:
    """One row per (sweep point, task, detector), in first-seen order; counts summed over episodes, latencies pooled."""
    groups: dict[tuple[str, str], list[Mapping[str, Any]]] = {}
    for r in records:
        groups.setdefault((r["point"], r["env_id"]), []).append(r)
    rows = []
    for (point, env_id), eps in groups.items():
        names = list(dict.fromkeys(name for r in eps for name in detector_traces(r)))
        for name in names:
            scores = [score_episode(r, detector_traces(r)[name], **score_kwargs) for r in eps]
            rows.append(_row(point, env_id, name, eps, scores))
    return rows


def _row(point: str, env_id: str, name: str, eps: Sequence[Mapping[str, Any]],
         scores: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    n = len(eps)
    grasp = MatchResult.merged(s["grasp"] for s in scores)
    fingers = MatchResult.merged(f for s in scores for f in s["fingers"])
    g, f = precision_recall_f1(grasp), precision_recall_f1(fingers)
    lat_ms = [1000 * v for v in grasp.latencies_s]
    med, p90 = latency_stats(lat_ms)
    fmed, fp90 = latency_stats([float(v) for v in grasp.latencies_frames])
    touch = [t for s in scores for t in s["touch"]]
    t_ms = [1000 * t.latency_s for t in touch if not math.isnan(t.latency_s)]
    t_frames = [float(t.latency_frames) for t in touch if t.latency_frames is not None]
    tmed, tp90 = latency_stats(t_ms)
    tfmed, tfp90 = latency_stats(t_frames)
    gt = [s["grasp_touch"] for s in scores if s["grasp_touch"] is not None]
    gmed = latency_stats([1000 * t.latency_s for t in gt if not math.isnan(t.latency_s)])[0]
    agrees = [replica_agrees(r) for r in eps] if name == PAPER else []
    env_kwargs = eps[0].get("env_kwargs", {})
    size = (f"{env_kwargs['tactile_width']}x{env_kwargs['tactile_height']}"
            if "tactile_width" in env_kwargs else "")
    return {
        "point": point, "env_id": env_id, "detector": name, "episodes": n,
        "success_rate": sum(bool(r["success"]) for r in eps) / n,
        "controller_slips_mean": sum(int(r["controller"]["slip_count"]) for r in eps) / n,
        "true_slips_all": sum(int(s["grasp_intervals_all"]) for s in scores),
        "true_slips": grasp.intervals, "detections": grasp.detections, "tp": grasp.true_positives,
        "fp": grasp.false_positives, "misses": grasp.misses, "duplicates": grasp.duplicates,
        "precision": g.precision, "recall": g.recall, "f1": g.f1,
        "latency_median_ms": med, "latency_p90_ms": p90, "latency_median_frames": fmed, "latency_p90_frames": fp90,
        "finger_true_slips": fingers.intervals, "finger_tp": fingers.true_positives,
        "finger_fp": fingers.false_positives, "finger_misses": fingers.misses,
        "finger_precision": f.precision, "finger_recall": f.recall, "finger_f1": f.f1,
        "finger_latency_median_ms": latency_stats([1000 * v for v in fingers.latencies_s])[0],
        "touch_latency_median_ms": tmed, "touch_latency_p90_ms": tp90,
        "touch_latency_median_frames": tfmed, "touch_latency_p90_frames": tfp90,
        "grasp_touch_latency_median_ms": gmed,
        "false_touches": sum(t.false_touch for t in touch) if touch else None,
        "missed_touches": sum(t.missed for t in touch) if touch else None,
        "touch_fingers": len(touch),
        "slipping_time_active_s_mean": sum(float(s["slipping_time_active_s"]) for s in scores) / n,
        "replica_agrees": (sum(bool(a) for a in agrees) / len(agrees)) if agrees and None not in agrees else None,
        "tau_d_ini": float(eps[0]["tau_d_ini"]),
        "tactile_noise_std": env_kwargs.get("tactile_noise_std"),
        "tactile_size": size,
    }


def write_rows_csv(path: Path, rows: Iterable[Mapping[str, Any]]) -> None:
    with Path(path).open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=ROW_FIELDS, extrasaction="ignore")
        writer.writeheader()
        for row in rows:
            writer.writerow({k: _csv(row.get(k)) for k in ROW_FIELDS})


def _csv(v: Any) -> Any:
    if v is None:
        return ""
    if isinstance(v, float):
        return "" if math.isnan(v) else f"{v:.6g}"
    return v


def _num(v: Any, digits: int = 2) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    return f"{v:.{digits}f}"


def _ms(median: Any, p90: Any) -> str:
    if median is None or (isinstance(median, float) and math.isnan(median)):
        return "-"
    return f"{median:.0f} / {p90:.0f}"




def summary_markdown(rows: Sequence[Mapping[str, Any]], *, point: str = "default") -> list[str]:
    """The main table: one line per task and detector at one sweep point."""
    lines = [
        "| task | detector | true slips | TP | FP | missed | precision | recall | F1 | latency median / p90 [ms] "
        "| touch latency median / p90 [ms] | false / missed touches |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        if r["point"] != point:
            continue
        touch = "-" if r["false_touches"] is None else f"{r['false_touches']} / {r['missed_touches']} of " \
                                                      f"{r['touch_fingers']}"
        lines.append(
            f"| {short_name(r['env_id'])} | {r['detector']} | {r['true_slips']} | {r['tp']} | {r['fp']} "
            f"| {r['misses']} "
            f"| {_num(r['precision'])} | {_num(r['recall'])} | {_num(r['f1'])} "
            f"| {_ms(r['latency_median_ms'], r['latency_p90_ms'])} "
            f"| {_ms(r['touch_latency_median_ms'], r['touch_latency_p90_ms'])} | {touch} |")
    return lines


def pooled(records: Sequence[Mapping[str, Any]], env_ids: Sequence[str], seeds: Sequence[int],
           **score_kwargs: Any) -> list[dict[str, Any]]:
    """One row per (sweep point, detector) over ``env_ids`` x ``seeds`` (the sweep's tasks and seeds)."""
    chosen = [r for r in records if r["env_id"] in env_ids and int(r["seed"]) in seeds]
    groups: dict[str, list[Mapping[str, Any]]] = {}
    for r in chosen:
        groups.setdefault(r["point"], []).append(r)
    out = []
    for point, eps in groups.items():
        names = list(dict.fromkeys(name for r in eps for name in detector_traces(r)))
        for name in names:
            scores = [score_episode(r, detector_traces(r)[name], **score_kwargs) for r in eps]
            row = _row(point, "+".join(short_name(e) for e in env_ids), name, eps, scores)
            out.append(row)
    return out


def sweep_markdown(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """The sweep table: one line per sweep point and detector, pooled over the sweep's tasks and seeds."""
    lines = [
        "| sweep point | detector | episodes | success | true slips | TP | FP | missed | precision | recall | F1 "
        "| latency median / p90 [ms] | controller slips per episode |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['point']} | {r['detector']} | {r['episodes']} | {r['success_rate']:.0%} | {r['true_slips']} "
            f"| {r['tp']} | {r['fp']} | {r['misses']} | {_num(r['precision'])} | {_num(r['recall'])} "
            f"| {_num(r['f1'])} | {_ms(r['latency_median_ms'], r['latency_p90_ms'])} "
            f"| {r['controller_slips_mean']:.1f} |")
    return lines
