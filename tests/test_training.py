"""A short real PPO training on LiftGlass through the CLI, then ``evaluate`` and ``compare`` loading its model;
the RL Zoo hyperparameter files read alike by vt-gym and by rl_zoo3, and rl_zoo3.train running on them.

2048 timesteps with n_steps=256 and 64x48 tactile images: enough to exercise rollouts, updates, checkpoints, the
sidecar json and resuming, not to learn the task.
"""

from __future__ import annotations

import argparse
import copy
import csv
import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import cv2
import pytest
import torch
from stable_baselines3 import PPO

from vt_gym import ENV_IDS
from vt_gym.cli import main
from vt_gym.evaluation.hyperparams import (
    hyperparams_for,
    hyperparams_path,
    load_hyperparams_file,
    parse_kwargs_expression,
    split_hyperparams,
)
from vt_gym.evaluation.training import latest_checkpoint, train

TASK = "vt_gym/LiftGlass-v0"
# The tests of the trained model (a minute of training) run on one xdist worker.
TRAINED = pytest.mark.xdist_group("trained-ppo")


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
        "--eval-every",
        "1024",
        "--eval-episodes",
        "1",
        "--set",
        "max_episode_steps=300",
    ]
    assert main(argv) == 0
    return out, argv


@pytest.mark.slow
@TRAINED
def test_train_writes_model_sidecar_and_checkpoints(trained):
    out, _ = trained
    meta = json.loads((out / "model.json").read_text())
    assert meta["algo"] == "ppo" and meta["env_id"] == TASK and meta["num_timesteps"] == 2048
    assert meta["env_kwargs"] == {"tactile_width": 64, "tactile_height": 48, "max_episode_steps": 300}
    assert meta["hyperparams"]["n_steps"] == 256
    assert meta["hyperparams"]["policy_kwargs"].startswith("dict(")  # the file's RL Zoo string, as written
    assert (out / "model.zip").stat().st_size > 10_000
    assert _cnn_output_dim(PPO.load(out / "model.zip", device="cpu")) == 64  # from the file's policy_kwargs string
    assert latest_checkpoint(out)[1] == 2048
    assert sorted(p.name for p in (out / "checkpoints").iterdir()) == ["model_1024_steps.zip", "model_2048_steps.zip"]
    monitor = (out / "monitor" / "from-0" / "0.monitor.csv").read_text().splitlines()
    assert len(monitor) > 2  # header lines + at least one finished 300-step episode
    assert meta["wall_time_s"] > 0 and "commit" in meta
    with (out / "learning_curve.csv").open() as fh:
        curve = list(csv.DictReader(fh))
    assert [int(row["timesteps"]) for row in curve] == [0, 1024, 2048]
    assert curve[0]["mean_episode_length"] == "300.0"  # before any update: the random policy's episode is truncated
    for row in curve:  # after updates an episode may end early, and then only by one of the recorded outcomes
        length = float(row["mean_episode_length"])
        assert 0.0 < length <= 300.0, row
        if length < 300.0:
            assert max(float(row[k]) for k in ("success_rate", "damage_rate", "drop_rate")) > 0.0, row
    assert cv2.imread(str(out / "learning_curve.png")) is not None


@pytest.mark.slow
@TRAINED
def test_train_refuses_to_overwrite_without_force(trained, capsys):
    _, argv = trained
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2 and "--force" in capsys.readouterr().err


@pytest.mark.slow
@TRAINED
def test_evaluate_and_compare_load_the_trained_model(trained, tmp_path):
    out, _ = trained
    model = str(out / "model.zip")
    ev = tmp_path / "eval"
    # No tactile size given: it comes from the model's sidecar (the policy was trained on 64x48 images).
    argv = ["evaluate", "--policy", model, "--tasks", "LiftGlass", "--repetitions", "1", "--workers", "1"]
    assert main([*argv, "--set", "max_episode_steps=200", "--out", str(ev)]) == 0
    (record,) = [json.loads(line) for line in (ev / "episodes.jsonl").read_text().splitlines()]
    assert record["policy"] == model and record["controller_state"] is None
    # The task's events measure a learned policy as the baseline: its tightenings are its slips-equivalent.
    assert isinstance(record["slips"], int) and record["slips"] >= 0 and len(record["subtasks"]) == 1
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
    assert rows["slips"]["a_n"] == rows["slips"]["b_n"] == "2"  # measured by the task for both policies
    a_seeds = [json.loads(x)["seed"] for x in (cmp / "a" / "episodes.jsonl").read_text().splitlines()]
    b_seeds = [json.loads(x)["seed"] for x in (cmp / "b" / "episodes.jsonl").read_text().splitlines()]
    assert a_seeds == b_seeds == [0, 1]
    assert cv2.imread(str(cmp / "comparison.png")) is not None
    assert "| vt_gym/LiftGlass-v0 | success_rate |" in (cmp / "comparison.md").read_text()


