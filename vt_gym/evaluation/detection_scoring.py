"""Scoring a touch/slip detector against the simulator's ground truth: pure functions on per-step time series.

Nothing here runs a simulation or reads a policy: the inputs are lists (one entry per control step, i.e. per tactile
frame) of the step's time, the ground truth from ``info["contact_truth"]`` and the steps at which a detector fired.

Definitions (the README's "Slip ground truth and the detector's accuracy" states the same):

* **True slip interval**: a maximal run of consecutive steps whose ground-truth ``slipping`` flag is set (the
  object's contact patch moving over the gel faster than ``slip_speed_threshold_m_s`` for at least
  ``slip_min_duration_s``), with runs less than ``merge_gap_s`` apart joined into one (a slip that dips below the
  threshold for a frame or two is one slip: the flag needs two frames above it to rise again, so every dip leaves a
  gap of at least two steps). Onset = its first step, end = its last step (both inclusive).
* **Per grasp** (the primary figure): the grasp slips while EITHER finger slips (the union of the two fingers'
  flags), and the detector has detected when EITHER sensor fired, as the paper's controller reacts to either sensor.
  **Per finger** (secondary): each finger's flag against its own sensor's detections.
* **Detection**: the first step of a run of consecutive fires (a detector that keeps firing on a changed image is
  one detection, not one per frame).
* **Scored intervals**: only slip the detector could have seen. An interval is scored if it overlaps a step on which
  the detector was running (``active``; for the paper's controller, its MANIPULATE state), or begins at most
  ``early_s`` after such a step (a detector may be faster than the truth flag, which needs ``slip_min_duration_s``
  of fast motion; the controller's reaction then ends the detector's segment before the flag rises).
* **Matching**: interval k accepts detections at times in
  ``[onset_k - early_s, max(end_k, onset_k + late_s)]``: inside the interval, up to ``late_s`` after its onset even
  if it was shorter (a slip that stopped by itself, or because the robot reacted, but was still detected late), or
  up to ``early_s`` before the flag rose. Detections are taken in time order; each goes to the still unmatched
  interval whose window contains it and ends first (the optimal assignment of points to intervals). A detection with
  no open window left is a **duplicate** if a matched interval's window contains it (several detections of one slip
  count once), else a **false positive**. An interval with no detection is a **miss**.
* **Latency**: time (and frames) from an interval's onset to its matched detection; negative if the detector fired
  within ``early_s`` before the flag rose.
* **Precision** = TP / (TP + FP), **recall** = TP / (TP + misses), **F1** their harmonic mean; NaN where the
  denominator is 0 (no detections, no scored slips).
* **Touch**: per finger, latency from its first physical contact (first step with ``touching``) to the detector's
  touch on that sensor; a **false touch** is a detected touch before that finger's first contact; a **missed touch**
  is contact without any detected touch. Per grasp: from the step both fingers have touched (the later of the two
  first contacts) to the detector's touch on both sensors (the later of the two), which is when the controller stops
  closing.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "DEFAULT_EARLY_S",
    "DEFAULT_LATE_S",
    "DEFAULT_MERGE_GAP_S",
    "Interval",
    "MatchResult",
    "SlipCounts",
    "TouchScore",
    "detection_steps",
    "either",
    "flags_from_runs",
    "latency_stats",
    "match_detections",
    "merge_intervals",
    "precision_recall_f1",
    "runs",
    "scored_intervals",
    "score_touch",
    "true_intervals",
]

# Runs of the slipping flag closer than this are one slip (a dip of up to 5 frames at 60 Hz; 0.5 mm at 5 mm/s).
DEFAULT_MERGE_GAP_S = 0.1
# A detection up to a quarter second after a slip's onset still counts for that slip: at the tasks' 5 mm/s pull the
# hand has moved 1.25 mm by then, a fraction of the 24 x 18 mm gel, and the paper's reaction (reverse, tighten) still
# saves the grasp. 15 frames at 60 Hz.
DEFAULT_LATE_S = 0.25
# A detection up to this long before the truth flag rises counts for that slip: the flag needs the speed above its
# threshold for slip_min_duration_s, so the physical slip began that long before it. The report uses the env's
# slip_min_duration_s; this is the fallback.
DEFAULT_EARLY_S = 0.05


@dataclass(frozen=True)
class Interval:
    """A run of steps ``start..end`` (inclusive) and their times in seconds."""

    start: int
    end: int
    start_s: float
    end_s: float

    @property
    def duration_s(self) -> float:
        return self.end_s - self.start_s


def runs(flags: Iterable[bool]) -> list[tuple[int, int]]:
    """Maximal runs of True as ``(first, last)`` step indices, inclusive: ``[0,1,1,0,1] -> [(1, 2), (4, 4)]``."""
    out: list[tuple[int, int]] = []
    start = None
    k = -1
    for k, flag in enumerate(flags):
        if flag and start is None:
            start = k
        elif not flag and start is not None:
            out.append((start, k - 1))
            start = None
    if start is not None:
        out.append((start, k))
    return out


def flags_from_runs(run_list: Iterable[Sequence[int]], n: int) -> list[bool]:
    """The inverse of :func:`runs`: ``n`` flags, True on every step of the inclusive ``(first, last)`` runs."""
    out = [False] * n
    for a, b in run_list:
        for k in range(int(a), int(b) + 1):
            out[k] = True
    return out


def either(*series: Sequence[bool]) -> list[bool]:
    """Element-wise OR of equally long boolean series (the per-grasp view of two fingers)."""
    if not series:
        raise ValueError("either() needs at least one series")
    n = len(series[0])
    if any(len(s) != n for s in series):
        raise ValueError(f"series lengths differ: {[len(s) for s in series]}")
    return [any(bool(s[k]) for s in series) for k in range(n)]


def true_intervals(
    time_s: Sequence[float], slipping: Sequence[bool], merge_gap_s: float = DEFAULT_MERGE_GAP_S
) -> list[Interval]:
    """The true slip intervals of one flag series, runs closer than ``merge_gap_s`` joined (module docstring)."""
    _check_same_length(time_s, slipping, "slipping")
    return merge_intervals([Interval(a, b, float(time_s[a]), float(time_s[b])) for a, b in runs(slipping)],
                           merge_gap_s)


def merge_intervals(intervals: Sequence[Interval], max_gap_s: float) -> list[Interval]:
    """Join consecutive intervals whose gap (next onset minus previous end) is at most ``max_gap_s``."""
    if max_gap_s < 0:
        raise ValueError(f"max_gap_s must be >= 0, got {max_gap_s}")
    out: list[Interval] = []
    for iv in sorted(intervals, key=lambda i: i.start):
        if out and iv.start_s - out[-1].end_s <= max_gap_s + 1e-9:
            last = out[-1]
            if iv.end > last.end:
                out[-1] = Interval(last.start, iv.end, last.start_s, iv.end_s)
        else:
            out.append(iv)
    return out


def detection_steps(fires: Sequence[bool]) -> list[int]:
    """Steps at which a detection starts: the first step of each run of consecutive fires."""
    return [a for a, _ in runs(fires)]


def scored_intervals(
    time_s: Sequence[float], intervals: Sequence[Interval], active: Sequence[bool], early_s: float = DEFAULT_EARLY_S
) -> list[Interval]:
    """The intervals the detector could have seen: overlapping an active step, or starting within ``early_s`` after
    one."""
    _check_same_length(time_s, active, "active")
    active_times = [float(time_s[k]) for k, a in enumerate(active) if a]
    out = []
    for iv in intervals:
        i = bisect.bisect_left(active_times, iv.start_s - early_s - 1e-12)
        if i < len(active_times) and active_times[i] <= iv.end_s + 1e-12:
            out.append(iv)
    return out


@dataclass
class MatchResult:
    """Detections matched to true slip intervals (one episode, or several merged with :meth:`merged`)."""

    intervals: int = 0
    detections: int = 0
    true_positives: int = 0
    false_positives: int = 0
    misses: int = 0
    duplicates: int = 0
    latencies_s: list[float] = field(default_factory=list)
    latencies_frames: list[int] = field(default_factory=list)
    matched_steps: list[int | None] = field(default_factory=list)  # per interval: the matched detection's step
    false_positive_steps: list[int] = field(default_factory=list)

    @staticmethod
    def merged(results: Iterable[MatchResult]) -> MatchResult:
        """Sum counts and pool latencies (micro-averaging over episodes); step lists are not kept."""
        out = MatchResult()
        for r in results:
            out.intervals += r.intervals
            out.detections += r.detections
            out.true_positives += r.true_positives
            out.false_positives += r.false_positives
            out.misses += r.misses
            out.duplicates += r.duplicates
            out.latencies_s += r.latencies_s
            out.latencies_frames += r.latencies_frames
        return out


def match_detections(
    time_s: Sequence[float],
    intervals: Sequence[Interval],
    detections: Sequence[int],
    *,
    early_s: float = DEFAULT_EARLY_S,
    late_s: float = DEFAULT_LATE_S,
) -> MatchResult:
    """Match detection steps to true slip intervals (rules in the module docstring)."""
    if early_s < 0 or late_s < 0:
        raise ValueError(f"early_s and late_s must be >= 0, got {early_s}, {late_s}")
    n = len(time_s)
    for d in detections:
        if not 0 <= d < n:
            raise ValueError(f"detection step {d} outside the series of {n} steps")
    eps = 1e-9
    windows = [(iv.start_s - early_s - eps, max(iv.end_s, iv.start_s + late_s) + eps) for iv in intervals]
    matched: list[int | None] = [None] * len(intervals)
    result = MatchResult(intervals=len(intervals), detections=len(detections))
    for d in sorted(detections):
        t = float(time_s[d])
        open_ = [k for k, (lo, hi) in enumerate(windows) if lo <= t <= hi and matched[k] is None]
        if open_:
            k = min(open_, key=lambda j: windows[j][1])
            matched[k] = d
            result.true_positives += 1
            result.latencies_s.append(t - intervals[k].start_s)
            result.latencies_frames.append(d - intervals[k].start)
        elif any(lo <= t <= hi for lo, hi in windows):
            result.duplicates += 1
        else:
            result.false_positives += 1
            result.false_positive_steps.append(d)
    result.misses = sum(m is None for m in matched)
    result.matched_steps = matched
    return result


@dataclass(frozen=True)
class SlipCounts:
    """Precision, recall and F1 of a :class:`MatchResult`."""

    precision: float
    recall: float
    f1: float


def precision_recall_f1(result: MatchResult) -> SlipCounts:
    tp, fp, fn = result.true_positives, result.false_positives, result.misses
    precision = tp / (tp + fp) if tp + fp else math.nan
    recall = tp / (tp + fn) if tp + fn else math.nan
    if math.isnan(precision) or math.isnan(recall) or precision + recall == 0:
        f1 = 0.0 if precision == 0 or recall == 0 else math.nan
    else:
        f1 = 2 * precision * recall / (precision + recall)
    return SlipCounts(precision, recall, f1)


def latency_stats(values: Sequence[float]) -> tuple[float, float]:
    """(median, 90th percentile) of ``values``; NaN for none. Linear interpolation between order statistics."""
    if not values:
        return math.nan, math.nan
    arr = np.asarray(values, dtype=float)
    return float(np.median(arr)), float(np.percentile(arr, 90))


@dataclass(frozen=True)
class TouchScore:
    """Touch detection against the first physical contact (one finger, or the grasp)."""

    contact_step: int | None
    detect_step: int | None
    latency_s: float  # NaN unless both exist and the detection is not before the contact
    latency_frames: int | None
    false_touch: bool  # detected before any physical contact
    missed: bool  # contact, but no detected touch


def score_touch(
    time_s: Sequence[float], touching: Sequence[bool], detect_step: int | None, *, contact_step: int | None = None
) -> TouchScore:
    """Score one touch detection; ``contact_step`` overrides the first ``touching`` step (e.g. the grasp's)."""
    _check_same_length(time_s, touching, "touching")
    if contact_step is None:
        contact_step = next((k for k, t in enumerate(touching) if t), None)
    if detect_step is not None and not 0 <= detect_step < len(time_s):
        raise ValueError(f"detect step {detect_step} outside the series of {len(time_s)} steps")
    false_touch = detect_step is not None and (contact_step is None or detect_step < contact_step)
    missed = contact_step is not None and detect_step is None
    if detect_step is not None and contact_step is not None and not false_touch:
        return TouchScore(contact_step, detect_step, float(time_s[detect_step]) - float(time_s[contact_step]),
                          detect_step - contact_step, False, False)
    return TouchScore(contact_step, detect_step, math.nan, None, false_touch, missed)


def _check_same_length(time_s: Sequence[float], other: Sequence[object], name: str) -> None:
    if len(other) != len(time_s):
        raise ValueError(f"{name} has {len(other)} steps but time_s has {len(time_s)}")
