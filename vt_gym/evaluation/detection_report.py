"""``detection_report``: how accurate and how fast the paper's touch/slip detector is, against the simulator's ground
truth (``info["contact_truth"]``), on the Table I tasks; plug-in detectors scored alongside; a small sweep.

The baseline (the paper's controller, default parameters) runs each task and seed; every step's truth and every
detection are recorded (:mod:`vt_gym.evaluation.detection_episode`) and scored (:mod:`vt_gym.evaluation.
detection_summary`, rules in :mod:`vt_gym.evaluation.detection_scoring`). The sweep varies one parameter at a time
around the defaults on a few tasks: ``tau_d_ini`` (the controller's), the DIGIT noise std (``tactile_noise_std``)
and the image size (``tactile_width`` x ``tactile_height``).

The output folder (new, never overwritten without ``force``) holds ``episodes.jsonl`` (one line per episode: the
compact time series and every detection), ``scores.csv`` (per sweep point, task and detector), ``ratios.csv``
(the paper's change ratio while slipping and while holding, per task: :mod:`vt_gym.evaluation.detection_ratios`),
``report.md`` (the tables), ``config.json`` and ``plots/`` (a timeline per task: true slip speed per finger
against the detections and the threshold; precision and recall over the sweep).
"""

from __future__ import annotations

import json
import os
import platform
import sys
import time
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from vt_gym.evaluation.detection_episode import DetectionJob, run_detection_episode
from vt_gym.evaluation.detection_ratios import ratio_markdown, ratio_spread, write_ratios_csv
from vt_gym.evaluation.detection_scoring import DEFAULT_LATE_S, DEFAULT_MERGE_GAP_S
from vt_gym.evaluation.detection_summary import (
    pooled,
    summarize,
    summary_markdown,
    sweep_markdown,
    write_rows_csv,
)
from vt_gym.evaluation.detector_plugins import DetectorSpec, resolve_detector
from vt_gym.evaluation.progress import Progress
from vt_gym.evaluation.report import write_jsonl, write_jsonl_line
from vt_gym.evaluation.runner import default_out_dir, prepare_out_dir
from vt_gym.evaluation.selection import check_env_kwargs, normalize_env_id, short_name, task_spec_of

__all__ = ["DEFAULT_SWEEP", "DEFAULT_SWEEP_TASKS", "DEFAULT_TASKS", "DetectionReport", "SweepPoint",
           "detection_report", "parse_sweep", "sweep_points"]

DEFAULT_TASKS = (
    "vt_gym/UnplugRoughConnector-v0", "vt_gym/UnplugSmoothConnector-v0", "vt_gym/LiftEgg-v0", "vt_gym/LiftGlass-v0",
    "vt_gym/DetachTomato-v0", "vt_gym/DetachWhiteGrape-v0", "vt_gym/DetachBlackGrape-v0",
)
# The sweep's tasks: the two connectors (the most slips, rough and smooth), the egg (rigid, slippery, no
# tightening) and the black grape (soft, faint imprint); one seed each by default. With the default sweep that is 6
# points x 4 tasks = 24 more episodes, about 6 min on one core of the 2-core VM (README).
DEFAULT_SWEEP_TASKS = ("vt_gym/UnplugRoughConnector-v0", "vt_gym/UnplugSmoothConnector-v0", "vt_gym/LiftEgg-v0",
                       "vt_gym/DetachBlackGrape-v0")
# One axis at a time around the defaults (tau_d_ini 0.01, noise std 7, 320x240); the default value of an axis is the
# main run's episodes.
DEFAULT_SWEEP: dict[str, tuple[Any, ...]] = {
    "tau_d_ini": (0.005, 0.01, 0.02, 0.04),
    "noise": (3.5, 7.0, 14.0),
    "resolution": ((160, 120), (320, 240)),
}
SWEEP_AXES = ("tau_d_ini", "noise", "resolution")
OUTPUT_FILES = ("episodes.jsonl", "scores.csv", "ratios.csv", "report.md", "config.json")


