"""The trained policies shipped in baselines/models/ load from a fresh checkout and do their task on unseen seeds.

Each ``<name>.zip`` has a sidecar ``<name>.json`` (what ``vt-gym evaluate --policy <name>.zip`` reads: algo, env id,
env kwargs) with its provenance (hyperparameters, seed, timesteps, wall time, commit) and its learning curve.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from vt_gym.assets import data_root
from vt_gym.evaluation.episode import EpisodeJob, run_episode
from vt_gym.evaluation.policy_spec import resolve_policy

MODELS = sorted(Path(data_root("baselines"), "models").glob("*.zip"))
SEEDS = (30_000, 30_001)  # neither training (0 and up), the learning curve (10000 and up) nor the README's (20000)


@pytest.mark.episode
@pytest.mark.parametrize("model", MODELS, ids=[m.stem for m in MODELS])
def test_shipped_model_has_its_provenance_and_succeeds(model):
    meta = json.loads(model.with_suffix(".json").read_text())
    for key in ("algo", "env_id", "env_kwargs", "hyperparams", "seed", "num_timesteps", "wall_time_s", "commit",
                "observation"):
        assert key in meta, key
    assert model.stat().st_size <= 5_000_000
    assert (model.parent / meta["learning_curve"]).is_file()
    spec = resolve_policy(str(model))
    for seed in SEEDS:
        result = run_episode(EpisodeJob(meta["env_id"], seed, spec))
        outcome = {k: result.record.get(k) for k in ("success", "damaged", "damage_cause", "dropped", "truncated")}
        assert result.record["success"] and not result.record["damaged"], (seed, outcome)
