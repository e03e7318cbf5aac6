"""The evaluation pipeline end to end: real episodes through the CLI, the files it writes, determinism across
workers and backends, SB3's evaluate_policy on the baseline, and clear errors for bad input.

Episodes are shortened with max_episode_steps and tiny tactile images so the file stays well under 3 minutes on
2 cores; the shortened runs still reach touch (about 6 s) and the manipulation states on the rigid tasks.
"""

from __future__ import annotations

import csv
import json
import math
import sys

import cv2
import gymnasium as gym
import numpy as np
import pytest
from support import SMALL_TACTILE

import vt_gym
from vt_gym.cli import main
from vt_gym.evaluation import episode_metrics
from vt_gym.evaluation.episode import EpisodeJob, run_episode
from vt_gym.evaluation.metrics import states_per_step
from vt_gym.evaluation.paper import load_table1
from vt_gym.evaluation.policy_spec import resolve_policy
from vt_gym.evaluation.report import EPISODE_FIELDS, read_episodes_csv, strict_json
from vt_gym.evaluation.runner import evaluate
from vt_gym.evaluation.stats import t_interval, t_quantile, wilson_interval
from vt_gym.policies import PaperController

SMALL = [arg for key, value in SMALL_TACTILE.items() for arg in ("--set", f"{key}={value}")]
STEPS = 720  # 12 s at 60 Hz
SMALL_KWARGS = {**SMALL_TACTILE, "max_episode_steps": STEPS}
TIMING_KEYS = {"wall_time_s", "make_time_s", "real_time_factor"}
# The tests reading the evaluation of every task (full_run, about a minute) run on one xdist worker.
FULL_RUN = pytest.mark.xdist_group("evaluation-full-run")


@pytest.fixture(scope="module")
def full_run(tmp_path_factory):
    """One short baseline evaluation of every registered task through the CLI, 2 worker processes."""
    out = tmp_path_factory.mktemp("eval") / "run"
    argv = ["evaluate", "--tasks", *vt_gym.ENV_IDS, "--repetitions", "1", "--seed", "3", "--workers", "2"]
    assert main([*argv, *SMALL, "--set", f"max_episode_steps={STEPS}", "--out", str(out)]) == 0
    records = [json.loads(line) for line in (out / "episodes.jsonl").read_text().splitlines()]
    return out, records


