"""``vt-gym sweep``: a robustness study, one task parameter varied at a time, the policy evaluated at every value.

``vary`` gives factors on each task's own value (``friction=0.7,1.0,1.3``: -30 %, the task's value, +30 %), ``values``
absolute values (``tactile_noise_std=3,7,12``). Each point (parameter, value) is one ``evaluate`` run into its own
folder ``<out>/<parameter>=<value>/``; the sweep's table (``sweep.csv``, ``sweep.md``: success, damage, slips,
compression and duration per task and value) and plot (``sweep.png``) are rebuilt from them. Resumable: rerun the
same command and the points already finished are read back, not run again; a folder that holds another sweep, or
anything else, is refused, and nothing is overwritten.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from vt_gym.evaluation.runner import default_out_dir, episode_seeds, evaluate
from vt_gym.evaluation.selection import check_env_kwargs, select_env_ids, short_name, task_spec_of

SWEEP_CONFIG = "sweep_config.json"
COLUMNS = ("parameter", "setting", "env_id", "value", "episodes", "success_rate", "damage_rate", "slips_mean",
           "compression_pct_mean", "duration_s_mean")


@dataclass(frozen=True)
class SweepPoint:
    """One parameter at one setting: a factor on each task's value (``factor``) or an absolute value."""

    parameter: str
    setting: float
    factor: bool

    @property
    def label(self) -> str:
        return f"{self.parameter}=x{self.setting:g}" if self.factor else f"{self.parameter}={self.setting:g}"

    def value_for(self, env_id: str) -> float:
        """The parameter's value in this point for one task (a factor scales the task's own value)."""
        return self.setting * task_value(env_id, self.parameter) if self.factor else self.setting


def task_value(env_id: str, parameter: str) -> float:
    """A task's value of a real-valued parameter: its object's (defaults resolved) or its spec's."""
    import vt_gym  # noqa: F401 - registers the ids
    from vt_gym.environment.randomization import object_values

    spec = task_spec_of(env_id)
    values = object_values(spec)
    if parameter in values:
        return values[parameter]
    names = spec.override_names()
    if parameter not in names:
        raise ValueError(f"sweep: unknown parameter {parameter!r} for {env_id}; allowed: {sorted(names)}")
    group, field_name = names[parameter]
    holder = {"object": spec.object_params, "tactile": spec.tactile}.get(group)
    value = holder.get(field_name) if holder is not None else getattr(getattr(spec, group), field_name, None)
    if group == "tactile" and value is None:
        value = spec.tactile_spec.value(field_name)
    if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
        raise ValueError(f"sweep: {parameter} of {env_id} is not a real number ({value!r}); give --values instead")
    return float(value)


def parse_points(vary: Sequence[str] = (), values: Sequence[str] = ()) -> list[SweepPoint]:
    """``["friction=0.7,1.0,1.3"]`` (factors) and ``["tactile_noise_std=3,7"]`` (absolute) -> the sweep's points."""
    points: list[SweepPoint] = []
    for items, factor in ((vary, True), (values, False)):
        for item in items:
            name, sep, text = item.partition("=")
            try:
                settings = [float(v) for v in text.split(",")] if sep and name.strip() else []
            except ValueError:
                settings = []
            if not settings or not all(math.isfinite(s) for s in settings):
                raise ValueError(f"sweep: expected name=v1,v2,... with numbers, got {item!r}")
            if factor and any(s <= 0.0 for s in settings):
                raise ValueError(f"sweep: factors must be > 0, got {item!r}")
            points += [SweepPoint(name.strip(), s, factor) for s in settings]
    if not points:
        raise ValueError("sweep: nothing to vary; give --vary name=f1,f2,... or --values name=v1,v2,...")
    return points


@dataclass
class SweepResult:
    out_dir: Path
    rows: list[dict[str, Any]]
    ran: list[str]  # (point, task) runs made now; the others were read back


