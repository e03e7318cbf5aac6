"""``compare``: two policies on identical tasks, seeds and env parameters, side by side with 95% intervals.

Each policy gets a full evaluation folder (a/ and b/, as ``evaluate`` writes them); the comparison adds
comparison.csv, comparison.md and comparison.png. Rates use Wilson intervals, means Student's t (see stats.py).
Both policies run on identical worlds: the same tasks, seeds and physical parameters. How each policy observes the
world (the DIGIT image size, ``observation`` images/features) is its own: it does not change the physics, and a
model must see what it was trained on while the paper's controller keeps its 320x240 images. The reward
(``reward_*``, what a learner was paid) is shared like the world's parameters, so both returns are on one scale.
A model's training horizon (``max_episode_steps``, often shorter than the task's) is not imposed on either: the
task's own applies unless the user sets one. Any other parameter the two policies need differently cannot be
compared on identical worlds.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from vt_gym.evaluation.policy_spec import PolicySpec, resolve_policy
from vt_gym.evaluation.runner import EvaluationResult, evaluate, prepare_out_dir
from vt_gym.evaluation.selection import short_name
from vt_gym.evaluation.stats import t_interval, wilson_interval

RATES = (("success_rate", "success"), ("damage_rate", "damaged"))
MEANS = ("duration_s", "compression_pct", "slips", "episode_return")
ALL_TASKS = "all tasks"
FIELDS = ("task", "metric", "a_value", "a_ci_low", "a_ci_high", "a_n", "b_value", "b_ci_low", "b_ci_high", "b_n")


@dataclass
class CompareResult:
    out_dir: Path
    rows: list[dict[str, Any]]
    a: EvaluationResult
    b: EvaluationResult


# Per-policy env parameters: how a policy observes, never the world itself.
PER_POLICY_PREFIXES = ("observation",)
PER_POLICY_KEYS = frozenset({"tactile_width", "tactile_height"})
# A learner's training horizon: the comparison runs the task's own (or the user's).
TRAINING_ONLY_KEYS = frozenset({"max_episode_steps"})


def is_per_policy(key: str) -> bool:
    return key in PER_POLICY_KEYS or key.startswith(PER_POLICY_PREFIXES)


def _is_world(key: str) -> bool:
    """A parameter both policies must share: neither how one observes nor a learner's training horizon."""
    return not is_per_policy(key) and key not in TRAINING_ONLY_KEYS


def _shared_env_kwargs(a: PolicySpec, b: PolicySpec, user: Mapping[str, Any]) -> dict[str, Any]:
    """The world's parameters (and reward) both policies run on; each policy's own observation keys stay its own."""
    for key in set(a.env_kwargs) & set(b.env_kwargs):
        if a.env_kwargs[key] != b.env_kwargs[key] and key not in user and _is_world(key):
            raise ValueError(
                f"policies need different env parameter {key}: {a.name} {a.env_kwargs[key]!r}, "
                f"{b.name} {b.env_kwargs[key]!r}; they cannot run on identical envs"
            )
    world = {k: v for k, v in {**a.env_kwargs, **b.env_kwargs}.items() if _is_world(k)}
    return {**world, **user}


def compare(
    policy_a: str | Callable[..., Any] | PolicySpec = "baseline",
    policy_b: str | Callable[..., Any] | PolicySpec = "scripted",
    env_ids: Sequence[str] | None = None,
    *,
    repetitions: int = 3,
    seed: int = 0,
    seeds: Sequence[int] | None = None,
    workers: int | None = None,
    backend: str = "local",
    env_kwargs: Mapping[str, Any] | None = None,
    out_dir: str | Path,
    force: bool = False,
    progress: bool = True,
) -> CompareResult:
    """Evaluate both policies on the same tasks and seeds and write the side-by-side comparison."""
    spec_a, spec_b = resolve_policy(policy_a), resolve_policy(policy_b)
    shared = _shared_env_kwargs(spec_a, spec_b, dict(env_kwargs or {}))
    out = prepare_out_dir(out_dir, force, managed=("a", "b", "comparison.csv", "comparison.md", "comparison.png"))
    common = dict(
        env_ids=env_ids,
        repetitions=repetitions,
        seed=seed,
        seeds=seeds,
        workers=workers,
        backend=backend,
        env_kwargs=shared,
        progress=progress,
    )
    res_a = evaluate(spec_a, out_dir=out / "a", title=f"A: {spec_a.name}", **common)
    res_b = evaluate(spec_b, out_dir=out / "b", title=f"B: {spec_b.name}", **common)
    rows = comparison_rows(res_a.records, res_b.records)
    _write_csv(out / "comparison.csv", rows)
    own = {spec.name: {k: v for k, v in spec.env_kwargs.items() if is_per_policy(k) and k not in shared}
           for spec in (spec_a, spec_b)}
    (out / "comparison.md").write_text(comparison_markdown(rows, spec_a.name, spec_b.name, res_a, shared, own))
    comparison_plot(rows, spec_a.name, spec_b.name, out / "comparison.png")
    return CompareResult(out, rows, res_a, res_b)