@dataclass(frozen=True)
class SweepPoint:
    """One point of the sweep: its label and what it changes (env kwargs, controller kwargs)."""

    label: str
    axis: str
    value: Any
    env_kwargs: Mapping[str, Any] = field(default_factory=dict)
    controller_kwargs: Mapping[str, Any] = field(default_factory=dict)


def parse_sweep(items: Sequence[str] | None) -> dict[str, tuple[Any, ...]]:
    """``["tau_d_ini=0.005,0.02", "noise=3.5,14", "resolution=160x120"]`` -> axis -> values; ``["none"]`` -> {};
    None -> :data:`DEFAULT_SWEEP`.

    Axes may also follow each other in one item, comma-separated: ``"tau_d_ini=0.005,0.02,noise=14"`` (a token with
    ``=`` starts an axis, the tokens after it are its further values).
    """
    if items is None:
        return dict(DEFAULT_SWEEP)
    tokens = [t.strip() for item in items for t in item.replace(";", ",").split(",") if t.strip()]
    if tokens in (["none"], ["off"]):
        return {}
    values: dict[str, list[str]] = {}
    axis = None
    for token in tokens:
        if "=" in token:
            axis, _, token = (part.strip() for part in token.partition("="))
            if axis not in SWEEP_AXES:
                raise ValueError(f"--sweep: unknown axis {axis!r}; allowed: {list(SWEEP_AXES)} (or 'none')")
            values.setdefault(axis, [])
        if axis is None:
            raise ValueError(f"--sweep expects AXIS=V1,V2,... with AXIS one of {list(SWEEP_AXES)}, got {token!r}")
        if token:
            values[axis].append(token)
    for axis, texts in values.items():
        if not texts:
            raise ValueError(f"--sweep {axis}: no values given")
    return {axis: tuple(_sweep_value(axis, v) for v in texts) for axis, texts in values.items()}


def _sweep_value(axis: str, text: str) -> Any:
    try:
        if axis == "resolution":
            w, h = (int(v) for v in text.lower().split("x"))
            return (w, h)
        value = float(text)
    except ValueError:
        raise ValueError(f"--sweep {axis}: cannot read {text!r} "
                         f"({'WIDTHxHEIGHT such as 160x120' if axis == 'resolution' else 'a number'})") from None
    return value


def _defaults(env_id: str) -> dict[str, Any]:
    """The default of each sweep axis for ``env_id`` (the controller's tau_d_ini, the task's DIGIT settings)."""
    from vt_gym.policies import load_defaults

    tactile = task_spec_of(env_id).tactile_spec
    return {"tau_d_ini": float(load_defaults()["tau_d_ini"]), "noise": float(tactile.value("noise_std")),
            "resolution": (int(tactile.width), int(tactile.height))}


def sweep_points(sweep: Mapping[str, Sequence[Any]], defaults: Mapping[str, Any]) -> list[SweepPoint]:
    """The non-default points, one axis at a time (a value equal to the axis's default is the main run)."""
    points = []
    for axis in SWEEP_AXES:
        for value in sweep.get(axis, ()):
            if _same(value, defaults[axis]):
                continue
            if axis == "tau_d_ini":
                if not 0.0 < float(value) <= 1.0:
                    raise ValueError(f"--sweep tau_d_ini: {value:g} is outside (0, 1] (a fraction of changed pixels)")
                points.append(SweepPoint(f"tau_d_ini={value:g}", axis, value, {}, {"tau_d_ini": float(value)}))
            elif axis == "noise":
                points.append(SweepPoint(f"noise={value:g}", axis, value, {"tactile_noise_std": float(value)}))
            else:
                w, h = value
                points.append(SweepPoint(f"resolution={w}x{h}", axis, value,
                                         {"tactile_width": int(w), "tactile_height": int(h)}))
    return points


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, tuple) or isinstance(b, tuple):
        return tuple(a) == tuple(b)
    return abs(float(a) - float(b)) <= 1e-12 * max(1.0, abs(float(b)))