@pytest.mark.slow
@TRAINED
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
        eval_every=0,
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


def _cnn_output_dim(model) -> int:
    return model.policy.features_extractor.extractors["tactile_left"].linear[0].out_features


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_every_env_id_has_its_own_section(algo):
    assert sorted(load_hyperparams_file(hyperparams_path(algo))) == sorted(ENV_IDS)


def _rl_zoo_reading(algo: str, env_id: str, config: Path, log_folder: Path) -> tuple[dict, dict[str, Any]]:
    """RL Zoo's own reading of a section: the raw section, then what its ExperimentManager makes of it."""
    from rl_zoo3.exp_manager import ExperimentManager

    exp = ExperimentManager(argparse.Namespace(), algo, env_id, str(log_folder), config=str(config), verbose=0)
    raw, _ = exp.read_hyperparameters()
    raw = copy.deepcopy(raw)
    algo_kwargs, *_ = exp._preprocess_hyperparams(copy.deepcopy(raw))
    run = {"n_timesteps": exp.n_timesteps, "n_envs": exp.n_envs, "env_kwargs": exp.env_kwargs}
    return raw, {**run, "algo_kwargs": _comparable(algo_kwargs)}


def _comparable(kwargs: dict[str, Any]) -> dict[str, Any]:
    """Schedules (RL Zoo wraps even constants) as their values at the start and halfway."""
    return {k: (v(1.0), v(0.5)) if callable(v) and not isinstance(v, type) else v for k, v in kwargs.items()}


def _vt_gym_reading(algo: str, env_id: str, config: Path) -> tuple[dict, dict[str, Any]]:
    raw = hyperparams_for(algo, env_id, config)
    zoo = split_hyperparams(raw)
    algo_kwargs = {"policy": zoo.policy, **zoo.algo_kwargs}
    for key in ("learning_rate", "clip_range"):  # SB3 turns a plain number into a constant schedule
        if isinstance(algo_kwargs.get(key), float):
            value = algo_kwargs[key]
            algo_kwargs[key] = lambda _progress, v=value: v
    run = {"n_timesteps": zoo.n_timesteps, "n_envs": zoo.n_envs, "env_kwargs": zoo.env_kwargs}
    return raw, {**run, "algo_kwargs": _comparable(algo_kwargs)}


@pytest.mark.parametrize("env_id", ENV_IDS)
@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_vt_gym_and_rl_zoo_read_the_same_hyperparameters(algo, env_id, tmp_path):
    config = hyperparams_path(algo)
    assert _vt_gym_reading(algo, env_id, config) == _rl_zoo_reading(algo, env_id, config, tmp_path)


ZOO_FEATURES = """
vt_gym/LiftGlass-v0:
  policy: MultiInputPolicy
  n_timesteps: !!float 2e4
  learning_rate: lin_0.001
  train_freq: [1, episode]
  normalize: false
  policy_kwargs: "dict(net_arch=dict(pi=[32], qf=[32, 32]), activation_fn=nn.ReLU, optimizer_class=th.optim.Adam)"
default:
  policy: MultiInputPolicy
  n_timesteps: 100
"""


@pytest.mark.parametrize("env_id", [TASK, "vt_gym/LiftEgg-v0"])
def test_rl_zoo_features_read_the_same(env_id, tmp_path):
    """Schedules, train_freq lists, nn classes in policy_kwargs, !!float tags, and ``default`` as the fallback."""
    config = tmp_path / "sac.yml"
    config.write_text(ZOO_FEATURES)
    ours = _vt_gym_reading("sac", env_id, config)
    assert ours == _rl_zoo_reading("sac", env_id, config, tmp_path)
    if env_id == TASK:
        assert ours[1]["algo_kwargs"]["policy_kwargs"]["activation_fn"] is torch.nn.ReLU
        assert ours[1]["algo_kwargs"]["train_freq"] == (1, "episode")