def _stats(episodes: Sequence[Mapping[str, Any]], metric: str) -> tuple[float, float, float, int]:
    for name, flag in RATES:
        if metric == name:
            k, n = sum(bool(e[flag]) for e in episodes), len(episodes)
            low, high = wilson_interval(k, n)
            return (k / n if n else math.nan), low, high, n
    values = [e.get(metric) for e in episodes]
    values = [float(v) for v in values if v is not None and math.isfinite(float(v))]
    if not values:
        return math.nan, math.nan, math.nan, 0
    low, high = t_interval(values)
    return sum(values) / len(values), low, high, len(values)


def comparison_rows(a: Sequence[Mapping[str, Any]], b: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """One row per (task, metric), then the rates over all tasks pooled."""
    tasks = list(dict.fromkeys(r["env_id"] for r in [*a, *b]))
    groups = [(t, [r for r in a if r["env_id"] == t], [r for r in b if r["env_id"] == t]) for t in tasks]
    rows = []
    for task, ea, eb in groups:
        for metric in (*(m for m, _ in RATES), *MEANS):
            rows.append(_row(task, metric, ea, eb))
    if len(tasks) > 1:
        for metric, _ in RATES:
            rows.append(_row(ALL_TASKS, metric, a, b))
    return rows


def _row(task: str, metric: str, ea: Sequence[Mapping[str, Any]], eb: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    row: dict[str, Any] = {"task": task, "metric": metric}
    for side, eps in (("a", ea), ("b", eb)):
        value, low, high, n = _stats(eps, metric)
        row.update({f"{side}_value": value, f"{side}_ci_low": low, f"{side}_ci_high": high, f"{side}_n": n})
    return row


def _write_csv(path: Path, rows: Sequence[Mapping[str, Any]]) -> None:
    with path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=FIELDS)
        writer.writeheader()
        for row in rows:
            writer.writerow({k: ("" if isinstance(v, float) and math.isnan(v) else v) for k, v in row.items()})


def _cell(row: Mapping[str, Any], side: str) -> str:
    v, lo, hi = row[f"{side}_value"], row[f"{side}_ci_low"], row[f"{side}_ci_high"]
    if math.isnan(v):
        return "n/a"
    if row["metric"].endswith("_rate"):
        return f"{100 * v:.0f}% [{100 * lo:.0f}, {100 * hi:.0f}]"
    return f"{v:.2f} [{lo:.2f}, {hi:.2f}]"


def comparison_markdown(
    rows: Sequence[Mapping[str, Any]], name_a: str, name_b: str, res_a: EvaluationResult, env_kwargs: Mapping,
    own: Mapping[str, Mapping[str, Any]] | None = None,
) -> str:
    """``own``: each policy's own observation parameters (see the module docstring), by policy name."""
    seeds = sorted({r["seed"] for r in res_a.records})
    own_lines = [f"- {name}'s own observation parameters: {dict(kw)}" for name, kw in (own or {}).items() if kw]
    lines = [
        f"# Comparison: A = {name_a}, B = {name_b}",
        "",
        f"Identical tasks, seeds {seeds} and env kwargs {dict(env_kwargs) or '{}'}. Value [95% interval]: "
        "Wilson for rates, Student's t for means.",
        *own_lines,
        "",
        "| task | metric | A | B |",
        "|---|---|---|---|",
    ]
    for r in rows:
        lines.append(f"| {r['task']} | {r['metric']} | {_cell(r, 'a')} | {_cell(r, 'b')} |")
    return "\n".join(lines) + "\n"


def comparison_plot(rows: Sequence[Mapping[str, Any]], name_a: str, name_b: str, path: Path) -> Path:
    """One panel per metric: per-task bars of A and B with their 95% intervals."""
    import numpy as np

    from vt_gym.evaluation.plots import _pyplot

    plt = _pyplot()
    metrics = list(dict.fromkeys(r["metric"] for r in rows))
    fig, axes = plt.subplots(2, math.ceil(len(metrics) / 2), figsize=(4 * math.ceil(len(metrics) / 2), 6.5))
    for ax, metric in zip(np.ravel(axes), metrics):
        sel = [r for r in rows if r["metric"] == metric]
        x = np.arange(len(sel))
        for offset, side, label in ((-0.2, "a", f"A: {name_a}"), (0.2, "b", f"B: {name_b}")):
            v = np.array([r[f"{side}_value"] for r in sel], dtype=float)
            lo = np.array([r[f"{side}_ci_low"] for r in sel], dtype=float)
            hi = np.array([r[f"{side}_ci_high"] for r in sel], dtype=float)
            err = np.nan_to_num(np.vstack([v - lo, hi - v]))
            ax.bar(x + offset, np.nan_to_num(v), 0.4, yerr=np.clip(err, 0, None), capsize=3, label=label)
        ax.set_xticks(x, [short_name(r["task"]) for r in sel], rotation=25, ha="right")
        ax.tick_params(axis="x", labelsize=7)
        ax.set_title(metric, fontsize=9)
    for ax in np.ravel(axes)[len(metrics) :]:
        ax.axis("off")
    np.ravel(axes)[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
