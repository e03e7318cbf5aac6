"""Reading the committed result files the docs' tables are generated from (CSV and JSON, no pandas)."""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any


def read_csv(path: Path) -> list[dict[str, str]]:
    """The rows of a CSV file as dicts (the paper's Table I, which has comment lines, is read by
    vt_gym.evaluation.paper.load_table1)."""
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def read_json(path: Path) -> Any:
    return json.loads(path.read_text())


def number(text: str | None) -> float | None:
    """A CSV cell as a float, None when empty."""
    return None if text in (None, "") else float(text)


def short_task(env_id: str) -> str:
    """``vt_gym/LiftGlass-v0`` -> ``LiftGlass``."""
    return env_id.split("/")[-1].removesuffix("-v0")


def reference_steps_per_s(runs: list[dict]) -> float:
    """panda-gym's steps per second over several reference runs (those bracketing a task, or all of a bench run):
    total steps over total env time, so a load that changed during the task weighs in on both sides."""
    return sum(r["steps"] for r in runs) / sum(r["step_s"] + r["reset_s"] for r in runs)