@pytest.mark.parametrize(
    "text", ["__import__('os').system('true')", "dict(a=th.load)", "dict(**x)", "open('f')", "nn._C", "[x for x in y]"]
)
def test_kwargs_expressions_cannot_run_code(text):
    with pytest.raises(ValueError, match="cannot read"):
        parse_kwargs_expression(text)


def test_rl_zoo_keys_that_evaluate_could_not_replay_are_refused():
    with pytest.raises(ValueError, match=r"\['frame_stack', 'normalize'\].*rl_zoo3.train"):
        split_hyperparams({"normalize": True, "frame_stack": 4, "policy": "MultiInputPolicy"})
    assert split_hyperparams({"normalize": False, "env_wrapper": None}).algo_kwargs == {}


@pytest.mark.episode
def test_rl_zoo_trains_from_the_feature_file(tmp_path):
    """baselines/sb3/ppo_features.yml through rl_zoo3: its env_kwargs (feature observation, horizon, reward shaping)
    reach gym.make; 256 steps."""
    config = hyperparams_path("ppo").with_name("ppo_features.yml")
    command = [
        *[sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo", "--env", TASK, "--gym-packages", "vt_gym"],
        *["-conf", str(config), "-f", str(tmp_path), "-n", "256", "-params", "n_steps:128", "n_epochs:1"],
        *["--eval-freq", "-1", "--seed", "0", "--device", "cpu", "--num-threads", "1"],
    ]
    done = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    model = PPO.load(tmp_path / "ppo" / "vt_gym-LiftGlass-v0_1" / "vt_gym-LiftGlass-v0.zip", device="cpu")
    assert model.num_timesteps == 256 and model.n_envs == 1
    assert "tactile_left" not in model.observation_space.spaces
    assert model.observation_space["tactile_slip_ratio"].shape == (2,)
    assert _vt_gym_reading("ppo", TASK, config)[1]["env_kwargs"]["observation"] == "features"
    for env_id in load_hyperparams_file(config):
        assert _vt_gym_reading("ppo", env_id, config) == _rl_zoo_reading("ppo", env_id, config, tmp_path / "read")


@pytest.mark.episode
def test_rl_zoo_trains_from_the_same_file(tmp_path):
    """The README's rl_zoo3 command, with a 256-step budget (two 128-step rollouts of 2 envs, one epoch)."""
    command = [
        *[sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo", "--env", TASK, "--gym-packages", "vt_gym"],
        *["-conf", str(hyperparams_path("ppo")), "-f", str(tmp_path), "-n", "256", "-params", "n_steps:128"],
        *["n_epochs:1", "--eval-freq", "-1", "--seed", "0", "--device", "cpu", "--num-threads", "1"],
    ]
    done = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    run = tmp_path / "ppo" / "vt_gym-LiftGlass-v0_1"
    model = PPO.load(run / "vt_gym-LiftGlass-v0.zip", device="cpu")
    assert model.num_timesteps == 256 and model.n_steps == 128 and model.n_envs == 2
    assert _cnn_output_dim(model) == 64 and model.batch_size == 64  # the rest from the file
    assert model.observation_space["tactile_left"].shape == (3, 48, 64)  # env_kwargs reached gym.make


def test_compare_keeps_each_policys_own_observation_and_shares_the_world():
    """A feature-observing model and the image-reading baseline run on the same world and reward, each observing
    its own way; a physical parameter they need differently is refused by name."""
    from vt_gym.evaluation.comparison import _shared_env_kwargs
    from vt_gym.evaluation.policy_spec import PolicySpec

    baseline = PolicySpec("baseline", name="baseline")
    model = PolicySpec("factory", object, name="model", env_kwargs={
        "observation": "features", "tactile_width": 64, "tactile_height": 48, "reward_grip_bonus": 1.0,
        "max_episode_steps": 300})
    # the task's own horizon, not the training's 300 steps; the reward is shared, so both returns are on one scale
    assert _shared_env_kwargs(baseline, model, {}) == {"reward_grip_bonus": 1.0}
    assert _shared_env_kwargs(baseline, model, {"max_episode_steps": 9000}) == {
        "reward_grip_bonus": 1.0, "max_episode_steps": 9000}
    heavy = PolicySpec("factory", object, name="heavy", env_kwargs={"mass_kg": 0.2})
    light = PolicySpec("factory", object, name="light", env_kwargs={"mass_kg": 0.1})
    with pytest.raises(ValueError, match="different env parameter mass_kg"):
        _shared_env_kwargs(heavy, light, {})