def sweep(env_ids: Sequence[str] | None, points: Sequence[SweepPoint], *, seeds: Sequence[int] | None = None,
          repetitions: int = 2, seed: int = 100, policy: str = "baseline", workers: int | None = None,
          env_kwargs: Mapping[str, Any] | None = None, policy_kwargs: Mapping[str, Any] | None = None,
          out_dir: str | Path | None = None, make_plots: bool = True, progress: bool = True) -> SweepResult:
    """Evaluate ``policy`` on ``env_ids`` (ids or short names; default the Table I tasks and the bunch) at every
    point; by default on seeds 100 and 101, which no test uses."""
    env_ids, _ = select_env_ids(env_ids)
    run_seeds = episode_seeds(seed, repetitions, seeds)
    for point in points:  # every task accepts every value, before anything is written
        for env_id in env_ids:
            check_env_kwargs(env_id, {**(env_kwargs or {}), point.parameter: point.value_for(env_id)})
    out = Path(out_dir) if out_dir is not None else default_out_dir("sweep")
    config = {"env_ids": list(env_ids), "seeds": run_seeds, "policy": policy, "env_kwargs": dict(env_kwargs or {}),
              "policy_kwargs": dict(policy_kwargs or {}), "points": [p.label for p in points]}
    _claim(out, config)
    rows: list[dict[str, Any]] = []
    ran: list[str] = []
    for point in points:
        for env_id in env_ids:  # one evaluate per task and point: each task has its own value of a factor
            folder = out / point.label / short_name(env_id)
            summary = folder / "summary.csv"  # written last by evaluate: its presence means the run finished
            if not summary.is_file():
                ran.append(f"{point.label} {short_name(env_id)}")
                evaluate(policy, [env_id], seeds=run_seeds, workers=workers, out_dir=folder,
                         policy_kwargs=policy_kwargs,
                         env_kwargs={**(env_kwargs or {}), point.parameter: point.value_for(env_id)},
                         force=True, make_plots=False, progress=progress)  # force: only an unfinished run of ours
            rows.append(_row(point, env_id, summary))
    _write_tables(out, rows)
    if make_plots:
        _plot(out / "sweep.png", rows)
    return SweepResult(out, rows, ran)


def _claim(out: Path, config: Mapping[str, Any]) -> None:
    """A new folder, or this same sweep's (resume); anything else is refused."""
    marker = out / SWEEP_CONFIG
    if out.exists() and any(out.iterdir()):
        if not marker.is_file():
            raise FileExistsError(f"sweep folder {out} exists and holds something else; choose another --out")
        if json.loads(marker.read_text()) != json.loads(json.dumps(config)):
            raise FileExistsError(f"sweep folder {out} holds another sweep ({marker}); choose another --out")
        return
    out.mkdir(parents=True, exist_ok=True)
    marker.write_text(json.dumps(config, indent=2) + "\n")


def _row(point: SweepPoint, env_id: str, summary: Path) -> dict[str, Any]:
    with summary.open() as fh:
        (stats,) = [r for r in csv.DictReader(fh) if r["env_id"] == env_id]
    row: dict[str, Any] = {"parameter": point.parameter, "setting": point.label.split("=", 1)[1], "env_id": env_id,
                           "value": point.value_for(env_id), "episodes": int(stats["episodes"])}
    for key in COLUMNS[5:]:
        row[key] = float(stats[key])
    return row


def _write_tables(out: Path, rows: Sequence[Mapping[str, Any]]) -> None:
    with (out / "sweep.csv").open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    lines = ["| parameter | setting | task | value | episodes | success | damage | slips | % compression "
             "| duration [s] |", "|---|---|---|---|---|---|---|---|---|---|"]
    lines += [f"| {r['parameter']} | {r['setting']} | {short_name(r['env_id'])} | {r['value']:.4g} | {r['episodes']} | "
              f"{r['success_rate']:.0%} | {r['damage_rate']:.0%} | {r['slips_mean']:.1f} | "
              f"{r['compression_pct_mean']:.1f} | {r['duration_s_mean']:.1f} |" for r in rows]
    (out / "sweep.md").write_text("\n".join(lines) + "\n")


def _plot(path: Path, rows: Sequence[Mapping[str, Any]]) -> None:
    from vt_gym.evaluation.plots import _pyplot

    plt = _pyplot()
    parameters = list(dict.fromkeys(r["parameter"] for r in rows))
    fig, axes = plt.subplots(2, len(parameters), figsize=(4.0 * len(parameters), 5.5), squeeze=False)
    for j, parameter in enumerate(parameters):
        mine = [r for r in rows if r["parameter"] == parameter]
        for env_id in dict.fromkeys(r["env_id"] for r in mine):
            task = [r for r in mine if r["env_id"] == env_id]
            x = [float(r["setting"].lstrip("x")) for r in task]
            axes[0][j].plot(x, [100 * r["success_rate"] for r in task], "o-", label=short_name(env_id))
            axes[1][j].plot(x, [r["slips_mean"] for r in task], "o-", label=short_name(env_id))
        factor = mine[0]["setting"].startswith("x")
        axes[1][j].set_xlabel(f"{parameter} ({'factor on the task value' if factor else 'value'})")
        axes[0][j].set_ylabel("success [%]")
        axes[1][j].set_ylabel("slips (tightenings)")
        axes[0][j].set_ylim(-5, 105)
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


