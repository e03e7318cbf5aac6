"""A short real PPO training on LiftGlass through the CLI, then ``evaluate`` and ``compare`` loading its model.

2048 timesteps with n_steps=256 and 64x48 tactile images: enough to exercise rollouts, updates, checkpoints, the
sidecar json and resuming, not to learn the task.
"""

from __future__ import annotations

import csv
import json

import cv2
import pytest

from vt_gym.cli import main
from vt_gym.evaluation.training import latest_checkpoint, train

TASK = "vt_gym/LiftGlass-v0"


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    out = tmp_path_factory.mktemp("train") / "ppo"
    argv = [
        "train",
        "--task",
        "LiftGlass",
        "--algo",
        "ppo",
        "--timesteps",
        "2048",
        "--out",
        str(out),
        "--n-envs",
        "2",
        "--hp",
        "n_steps=256",
        "--checkpoint-every",
        "1024",
        "--set",
        "max_episode_steps=300",
    ]
    assert main(argv) == 0
    return out, argv


def test_train_writes_model_sidecar_and_checkpoints(trained):
    out, _ = trained
    meta = json.loads((out / "model.json").read_text())
    assert meta["algo"] == "ppo" and meta["env_id"] == TASK and meta["num_timesteps"] == 2048
    assert meta["env_kwargs"] == {"tactile_width": 64, "tactile_height": 48, "max_episode_steps": 300}
    assert meta["hyperparams"]["n_steps"] == 256
    assert (out / "model.zip").stat().st_size > 10_000
    assert latest_checkpoint(out)[1] == 2048
    assert sorted(p.name for p in (out / "checkpoints").iterdir()) == ["model_1024_steps.zip", "model_2048_steps.zip"]
    monitor = (out / "monitor" / "from-0" / "0.monitor.csv").read_text().splitlines()
    assert len(monitor) > 2  # header lines + at least one finished 300-step episode


def test_train_refuses_to_overwrite_without_force(trained, capsys):
    _, argv = trained
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2 and "--force" in capsys.readouterr().err


def test_evaluate_and_compare_load_the_trained_model(trained, tmp_path):
    out, _ = trained
    model = str(out / "model.zip")
    ev = tmp_path / "eval"
    # No tactile size given: it comes from the model's sidecar (the policy was trained on 64x48 images).
    argv = ["evaluate", "--policy", model, "--tasks", "LiftGlass", "--repetitions", "1", "--workers", "1"]
    assert main([*argv, "--set", "max_episode_steps=200", "--out", str(ev)]) == 0
    (record,) = [json.loads(line) for line in (ev / "episodes.jsonl").read_text().splitlines()]
    assert record["policy"] == model and record["slips"] is None and record["controller_state"] is None
    assert record["steps"] <= 200 and record["parameters"]["env_kwargs"]["tactile_width"] == 64
    assert record["duration_s"] == record["simulated_s"]

    cmp = tmp_path / "cmp"
    argv = ["compare", "--a", "baseline", "--b", model, "--tasks", "LiftGlass", "--repetitions", "2", "--workers", "2"]
    assert main([*argv, "--set", "max_episode_steps=200", "--out", str(cmp)]) == 0
    with (cmp / "comparison.csv").open() as fh:
        rows = {row["metric"]: row for row in csv.DictReader(fh)}
    assert set(rows) >= {"success_rate", "damage_rate", "duration_s", "compression_pct", "slips"}
    assert rows["duration_s"]["a_n"] == rows["duration_s"]["b_n"] == "2"
    assert float(rows["duration_s"]["a_ci_low"]) <= float(rows["duration_s"]["a_value"])
    assert rows["slips"]["b_n"] == "0"  # a learned policy reports no slips
    a_seeds = [json.loads(x)["seed"] for x in (cmp / "a" / "episodes.jsonl").read_text().splitlines()]
    b_seeds = [json.loads(x)["seed"] for x in (cmp / "b" / "episodes.jsonl").read_text().splitlines()]
    assert a_seeds == b_seeds == [0, 1]
    assert cv2.imread(str(cmp / "comparison.png")) is not None
    assert "| vt_gym/LiftGlass-v0 | success_rate |" in (cmp / "comparison.md").read_text()


def test_resume_continues_from_the_latest_checkpoint(trained, tmp_path):
    out, _ = trained
    result = train(
        TASK,
        "ppo",
        2560,
        out_dir=out,
        resume=True,
        n_envs=2,
        hyperparams={"n_steps": 256},
        env_kwargs={"max_episode_steps": 300},
        progress=False,
    )
    assert result.resumed_from is not None and result.num_timesteps == 2560
    assert json.loads((out / "model.json").read_text())["num_timesteps"] == 2560


def test_unknown_hyperparameter_is_rejected_with_the_allowed_names(tmp_path):
    with pytest.raises(ValueError, match=r"unknown ppo hyperparameter\(s\) \['n_stepz'\]; allowed: .*'n_steps'"):
        train(TASK, "ppo", 256, out_dir=tmp_path / "x", hyperparams={"n_stepz": 8})
    with pytest.raises(ValueError, match="algo must be one of"):
        train(TASK, "dqn", 256, out_dir=tmp_path / "x")
    assert not (tmp_path / "x").exists()
