"""The paper's Table I (baselines/table1_paper.csv), keyed by our env id, for side-by-side reports."""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

from vt_gym.assets import asset_path

TABLE1_FILE = "table1_paper.csv"
# The seven Table I tasks in the paper's row order.
TABLE1_ENV_IDS = (
    "vt_gym/UnplugRoughConnector-v0",
    "vt_gym/UnplugSmoothConnector-v0",
    "vt_gym/LiftEgg-v0",
    "vt_gym/LiftGlass-v0",
    "vt_gym/DetachTomato-v0",
    "vt_gym/DetachWhiteGrape-v0",
    "vt_gym/DetachBlackGrape-v0",
)
# What ``vt-gym evaluate`` runs by default: Table I and the integrated pipeline of Sec. IV-B (its row is in the
# same file, three consecutive black grapes picked from a bunch).
DEFAULT_ENV_IDS = (*TABLE1_ENV_IDS, "vt_gym/PickGrapeFromBunch-v0")
METRICS = ("duration_s", "compression_pct", "slips")


@dataclass(frozen=True)
class PaperRow:
    env_id: str
    experiment: str
    task: str
    mean: dict[str, float]
    std: dict[str, float]


def load_table1(path: str | Path | None = None) -> dict[str, PaperRow]:
    """env id -> the paper's mean and std of duration_s, compression_pct and slips. ``#`` lines are comments."""
    path = Path(path) if path is not None else asset_path("baselines", TABLE1_FILE)
    with path.open(newline="") as fh:
        rows = csv.DictReader(line for line in fh if line.strip() and not line.lstrip().startswith("#"))
        table = {}
        for row in rows:
            table[row["env_id"]] = PaperRow(
                env_id=row["env_id"],
                experiment=row["experiment"],
                task=row["task"],
                mean={m: float(row[f"{m}_mean"]) for m in METRICS},
                std={m: float(row[f"{m}_std"]) for m in METRICS},
            )
    return table