@pytest.mark.slow
@FULL_RUN
def test_evaluate_writes_every_file_with_sane_values(full_run):
    out, records = full_run
    assert [r["env_id"] for r in records] == list(vt_gym.ENV_IDS)
    for r in records:
        assert r["seed"] == 3 and r["policy"] == "baseline"
        assert 0 < r["steps"] <= STEPS and math.isclose(r["simulated_s"], r["steps"] * r["control_dt"], rel_tol=1e-6)
        ended = r["success"] or r["damaged"] or r["dropped"] or r["unstable"]
        assert r["truncated"] == (r["steps"] == STEPS and not ended)
        assert len(r["ee_force_norm_n"]) == len(r["controller_state"]) == r["steps"]
        assert all(f >= 0 for f in r["ee_force_norm_n"])
        states = r["controller_state"]
        assert states[0] == 0 and 1 in states and 2 in states  # calibrate, reference, close: the paper's start
        # Duration from the first subtask's start: the pre-grasp pose (t = 0 for a single object; the bunch's first
        # berry after its scripted approach).
        started = [s for s in r["subtasks"] if s["outcome"] != "pending"]
        unfinished = [s for s in r["subtasks"] if s["outcome"] in ("pending", "running")]
        assert r["subtasks"] and (bool(unfinished) if r["truncated"] else True)
        start = started[0]["start_time_s"] if started else 0.0
        assert (start == 0.0) == (r["env_id"] != "vt_gym/PickGrapeFromBunch-v0")
        assert math.isclose(r["duration_s"], r["simulated_s"] - start, abs_tol=1e-9)
        assert isinstance(r["slips"], int) and r["slips"] >= 0
        if r["touch_width_m"] is not None:
            expected = 100 * (r["touch_width_m"] - r["final_width_m"]) / r["touch_width_m"]
            assert math.isclose(r["compression_pct"], expected) and 3 in states
        assert r["wall_time_s"] > 0 and r["real_time_factor"] > 0
        assert r["parameters"]["env_kwargs"]["tactile_width"] == 64
    # episodes.csv: the same episodes' scalar outcomes, exactly (what the committed run's freshness check compares)
    table = read_episodes_csv(out / "episodes.csv")
    def outcomes(r: dict) -> dict:  # NaN is an empty cell in the table
        return {k: None if isinstance(r[k], float) and math.isnan(r[k]) else r[k] for k in EPISODE_FIELDS}

    assert [outcomes(row) for row in table] == [outcomes(r) for r in records]
    with (out / "summary.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert [row["env_id"] for row in rows] == list(vt_gym.ENV_IDS)
    paper = load_table1()
    for row in rows:
        assert float(row["episodes"]) == 1 and 0.0 <= float(row["success_rate"]) <= 1.0
        assert float(row["slips_paper_mean"]) == paper[row["env_id"]].mean["slips"]
    summary = (out / "summary.md").read_text()
    assert "108.92 ± 1.43" in summary or "vt_gym/UnplugRoughConnector-v0" not in vt_gym.ENV_IDS
    config = json.loads((out / "config.json").read_text())
    assert config["seeds"] == [3] and set(config["tasks"]) == set(vt_gym.ENV_IDS)
    names = {"slips.png", "compression.png", "duration.png"}
    for env_id in vt_gym.ENV_IDS:
        short = env_id.split("/")[1].removesuffix("-v0")
        names |= {f"force_{short}.png", f"strip_{short}.png"}
    for name in names:
        image = cv2.imread(str(out / "plots" / name))
        assert image is not None and image.shape[0] > 50, name


@pytest.mark.slow
@FULL_RUN
def test_same_seed_same_episode_in_this_process_as_in_a_worker(full_run):
    _, records = full_run
    (pooled,) = [r for r in records if r["env_id"] == "vt_gym/UnplugSmoothConnector-v0"]
    job = EpisodeJob(pooled["env_id"], 3, resolve_policy("baseline"), dict(SMALL_KWARGS))
    here = run_episode(job).record
    assert _strip_timing(here) == _strip_timing(pooled)


def _strip_timing(record: dict) -> dict:
    """The record as episodes.jsonl holds it (strict JSON), without the wall-clock fields that vary run to run."""
    as_written = json.loads(json.dumps(strict_json(record)))
    return {k: v for k, v in as_written.items() if k not in TIMING_KEYS}


@pytest.mark.slow
@FULL_RUN
def test_ray_backend_gives_the_same_episodes_as_the_local_pool(full_run, tmp_path):
    ray = pytest.importorskip("ray")
    _, records = full_run
    ids = ["vt_gym/LiftGlass-v0", "vt_gym/UnplugSmoothConnector-v0"]  # rigid: quick
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        result = evaluate(
            "baseline",
            ids,
            seeds=[3],
            backend="ray",
            env_kwargs=SMALL_KWARGS,
            out_dir=tmp_path / "ray",
            make_plots=False,
            progress=False,
        )
    finally:
        ray.shutdown()
    local = {r["env_id"]: _strip_timing(r) for r in records}
    for r in result.records:
        assert _strip_timing(r) == local[r["env_id"]]


def test_ray_backend_without_ray_is_a_clear_error_before_any_output(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # what `import ray` sees where Ray is not installed
    with pytest.raises(ImportError, match=r"pip install 'vt-gym\[ray\]'"):
        evaluate("baseline", ["LiftGlass"], backend="ray", out_dir=tmp_path / "ray")
    assert not (tmp_path / "ray").exists()


def test_results_folder_is_not_overwritten_without_force(tmp_path):
    out = tmp_path / "run"
    argv = [
        "evaluate",
        "--tasks",
        "LiftGlass",
        "--repetitions",
        "1",
        "--workers",
        "0",
        "--no-plots",
        *SMALL,
        "--set",
        "max_episode_steps=30",
        "--out",
        str(out),
    ]
    assert main(argv) == 0
    first = (out / "episodes.jsonl").read_text()
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    assert (out / "episodes.jsonl").read_text() == first
    with pytest.raises(FileExistsError, match=r"run.*--force"):
        evaluate("baseline", ["LiftGlass"], repetitions=1, workers=0, env_kwargs=SMALL_KWARGS, out_dir=out)
    assert main([*argv, "--force"]) == 0
    assert len((out / "episodes.jsonl").read_text().splitlines()) == 1


def test_a_runs_summary_names_its_policy_parameters(tmp_path):
    """A run with --policy-set says so in summary.md, as config.json records it."""
    out = tmp_path / "run"
    evaluate("baseline", ["LiftGlass"], seeds=[0], workers=0, env_kwargs={**SMALL_KWARGS, "max_episode_steps": 30},
             policy_kwargs={"touch_stop_latency_s": 0.5}, out_dir=out, make_plots=False, progress=False)
    assert "- policy: baseline with {'touch_stop_latency_s': 0.5}; seeds [0]" in (out / "summary.md").read_text()
    assert json.loads((out / "config.json").read_text())["policy"]["overrides"] == {"touch_stop_latency_s": 0.5}


@pytest.mark.episode
def test_every_policy_form_runs_the_same_policy(tmp_path):
    """'module:attr' (a class with from_env), a picklable factory in a worker and the built-in name agree."""
    from vt_gym.policies import ScriptedGrasp

    kwargs = {"tactile_enabled": False, "max_episode_steps": 120}
    runs = [("vt_gym.policies:ScriptedGrasp", 0), (ScriptedGrasp.from_env, 1), ("scripted", 0)]
    records = []
    for i, (policy, workers) in enumerate(runs):
        result = evaluate(
            policy,
            ["LiftGlass"],
            seeds=[1],
            workers=workers,
            env_kwargs=kwargs,
            out_dir=tmp_path / str(i),
            make_plots=False,
            progress=False,
        )
        records.append({k: v for k, v in _strip_timing(result.records[0]).items() if k != "policy"})
    assert records[0] == records[1] == records[2]
    assert 0 < records[0]["steps"] <= 120 and records[0]["touch_width_m"] is not None  # it closed on the glass
    with pytest.raises(TypeError, match="cannot be pickled"):
        evaluate(lambda env: ScriptedGrasp.from_env(env), ["LiftGlass"], out_dir=tmp_path / "lambda")


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--tasks", "NoSuchTask"], "unknown task 'NoSuchTask'; registered tasks"),
        (["--tasks", "LiftGlass", "--set", "no_such_key=1"], "unknown parameter 'no_such_key'"),
        (["--policy", "missing/model.zip"], "policy model 'missing/model.zip' does not exist"),
        (["--policy", "nonsense"], "allowed: ['baseline', 'scripted']"),
        (["--policy", "vt_gym.policies:Nope"], "has no attribute 'Nope'"),
        (["--policy-set", "tau=1"], "unknown baseline policy parameter(s) ['tau']; allowed"),
        (["--tasks", "LiftGlass", "--backend", "local", "--workers", "-1"], "workers must be an integer >= 0"),
    ],
)
def test_bad_input_names_the_parameter(tmp_path, capsys, argv, message):
    with pytest.raises(SystemExit) as exc:
        main(["evaluate", *argv, "--out", str(tmp_path / "x")])
    assert exc.value.code == 2
    assert message in capsys.readouterr().err


