"""Plain helpers and constants shared by the test modules (tests/conftest.py turns the costly ones into fixtures).

A test module imports from here, never from another test module.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import pytest

import vt_gym  # noqa: F401 - registers the env ids
from vt_gym.evaluation.metrics import episode_metrics
from vt_gym.evaluation.report import EPISODE_FIELDS, read_episodes_csv
from vt_gym.policies import PaperController

# Small DIGIT images for the tests that are about something else than the image: a 64x48 render costs a small
# fraction of the default 320x240 one, and every tactile code path still runs.
SMALL_TACTILE = {"tactile_width": 64, "tactile_height": 48}

RIGID_IDS = (
    "vt_gym/UnplugRoughConnector-v0",
    "vt_gym/UnplugSmoothConnector-v0",
    "vt_gym/LiftEgg-v0",
    "vt_gym/LiftGlass-v0",
)


def run_baseline(
    env_id: str, seed: int, *, max_episode_steps: int | None = None, env_kwargs: dict | None = None, **controller
) -> tuple[dict, PaperController]:
    """One episode of the paper's controller from ``reset(seed)`` to its end: the last info (with ``truncated``) and
    the controller, whose logs the tests read. Tests take it through the ``baseline_episode`` fixture, which runs
    each distinct episode once per session."""
    kwargs = {} if max_episode_steps is None else {"max_episode_steps": max_episode_steps}
    env = gym.make(env_id, **kwargs, **(env_kwargs or {}))
    try:
        obs, info = env.reset(seed=seed)
        policy = PaperController.from_env(env, **controller)
        while True:
            action, _ = policy.predict(obs)
            obs, _, terminated, truncated, info = env.step(action)
            if terminated or truncated:
                info["truncated"] = truncated
                return info, policy
    finally:
        env.close()


def run_baseline_request(request: tuple[str, int, dict[str, Any]]) -> tuple[dict, PaperController]:
    """``run_baseline(env_id, seed, **options)`` from one picklable tuple: what a worker process is sent."""
    env_id, seed, options = request
    return run_baseline(env_id, seed, **options)


# The committed Table I evaluation (`vt-gym evaluate`, the files of baselines/results/): the calibration tests read
# its three seeds per task, and the tests below each seed-0 episode require that the code still gives its row.
COMMITTED_EPISODES = Path(__file__).resolve().parents[1] / "baselines" / "results" / "episodes.csv"
# The outcomes compared (episode_return is left out: the test episodes do not sum the rewards).
REPRODUCED_FIELDS = tuple(f for f in EPISODE_FIELDS if f not in ("policy", "episode_return"))


def committed_episodes(env_id: str) -> list[dict[str, Any]]:
    """The committed evaluation's episodes of ``env_id``, by seed."""
    rows = [r for r in read_episodes_csv(COMMITTED_EPISODES) if r["env_id"] == env_id]
    return sorted(rows, key=lambda r: r["seed"])


def assert_reproduces_committed(env_id: str, seed: int, info: dict, policy: Any) -> None:
    """The episode (its last info and the controller) has the committed row's outcomes, exactly.

    When this fails the code's behaviour changed: re-run the evaluation (`make run`), explain what moved, and commit
    its episodes.csv and summary.csv as baselines/results/episodes.csv and table1_sim.csv (docs: evaluation).
    """
    (row,) = [r for r in committed_episodes(env_id) if r["seed"] == seed]
    # episode_metrics counts the infos it is given; given the last one only, the step count is the controller's
    record = episode_metrics([info], policy, env_id=env_id, seed=seed, truncated=bool(info.get("truncated"))).as_dict()
    record["steps"] = policy.step_index
    got = {k: record[k] for k in REPRODUCED_FIELDS}
    want = {k: row[k] for k in REPRODUCED_FIELDS}
    assert got == want, {k: (got[k], want[k]) for k in REPRODUCED_FIELDS if got[k] != want[k]}


def simd_features() -> tuple[str, ...]:
    """The vector instruction sets NumPy dispatches to on this CPU (AVX*, FMA*). BLAS kernels and OpenCV's SIMD paths
    pick their code by them, and floating-point results can differ in the last bit from one set to another."""
    try:
        from numpy._core._multiarray_umath import __cpu_features__ as features
    except ImportError:  # NumPy < 2
        from numpy.core._multiarray_umath import __cpu_features__ as features
    return tuple(sorted(k for k, on in features.items() if on and k.startswith(("AVX", "FMA"))))


# The instruction sets of the CPU the committed frame hashes were computed on (the project's 2-core AMD EPYC VM).
# Bit identity with frames computed before a change is only defined on such a CPU; elsewhere those tests are skipped
# (every other test, the determinism tests and the committed-episode checks included, still runs).
HASHED_ON_SIMD = ("AVX", "AVX2", "FMA3")
bit_identical_here = pytest.mark.skipif(
    simd_features() != HASHED_ON_SIMD,
    reason=f"frame hashes computed on a CPU with {HASHED_ON_SIMD}, this one has {simd_features()}",
)
