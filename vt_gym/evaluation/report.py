"""Per-task summaries of evaluated episodes next to the paper's Table I: summary.csv (machine) and summary.md (human).

Every row pairs our mean +- std with the paper's; success and damage rates come with Wilson 95% intervals.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from vt_gym.evaluation.paper import METRICS, PaperRow
from vt_gym.evaluation.stats import mean_std, wilson_interval

SUMMARY_FIELDS = (
    "env_id",
    "experiment",
    "episodes",
    "success_rate",
    "success_ci_low",
    "success_ci_high",
    "damage_rate",
    "damage_ci_low",
    "damage_ci_high",
    "drop_rate",
    "unstable_rate",
    "truncated_rate",
    *(f"{m}_{s}" for m in METRICS for s in ("mean", "std", "paper_mean", "paper_std")),
    "peak_squeeze_force_n_mean",
    "simulated_s_total",
    "wall_time_s_total",
    "real_time_factor",
    "subtasks",
    "subtask_success_rate",
)


def strict_json(value: Any) -> Any:
    """NaN/inf -> null so every line is strict JSON (jq, pandas, browsers), not Python's NaN extension."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, Mapping):
        return {k: strict_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [strict_json(v) for v in value]
    return value


def write_jsonl_line(fh: Any, record: Mapping[str, Any]) -> None:
    """Append one record and flush, so an interrupted run keeps every finished episode."""
    fh.write(json.dumps(strict_json(record), allow_nan=False) + "\n")
    fh.flush()


def write_jsonl(path: Path, records: Iterable[Mapping[str, Any]]) -> None:
    with path.open("w") as fh:
        for record in records:
            write_jsonl_line(fh, record)


def read_jsonl(path: Path) -> list[dict[str, Any]]:
    return [json.loads(line) for line in Path(path).read_text().splitlines() if line.strip()]


def summarize(records: Sequence[Mapping[str, Any]], paper: Mapping[str, PaperRow]) -> list[dict[str, Any]]:
    """One row per env id (in first-seen order) with our statistics and the paper's."""
    by_task: dict[str, list[Mapping[str, Any]]] = {}
    for r in records:
        by_task.setdefault(r["env_id"], []).append(r)
    rows = []
    for env_id, eps in by_task.items():
        n = len(eps)
        ref = paper.get(env_id)
        row: dict[str, Any] = {"env_id": env_id, "experiment": ref.experiment if ref else "", "episodes": n}
        for name, flag in (("success", "success"), ("damage", "damaged")):
            k = sum(bool(e[flag]) for e in eps)
            low, high = wilson_interval(k, n)
            row.update({f"{name}_rate": k / n, f"{name}_ci_low": low, f"{name}_ci_high": high})
        for name, flag in (("drop", "dropped"), ("unstable", "unstable"), ("truncated", "truncated")):
            row[f"{name}_rate"] = sum(bool(e[flag]) for e in eps) / n
        # Table I's quantities over the subtasks (one per episode; one per berry for the bunch, as the paper's row):
        # every subtask that started; the ones never started count as failures in the subtask success rate.
        subtasks = [s for e in eps for s in e.get("subtasks") or ()]
        samples = [s for s in subtasks if s["outcome"] != "pending"]
        row["subtasks"] = len(subtasks)
        row["subtask_success_rate"] = sum(s["success"] for s in subtasks) / len(subtasks) if subtasks else math.nan
        for m in METRICS:
            mean, std, _ = mean_std([e.get(m) for e in samples])
            row.update({f"{m}_mean": mean, f"{m}_std": std})
            row[f"{m}_paper_mean"] = ref.mean[m] if ref else math.nan
            row[f"{m}_paper_std"] = ref.std[m] if ref else math.nan
        row["peak_squeeze_force_n_mean"] = mean_std([e.get("peak_squeeze_force_n") for e in eps])[0]
        sim = sum(_finite_or_zero(e.get("simulated_s")) for e in eps)
        wall = sum(_finite_or_zero(e.get("wall_time_s")) for e in eps)
        row.update(
            {"simulated_s_total": sim, "wall_time_s_total": wall, "real_time_factor": sim / wall if wall else math.nan}
        )
        rows.append(row)
    return rows


def _finite_or_zero(v: Any) -> float:
    return float(v) if v is not None and math.isfinite(float(v)) else 0.0


def write_summary_csv(path: Path, rows: Sequence[Mapping[str, Any]]) -> None:
    _write_csv(path, SUMMARY_FIELDS, rows, _csv_value)


def _write_csv(path: Path, fields: Sequence[str], rows: Iterable[Mapping[str, Any]], cell: Any) -> None:
    """``rows`` as CSV columns ``fields``, each value formatted by ``cell``."""
    with path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=fields)
        writer.writeheader()
        for row in rows:
            writer.writerow({k: cell(row.get(k)) for k in fields})