@pytest.mark.episode
def test_baseline_runs_through_sb3_evaluate_policy():
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    kwargs = {**SMALL_TACTILE, "max_episode_steps": 450}
    vec = DummyVecEnv([lambda: Monitor(gym.make("vt_gym/UnplugSmoothConnector-v0", **kwargs))])
    vec.seed(5)
    policy = PaperController.from_env(vec.envs[0])
    try:
        rewards, lengths = evaluate_policy(policy, vec, n_eval_episodes=1, return_episode_rewards=True)
    finally:
        vec.close()
    ours = run_episode(EpisodeJob("vt_gym/UnplugSmoothConnector-v0", 5, resolve_policy("baseline"), kwargs)).record
    assert lengths == [ours["steps"]] and 0 < ours["steps"] <= 450
    assert math.isclose(rewards[0], ours["episode_return"], rel_tol=1e-5, abs_tol=1e-6)
    assert policy.state_log[-1][2] >= 2  # it got past calibration and reference


@pytest.mark.episode
def test_tactile_strip_writes_png_and_video(tmp_path):
    from vt_gym.evaluation.strip import record_tactile_strip

    png, video = tmp_path / "strip.png", tmp_path / "strip.mp4"
    kwargs = {**SMALL_TACTILE, "max_episode_steps": 450}
    result = record_tactile_strip("UnplugSmoothConnector", png, video=video, env_kwargs=kwargs)
    strip = cv2.imread(str(png))
    assert strip is not None and strip.shape[1] > 3 * strip.shape[0]  # several frames side by side
    cap = cv2.VideoCapture(str(video))
    frames = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
    cap.release()
    assert frames == result.record["steps"] + 1  # the reset frame and one per step
    argv = ["tactile-strip", "--task", "UnplugSmoothConnector", "--out", str(png), *SMALL]
    with pytest.raises(SystemExit) as exc:
        main(argv)  # exists and no --force: refused before any episode runs
    assert exc.value.code == 2


