"""``evaluate``: run a policy on the Table I tasks, N seeds each, in parallel, and write a results folder.

The folder holds episodes.jsonl (one line per episode: every metric, seed, parameters, timings), episodes.csv (the same
episodes' scalar outcomes, one row each, without timings), summary.csv and
summary.md (mean +- std next to the paper's Table I), config.json (what was run, on what machine) and plots/ (Fig. 4
force trace, slips and compression bars, tactile strips). An existing non-empty folder is only reused with
``force=True``, so a finished evaluation is never silently overwritten.
"""

from __future__ import annotations

import dataclasses
import json
import os
import platform
import shutil
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from vt_gym.evaluation import plots
from vt_gym.evaluation.backends import check_backend, run_jobs
from vt_gym.evaluation.episode import EpisodeJob, EpisodeResult
from vt_gym.evaluation.paper import load_table1
from vt_gym.evaluation.policy_spec import PolicySpec, resolve_policy
from vt_gym.evaluation.progress import Progress
from vt_gym.evaluation.report import (
    summarize,
    summary_markdown,
    write_episodes_csv,
    write_jsonl,
    write_jsonl_line,
    write_summary_csv,
)
from vt_gym.evaluation.selection import check_env_kwargs, select_env_ids, short_name

OUTPUT_FILES = ("episodes.jsonl", "episodes.csv", "summary.csv", "summary.md", "config.json")


