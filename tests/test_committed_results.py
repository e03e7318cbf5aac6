"""The committed Table I run (baselines/results/) is one run: its per-episode table gives its summary's numbers."""

from __future__ import annotations

import csv

import numpy as np
import pytest
from support import COMMITTED_EPISODES, committed_episodes

SUMMARY = COMMITTED_EPISODES.parent / "table1_sim.csv"
SINGLE_OBJECT = [  # one subtask per episode: the summary's means are the episodes' (the bunch's are per berry)
    row["env_id"] for row in csv.DictReader(SUMMARY.open()) if row["env_id"] != "vt_gym/PickGrapeFromBunch-v0"
]


@pytest.mark.parametrize("env_id", SINGLE_OBJECT)
def test_the_summary_is_the_mean_of_the_committed_episodes(env_id):
    (row,) = [r for r in csv.DictReader(SUMMARY.open()) if r["env_id"] == env_id]
    runs = committed_episodes(env_id)
    assert len(runs) == int(row["episodes"])
    assert np.mean([r["success"] for r in runs]) == pytest.approx(float(row["success_rate"]))
    for metric in ("slips", "compression_pct", "duration_s"):
        assert np.mean([r[metric] for r in runs]) == pytest.approx(float(row[f"{metric}_mean"]), rel=1e-5), metric


def test_every_summary_task_has_its_episodes():
    tasks = [row["env_id"] for row in csv.DictReader(SUMMARY.open())]
    assert all(committed_episodes(env_id) for env_id in tasks)