@dataclass
class DetectionReport:
    out_dir: Path
    records: list[dict[str, Any]]
    rows: list[dict[str, Any]]
    sweep_rows: list[dict[str, Any]]
    wall_time_s: float


def detection_report(
    env_ids: Sequence[str] | None = None,
    seeds: Sequence[int] = (0, 1, 2),
    *,
    detectors: Sequence[str] = ("flow",),
    sweep: Mapping[str, Sequence[Any]] | None = None,
    sweep_env_ids: Sequence[str] | None = None,
    sweep_seeds: Sequence[int] | None = None,
    env_kwargs: Mapping[str, Any] | None = None,
    out_dir: str | Path | None = None,
    force: bool = False,
    workers: int | None = None,
    make_plots: bool = True,
    progress: bool = True,
    late_s: float = DEFAULT_LATE_S,
    merge_gap_s: float = DEFAULT_MERGE_GAP_S,
) -> DetectionReport:
    """Run the baseline on ``env_ids`` x ``seeds`` and the sweep, score, and write the report folder.

    ``detectors``: plug-ins run alongside ("flow", "module:attr"; the paper's own detector is always scored, and
    always re-run as a plug-in to check that it reproduces the controller's detections). ``sweep``: axis -> values
    (:data:`DEFAULT_SWEEP` if None; {} for none), on ``sweep_env_ids`` (default :data:`DEFAULT_SWEEP_TASKS` among
    ``env_ids``, else the first of them) with ``sweep_seeds`` (default: the first seed).
    """
    t0 = time.perf_counter()
    ids = [normalize_env_id(e) for e in (env_ids or DEFAULT_TASKS)]
    seeds = [int(s) for s in seeds]
    if not seeds:
        raise ValueError("seeds is empty")
    env_kwargs = dict(env_kwargs or {})
    for env_id in ids:
        check_env_kwargs(env_id, env_kwargs)
    specs = _detector_specs(detectors)
    sweep = dict(DEFAULT_SWEEP) if sweep is None else dict(sweep)
    if sweep_env_ids is None:
        sweep_ids = [e for e in DEFAULT_SWEEP_TASKS if e in ids] or ids[:1]
    else:
        sweep_ids = [normalize_env_id(e) for e in sweep_env_ids]
    sweep_seed_list = [int(s) for s in (sweep_seeds if sweep_seeds is not None else seeds[:1])]
    points_by_task = {e: sweep_points(sweep, _defaults(e)) for e in sweep_ids} if sweep else {}
    for env_id, points in points_by_task.items():
        for p in points:
            check_env_kwargs(env_id, {**env_kwargs, **p.env_kwargs})
    workers = (os.cpu_count() or 1) if workers is None else int(workers)
    if workers < 0:
        raise ValueError(f"workers must be >= 0, got {workers}")
    out = prepare_out_dir(out_dir if out_dir is not None else default_out_dir("detection-report"), force,
                          managed=(*OUTPUT_FILES, "plots"))

    jobs: list[DetectionJob] = []
    for env_id in ids:
        for s in seeds:
            jobs.append(DetectionJob(env_id, s, env_kwargs, {}, specs, "default", len(jobs)))
    main_ids = set(ids)
    for env_id, points in points_by_task.items():
        if env_id not in main_ids:  # a sweep task outside the main run still needs its default point
            for s in sweep_seed_list:
                jobs.append(DetectionJob(env_id, s, env_kwargs, {}, specs, "default", len(jobs)))
        for p in points:
            for s in sweep_seed_list:
                jobs.append(DetectionJob(env_id, s, {**env_kwargs, **p.env_kwargs}, dict(p.controller_kwargs),
                                         specs, p.label, len(jobs)))
        main_seeds = set(seeds) if env_id in main_ids else set()
        for s in sweep_seed_list:
            if s not in main_seeds and env_id in main_ids:
                jobs.append(DetectionJob(env_id, s, env_kwargs, {}, specs, "default", len(jobs)))
    _write_config(out, ids, seeds, specs, sweep, sweep_ids, sweep_seed_list, env_kwargs, workers,
                  late_s, merge_gap_s)

    records: list[dict[str, Any]] = []
    with (
        Progress(len(jobs), f"detection report ({workers or 'no'} worker processes)", enabled=progress) as bar,
        (out / "episodes.jsonl").open("w") as live,
    ):
        for record in _run(jobs, workers):
            records.append(record)
            write_jsonl_line(live, record)
            bar.update(f"{short_name(record['env_id'])} seed {record['seed']} {record['point']}: "
                       f"{record['controller']['slip_count']} slips, {record['wall_time_s']:.0f} s")
    records.sort(key=lambda r: r["index"])
    write_jsonl(out / "episodes.jsonl", records)

    score_kwargs = {"late_s": late_s, "merge_gap_s": merge_gap_s}
    rows = summarize(records, **score_kwargs)
    sweep_rows = pooled(records, sweep_ids, sweep_seed_list, **score_kwargs) if points_by_task else []
    rows_default = [r for r in rows if r["point"] == "default"]
    write_rows_csv(out / "scores.csv", rows + sweep_rows)  # per task at every point, then pooled over the sweep
    ratios = ratio_spread(records)
    write_ratios_csv(out / "ratios.csv", ratios)
    wall = time.perf_counter() - t0
    (out / "report.md").write_text(_markdown(rows_default, sweep_rows, ratios, records, seeds, sweep_ids,
                                             sweep_seed_list, specs, wall, workers, late_s, merge_gap_s))
    if make_plots:
        from vt_gym.evaluation import detection_plots

        plot_dir = out / "plots"
        plot_dir.mkdir(exist_ok=True)
        shown: set[str] = set()
        for r in records:
            if r["point"] == "default" and r["env_id"] not in shown:
                shown.add(r["env_id"])
                detection_plots.timeline_plot(r, plot_dir / f"timeline_{short_name(r['env_id'])}.png")
        if sweep_rows:
            detection_plots.sweep_plot(sweep_rows, plot_dir / "sweep_precision_recall.png", _defaults(sweep_ids[0]))
    if progress:
        print(f"detection report: {len(records)} episodes in {wall:.0f} s; results in {out}", file=sys.stderr)
    return DetectionReport(out, records, rows_default, sweep_rows, wall)