@dataclass
class EvaluationResult:
    out_dir: Path
    records: list[dict[str, Any]]
    summary: list[dict[str, Any]]
    wall_time_s: float
    simulated_s: float
    skipped: list[str] = field(default_factory=list)

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds of all episodes per wall second of the whole run (all workers together)."""
        return self.simulated_s / self.wall_time_s if self.wall_time_s > 0 else float("nan")


def default_out_dir(prefix: str = "evaluate") -> Path:
    return Path("results") / f"{prefix}-{time.strftime('%Y%m%d-%H%M%S')}"


def prepare_out_dir(out_dir: str | Path, force: bool, *, managed: Sequence[str] = (*OUTPUT_FILES, "plots")) -> Path:
    """Create ``out_dir``; if it exists and is not empty, refuse unless ``force`` (then clear our own outputs)."""
    path = Path(out_dir)
    if path.exists() and not path.is_dir():
        raise FileExistsError(f"results folder {path} exists and is not a folder")
    if path.is_dir() and any(path.iterdir()):
        if not force:
            raise FileExistsError(
                f"results folder {path} exists and is not empty; pass --force (force=True) to reuse it"
            )
        for name in managed:
            target = path / name
            if target.is_dir():
                shutil.rmtree(target)
            elif target.exists():
                target.unlink()
    path.mkdir(parents=True, exist_ok=True)
    return path


def episode_seeds(seed: int, repetitions: int, seeds: Sequence[int] | None) -> list[int]:
    """Explicit ``seeds``, else ``seed, seed+1, ...`` (the same seeds on every task, so two policies compare alike)."""
    if seeds is not None:
        out = [int(s) for s in seeds]
        if not out:
            raise ValueError("seeds is empty")
        return out
    if int(repetitions) != repetitions or repetitions < 1:
        raise ValueError(f"repetitions must be an integer >= 1, got {repetitions!r}")
    return [int(seed) + r for r in range(int(repetitions))]


def evaluate(
    policy: str | Callable[..., Any] | PolicySpec = "baseline",
    env_ids: Sequence[str] | None = None,
    *,
    repetitions: int = 3,
    seed: int = 0,
    seeds: Sequence[int] | None = None,
    workers: int | None = None,
    backend: str = "local",
    env_kwargs: Mapping[str, Any] | None = None,
    policy_kwargs: Mapping[str, Any] | None = None,
    out_dir: str | Path | None = None,
    force: bool = False,
    make_plots: bool = True,
    progress: bool = True,
    title: str = "",
) -> EvaluationResult:
    """Evaluate ``policy`` on ``env_ids`` (default: the seven Table I tasks and PickGrapeFromBunch-v0).

    ``policy``: "baseline" (the paper's controller), "scripted", a path to an SB3 .zip, "module:attr", or a picklable
    factory ``f(env) -> object with predict``. ``workers``: processes (default os.cpu_count(); 0 = this process).
    ``env_kwargs`` go to every ``gym.make`` (task parameters and ``max_episode_steps``), ``policy_kwargs`` to
    the policy's ``from_env``.
    """
    t0 = time.perf_counter()
    spec = resolve_policy(policy, policy_kwargs)
    ids, skipped = select_env_ids(env_ids)
    env_kwargs = dict(env_kwargs or {})
    for env_id in ids:
        check_env_kwargs(env_id, {**spec.env_kwargs, **env_kwargs})
    run_seeds = episode_seeds(seed, repetitions, seeds)
    workers = (os.cpu_count() or 1) if workers is None else workers
    check_backend(backend)
    if int(workers) != workers or workers < 0:
        raise ValueError(f"workers must be an integer >= 0, got {workers!r}")
    out = prepare_out_dir(out_dir if out_dir is not None else default_out_dir(), force)
    plot_dir = out / "plots"
    if make_plots:
        plot_dir.mkdir(exist_ok=True)
    jobs = [
        EpisodeJob(env_id, s, spec, env_kwargs, capture_strip=make_plots and k == 0, index=i * len(run_seeds) + k)
        for i, env_id in enumerate(ids)
        for k, s in enumerate(run_seeds)
    ]
    _write_config(out, spec, ids, skipped, run_seeds, env_kwargs, workers, backend)
    results: list[EpisodeResult] = []
    with (
        Progress(len(jobs), f"evaluate {spec.name} ({backend}, {workers} workers)", enabled=progress) as bar,
        (out / "episodes.jsonl").open("w") as live,
    ):
        for res in run_jobs(jobs, backend=backend, workers=workers):
            if res.strip and make_plots:
                name = short_name(res.record["env_id"])
                plots.tactile_strip(
                    res.strip, plot_dir / f"strip_{name}.png", title=f"{name} seed {res.record['seed']}"
                )
            if res.grasp_plans and make_plots:  # PickGrapeFromBunch-v0: the point cloud and grasps of each berry
                name = short_name(res.record["env_id"])
                for k, plan in enumerate(res.grasp_plans):
                    plots.grasp_plan_plot(
                        plan, plot_dir / f"grasps_{name}_{k + 1}.png",
                        title=f"{name} seed {res.record['seed']}, berry {k + 1}: {len(plan['grasps'])} collision-free "
                        "grasps in the approach cone (colour: score), chosen in red",
                    )
            res.strip = res.grasp_plans = None  # keep memory small: frames are on disk now
            results.append(res)
            write_jsonl_line(live, res.record)
            bar.update(_one_line(res.record))
    records = [r.record for r in sorted(results, key=lambda r: r.index)]
    write_jsonl(out / "episodes.jsonl", records)  # final order: task, then seed
    write_episodes_csv(out / "episodes.csv", records)
    rows = summarize(records, load_table1())
    write_summary_csv(out / "summary.csv", rows)
    wall = time.perf_counter() - t0
    simulated = sum(float(r["simulated_s"]) for r in records)
    notes = [
        f"policy: {spec.name}"
        + (f" with {dict(spec.overrides)}" if spec.overrides else "")
        + f"; seeds {run_seeds}; env kwargs {dict(spec.env_kwargs, **env_kwargs) or '{}'}",
        f"wall time {wall:.1f} s for {simulated:.1f} simulated s: overall real-time factor {simulated / wall:.2f} "
        f"({_workers_text(workers, backend)} on {platform.processor() or platform.machine()}, "
        f"{os.cpu_count()} cores)",
        "per subtask (one per episode; one per berry for the bunch, as the paper's row), from the env's task "
        "events, whatever the policy: duration from the hand at the pre-grasp pose to the subtask's end; "
        "% compression against the width at the grip (where the policy stopped closing); slips = tightenings "
        "after the grip",
    ]
    if skipped:
        notes.append(f"not registered in this build, skipped: {skipped}")
    (out / "summary.md").write_text(summary_markdown(rows, title=title or f"Evaluation of {spec.name}", notes=notes))
    if make_plots:
        _write_plots(plot_dir, records, rows)
    result = EvaluationResult(out, records, rows, wall, simulated, skipped)
    if progress:
        print(
            f"evaluated {len(records)} episodes in {wall:.1f} s wall, {simulated:.1f} s simulated: "
            f"real-time factor {result.real_time_factor:.2f}; results in {out}",
            file=sys.stderr,
        )
    return result


def _workers_text(workers: int, backend: str) -> str:
    return "in this process" if workers == 0 and backend == "local" else f"{workers} {backend} workers"




def _one_line(r: Mapping[str, Any]) -> str:
    outcome = (
        "success" if r["success"] else ("damaged" if r["damaged"] else ("truncated" if r["truncated"] else "fail"))
    )
    sim, rtf = r["simulated_s"], r["real_time_factor"]
    return f"{short_name(r['env_id'])} seed {r['seed']}: {outcome}, {sim:.1f} s sim, RTF {rtf:.2f}"


def _write_plots(plot_dir: Path, records: Sequence[Mapping[str, Any]], rows: Sequence[Mapping[str, Any]]) -> None:
    shown: set[str] = set()
    for r in records:
        if r["env_id"] not in shown:
            shown.add(r["env_id"])
            plots.force_trace_plot(r, plot_dir / f"force_{short_name(r['env_id'])}.png")
    plots.sim_vs_paper_bars(rows, "slips", "# slips", plot_dir / "slips.png")
    plots.sim_vs_paper_bars(rows, "compression_pct", "% compression", plot_dir / "compression.png")
    plots.sim_vs_paper_bars(rows, "duration_s", "duration [s]", plot_dir / "duration.png")


def _write_config(
    out: Path,
    spec: PolicySpec,
    ids: Sequence[str],
    skipped: Sequence[str],
    seeds: Sequence[int],
    env_kwargs: Mapping[str, Any],
    workers: int,
    backend: str,
) -> None:
    import vt_gym

    config = {
        "policy": {"kind": spec.kind, "name": spec.name, "algo": spec.algo, "overrides": dict(spec.overrides)},
        "env_ids": list(ids),
        "skipped_env_ids": list(skipped),
        "seeds": list(seeds),
        "env_kwargs": {**spec.env_kwargs, **env_kwargs},
        "workers": workers,
        "backend": backend,
        "vt_gym_version": vt_gym.__version__,
        "python": platform.python_version(),
        "machine": platform.processor() or platform.machine(),
        "cpu_count": os.cpu_count(),
        "started": time.strftime("%Y-%m-%dT%H:%M:%S"),
        "tasks": {env_id: _task_parameters(env_id, {**spec.env_kwargs, **env_kwargs}) for env_id in ids},
    }
    (out / "config.json").write_text(json.dumps(config, indent=2, default=str) + "\n")


def _task_parameters(env_id: str, env_kwargs: Mapping[str, Any]) -> dict[str, Any]:
    """Every physical parameter the episodes ran with (spec file plus overrides), for reproducing the run."""
    import gymnasium as gym

    from vt_gym.evaluation.selection import NON_SPEC_KWARGS
    from vt_gym.specs.task_spec import load_task

    task = (gym.spec(env_id).kwargs or {}).get("task")
    if task is None:
        return {}
    spec = load_task(task).with_overrides(**{k: v for k, v in env_kwargs.items() if k not in NON_SPEC_KWARGS})
    return dataclasses.asdict(spec)