def test_states_per_step_follows_the_state_log():
    # entries (first frame, time, state): 3 frames of state 0, frame 3 in 1, frames 4.. after passing 5->6 (shared).
    log = [(0, 0.0, 0), (3, 0.05, 1), (4, 0.07, 5), (4, 0.07, 6), (6, 0.1, 3)]
    assert states_per_step(log, 8) == [0, 0, 0, 1, 6, 6, 3, 3]


@pytest.mark.episode
def test_metrics_of_a_policy_without_the_paper_states(tmp_path):
    from vt_gym.policies import ScriptedGrasp

    env = gym.make("vt_gym/LiftGlass-v0", tactile_enabled=False, max_episode_steps=400)
    try:
        obs, info = env.reset(seed=0)
        policy, infos = ScriptedGrasp.from_env(env), [info]
        for _ in range(400):
            obs, _, terminated, truncated, info = env.step(policy.predict(obs)[0])
            infos.append(info)
            if terminated or truncated:
                break
    finally:
        env.close()
    record = episode_metrics(infos, policy, env_id="vt_gym/LiftGlass-v0", truncated=truncated)
    # The task's events, whatever the policy: the one subtask starts at the pre-grasp pose (t = 0).
    assert record.duration_s == record.simulated_s == info["time_s"]
    (subtask,) = record.subtasks
    assert subtask["start_time_s"] == 0.0 and subtask["duration_s"] == pytest.approx(record.duration_s)
    # The scripted grasp never stops closing (it crushes the glass): no grip, so the contact is the touch.
    assert info["contact_width_m"] is not None and record.slips == info["tightenings"]
    assert record.touch_width_m == (info["grip_width_m"] or info["contact_width_m"])
    assert record.controller_state is None and len(record.ee_force_norm_n) == record.steps


def test_confidence_intervals():
    assert t_quantile(0.975, 2) == pytest.approx(4.302653, abs=1e-5)
    assert t_quantile(0.975, 10) == pytest.approx(2.228139, abs=1e-5)
    low, high = t_interval([1.0, 2.0, 3.0])
    assert (low + high) / 2 == pytest.approx(2.0) and high - low == pytest.approx(2 * 4.302653 / math.sqrt(3), 1e-5)
    assert wilson_interval(0, 3)[0] == pytest.approx(0.0, abs=1e-12) and wilson_interval(3, 3)[1] == 1.0
    low, high = wilson_interval(5, 10)
    assert low == pytest.approx(0.2366, abs=1e-4) and high == pytest.approx(0.7634, abs=1e-4)


def test_paper_table_matches_the_reference_copy():
    table = load_table1()
    assert table["vt_gym/UnplugRoughConnector-v0"].mean == {
        "duration_s": 108.92,
        "compression_pct": 45.45,
        "slips": 11.0,
    }
    assert table["vt_gym/DetachBlackGrape-v0"].std["slips"] == 0.47 and len(table) == 8


@pytest.mark.slow
@FULL_RUN
def test_episode_record_is_strict_json(full_run):
    out, _ = full_run
    for line in (out / "episodes.jsonl").read_text().splitlines():
        json.loads(line, parse_constant=lambda c: pytest.fail(f"non-standard JSON constant {c}"))
    assert np.isfinite([r["simulated_s"] for r in full_run[1]]).all()


def test_fig4_gives_every_controller_state_its_own_colour():
    """Paper Fig. 4 legibility: each state's background differs from every other's by >= 70 in RGB (0-255 per
    channel), and every state of the controller has one."""
    from itertools import combinations

    from vt_gym.evaluation.plots import STATE_STYLE
    from vt_gym.policies import ControllerState

    assert set(STATE_STYLE) == {int(s) for s in ControllerState}

    def rgb(colour: str) -> np.ndarray:
        return np.array([int(colour[i:i + 2], 16) for i in (1, 3, 5)], dtype=float)

    for (a, (_, ca)), (b, (_, cb)) in combinations(STATE_STYLE.items(), 2):
        assert np.linalg.norm(rgb(ca) - rgb(cb)) >= 70.0, (STATE_STYLE[a][0], STATE_STYLE[b][0])