def _detector_specs(detectors: Sequence[str]) -> tuple[DetectorSpec, ...]:
    names = [d for d in detectors if d not in ("none", "paper")]
    specs = [resolve_detector("paper")]  # the replica, for the equivalence check
    for d in dict.fromkeys(names):
        spec = resolve_detector(d)
        if spec.name == "paper":
            raise ValueError(f"detector {d!r}: the name 'paper' is the paper's own detector; rename the attribute")
        specs.append(spec)
    return tuple(specs)


def _run(jobs: Sequence[DetectionJob], workers: int) -> Iterator[dict[str, Any]]:
    if workers == 0 or len(jobs) == 1:
        for job in jobs:
            yield run_detection_episode(job)
        return
    from vt_gym.evaluation.backends import run_in_pool

    yield from run_in_pool(run_detection_episode, jobs, workers)




def _markdown(rows: Sequence[Mapping[str, Any]], sweep_rows: Sequence[Mapping[str, Any]],
              ratios: Sequence[Mapping[str, Any]], records: Sequence[Mapping[str, Any]], seeds: Sequence[int],
              sweep_ids: Sequence[str],
              sweep_seeds: Sequence[int], specs: Sequence[DetectorSpec], wall_s: float, workers: int,
              late_s: float, merge_gap_s: float) -> str:
    agree = [r for r in rows if r["detector"] == "paper" and r["replica_agrees"] is not None]
    replica = (f"the paper's detector re-run as a plug-in on the same frames and references reproduced the "
               f"controller's touches and slips in {sum(r['replica_agrees'] * r['episodes'] for r in agree):.0f} of "
               f"{sum(r['episodes'] for r in agree)} episodes") if agree else "no replica check"
    threshold = records[0]["slip_speed_threshold_m_s"] if records else float("nan")
    min_duration = records[0]["slip_min_duration_s"] if records else float("nan")
    lines = [
        "# Detection report: the paper's touch/slip detector against the simulator's ground truth",
        "",
        f"Baseline (the paper's controller, default parameters), seeds {list(seeds)}; plug-ins "
        f"{[s.name for s in specs if s.name != 'paper'] or 'none'}. Slip is scored per grasp (either finger slips; "
        "either sensor detects, as the controller reacts), during the controller's MANIPULATE frames; counts are "
        "summed over the episodes, latencies pooled.",
        "",
        *summary_markdown(rows),
        "",
        f"- true slip: ground-truth `slipping` (slip speed above {1000 * threshold:g} mm/s for "
        f"{1000 * min_duration:.1f} ms) on either finger, runs less than {1000 * merge_gap_s:.0f} ms apart joined; "
        "scored if it overlaps a MANIPULATE frame (or starts within the truth's own delay after one)",
        f"- a detection counts for a slip from the truth's delay before its onset to {1000 * late_s:.0f} ms after "
        "its onset or its end, whichever is later; one per slip (more are duplicates, not false positives)",
        "- latency: from the slip's onset to the detection (negative: before the truth flag rose); touch latency "
        "per finger from its first pad contact (Bullet normal force > 0) to the detector's touch on that sensor; a "
        "false touch is a detected touch before that finger's first contact",
        f"- {replica}",
        f"- wall time {wall_s:.0f} s for {len(records)} episodes ("
        f"{'in one process' if workers == 0 else f'{workers} worker processes'}, "
        f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores)",
        "",
        "## The change ratio while slipping and while holding",
        "",
        "The paper's change ratio in the controller's MANIPULATE frames (the larger of the two sensors'), where a "
        "finger truly slips and where neither does, the seeds pooled: a slip threshold separates the two only "
        "where the holding frames stay below it and the slips rise above it.",
        "",
        *ratio_markdown(ratios),
        "",
    ]
    if sweep_rows:
        lines += [
            f"## Sweep (one parameter at a time; {', '.join(short_name(e) for e in sweep_ids)}, "
            f"seeds {list(sweep_seeds)}, pooled)",
            "",
            "The controller runs with the point's parameters, so its own episodes (when and how often it reacts) "
            "change with them; the flow plug-in keeps its own threshold.",
            "",
            *sweep_markdown(sweep_rows),
            "",
        ]
    return "\n".join(lines) + "\n"


def _write_config(out: Path, ids: Sequence[str], seeds: Sequence[int], specs: Sequence[DetectorSpec],
                  sweep: Mapping[str, Sequence[Any]], sweep_ids: Sequence[str], sweep_seeds: Sequence[int],
                  env_kwargs: Mapping[str, Any], workers: int, late_s: float, merge_gap_s: float) -> None:
    import vt_gym

    config = {
        "env_ids": list(ids), "seeds": list(seeds), "detectors": [s.target for s in specs],
        "sweep": {k: [list(v) if isinstance(v, tuple) else v for v in vals] for k, vals in sweep.items()},
        "sweep_env_ids": list(sweep_ids), "sweep_seeds": list(sweep_seeds), "env_kwargs": dict(env_kwargs),
        "scoring": {"late_s": late_s, "merge_gap_s": merge_gap_s, "early_s": "slip_min_duration_s of each episode"},
        "workers": workers, "vt_gym_version": vt_gym.__version__, "python": platform.python_version(),
        "machine": platform.processor() or platform.machine(), "cpu_count": os.cpu_count(),
        "started": time.strftime("%Y-%m-%dT%H:%M:%S"),
    }
    (out / "config.json").write_text(json.dumps(config, indent=2, default=str) + "\n")