# The per-episode table (episodes.csv): every scalar outcome of an episode, none of its wall-clock timings (they
# differ between machines and runs), in full precision (repr), so that a committed table can be compared with a
# re-run episode exactly.
EPISODE_FIELDS = (
    "env_id", "seed", "policy", "success", "damaged", "damage_cause", "dropped", "unstable", "truncated", "steps",
    "simulated_s", "duration_s", "touch_width_m", "touch_time_s", "final_width_m", "compression_pct", "slips",
    "peak_squeeze_force_n", "episode_return",
)


def write_episodes_csv(path: Path, records: Iterable[Mapping[str, Any]]) -> None:
    """One row per episode with the EPISODE_FIELDS (None and NaN as empty cells, floats in full precision)."""
    _write_csv(path, EPISODE_FIELDS, records, _exact_csv_value)


def read_episodes_csv(path: Path) -> list[dict[str, Any]]:
    """The rows of an episodes.csv, typed back: bools, ints, floats (None for empty cells), strings."""
    types = {"seed": int, "steps": int, "slips": int}
    bools = {"success", "damaged", "dropped", "unstable", "truncated"}
    texts = {"env_id", "policy", "damage_cause"}
    rows = []
    with Path(path).open(newline="") as fh:
        for raw in csv.DictReader(fh):
            row: dict[str, Any] = {}
            for k, v in raw.items():
                if k in texts:
                    row[k] = v
                elif v == "":
                    row[k] = None
                elif k in bools:
                    row[k] = v == "True"
                else:
                    row[k] = types.get(k, float)(v)
            rows.append(row)
    return rows


def _exact_csv_value(v: Any) -> Any:
    if isinstance(v, float):
        return "" if math.isnan(v) else repr(v)
    return "" if v is None else v


def _csv_value(v: Any) -> Any:
    if isinstance(v, float):
        return "" if math.isnan(v) else f"{v:.6g}"
    return v


def _pm(mean: float, std: float, digits: int = 2) -> str:
    if mean is None or math.isnan(mean):
        return "n/a"
    return f"{mean:.{digits}f} ± {std:.{digits}f}"


def _rate(rate: float, low: float, high: float) -> str:
    return f"{100 * rate:.0f}% [{100 * low:.0f}, {100 * high:.0f}]"


def summary_markdown(rows: Sequence[Mapping[str, Any]], *, title: str = "Evaluation", notes: Sequence[str] = ()) -> str:
    """The Table I layout (sim | paper for each metric) plus success and damage rates."""
    lines = [
        f"# {title}",
        "",
        "Mean ± population std per task (as the paper's Table I); rates with Wilson 95% intervals.",
        "",
        "| task | episodes | success | damage | duration [s] sim | paper | % compression sim | paper "
        "| # slips sim | paper |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        cells = [
            r["env_id"],
            str(r["episodes"]) + (f" ({r['subtasks']} subtasks)" if r.get("subtasks", 0) > r["episodes"] else ""),
            _rate(r["success_rate"], r["success_ci_low"], r["success_ci_high"]),
            _rate(r["damage_rate"], r["damage_ci_low"], r["damage_ci_high"]),
        ]
        for m in METRICS:
            cells += [_pm(r[f"{m}_mean"], r[f"{m}_std"]), _pm(r[f"{m}_paper_mean"], r[f"{m}_paper_std"])]
        lines.append("| " + " | ".join(cells) + " |")
    lines.append("")
    lines += [f"- {note}" for note in notes]
    return "\n".join(lines) + "\n"
