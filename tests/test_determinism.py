"""Determinism of every registered env: the same seed and actions give the same episode (observations, the tactile
images included, rewards, flags and every numeric info value), bit for bit.

Three ways an episode could pick up state it should not: from an env built earlier in the same process, from an env
stepped at the same time (as gymnasium's SyncVectorEnv steps its envs in turn), and from the env's own earlier
episodes (a later ``reset``, as a vector env's autoreset or an evaluation worker does). The last one caught PyBullet
handing every soft body loaded after the first episode a stray mass-spring force (see ``SoftFruit.spawn``), and it
guards the persistent world (vt_gym.sim.scene: the robot is loaded once, the settled world restored or the object
re-spawned): contacts, constraints and bodies an earlier episode left behind must not reach the next one.

The actions come from ScriptedGrasp, closing fast enough that both fingers touch the object within the short
episodes here, so contact, squeeze and the tactile imprint are part of what is compared.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from support import SMALL_TACTILE

import vt_gym
from vt_gym.policies.scripted import ScriptedGrasp
from vt_gym.specs.task_spec import load_task

SEED = 11
FULL_SIZE_ID = "vt_gym/UnplugRoughConnector-v0"  # one id at the default 320x240: the ridged imprint, the costliest
RIGID_STEPS = 60  # 1 s of control: close, touch, squeeze, start to pull
FEM_STEPS = 25  # a FEM step costs ~5x a rigid one; both fingers touch after 11-13 steps at this closing speed
BUNCH_STEPS = 3  # its reset runs the camera and the grasp sampler; these are the first steps of the transit
CLOSING_SPEED_M_S = 0.04  # ScriptedGrasp's default 0.01 would not reach the object within FEM_STEPS


@dataclass
class Step:
    obs: dict[str, np.ndarray]
    reward: float
    terminated: bool
    truncated: bool
    info: dict[str, Any]


def _spec(env_id: str):
    return load_task(gym.spec(env_id).kwargs["task"])


def _n_steps(env_id: str) -> int:
    spec = _spec(env_id)
    if spec.kind == "pick_from_bunch":
        return BUNCH_STEPS
    return FEM_STEPS if spec.physics.deformable else RIGID_STEPS


def _make(env_id: str) -> gym.Env:
    return gym.make(env_id, **({} if env_id == FULL_SIZE_ID else SMALL_TACTILE))


class _Rollout:
    """One episode of ScriptedGrasp on ``env`` from ``reset(seed)``, advanced a step at a time (for interleaving)."""

    def __init__(self, env: gym.Env, seed: int) -> None:
        self.env = env
        self.policy = ScriptedGrasp.from_env(env, closing_speed_m_s=CLOSING_SPEED_M_S, settle_s=0.1)
        obs, info = env.reset(seed=seed)
        self.steps = [Step(_copy(obs), 0.0, False, False, info)]

    @property
    def done(self) -> bool:
        return self.steps[-1].terminated or self.steps[-1].truncated

    def step(self) -> None:
        if self.done:
            return
        action, _ = self.policy.predict(self.steps[-1].obs, deterministic=True)
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.steps.append(Step(_copy(obs), float(reward), bool(terminated), bool(truncated), info))


def _copy(obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    return {k: np.array(v, copy=True) for k, v in obs.items()}


def _episode(env: gym.Env, n_steps: int, seed: int = SEED) -> list[Step]:
    rollout = _Rollout(env, seed)
    for _ in range(n_steps):
        rollout.step()
    return rollout.steps


_FRESH_EPISODES: dict[tuple[str, int], list[Step]] = {}


def _fresh_env_episode(env_id: str, n_steps: int) -> list[Step]:
    """The reference: the first episode of an env made for it (and closed after), run once per process and shared
    by the tests of its env id (read only)."""
    key = (env_id, n_steps)
    if key not in _FRESH_EPISODES:
        env = _make(env_id)
        try:
            _FRESH_EPISODES[key] = _episode(env, n_steps)
        finally:
            env.close()
    return _FRESH_EPISODES[key]


def _numeric_leaves(value: Any, path: str) -> Iterator[tuple[str, Any]]:
    """(path, value) of every number, array and None in a nested info dict; strings are not numeric values."""
    if isinstance(value, dict):
        for key in value:
            yield from _numeric_leaves(value[key], f"{path}.{key}")
    elif isinstance(value, (list, tuple)):
        for i, item in enumerate(value):
            yield from _numeric_leaves(item, f"{path}[{i}]")
    elif value is None or isinstance(value, (bool, int, float, np.number, np.ndarray)):
        yield path, value


def _assert_same_episode(a: list[Step], b: list[Step], what: str) -> None:
    assert len(a) == len(b), f"{what}: episodes of {len(a)} and {len(b)} steps"
    for i, (sa, sb) in enumerate(zip(a, b)):
        where = f"{what}, step {i}"
        assert sa.obs.keys() == sb.obs.keys(), where
        for key in sa.obs:
            np.testing.assert_array_equal(sa.obs[key], sb.obs[key], err_msg=f"{where}: observation {key!r}")
        assert (sa.reward, sa.terminated, sa.truncated) == (sb.reward, sb.terminated, sb.truncated), where
        leaves_a, leaves_b = dict(_numeric_leaves(sa.info, "info")), dict(_numeric_leaves(sb.info, "info"))
        assert leaves_a.keys() == leaves_b.keys(), where
        for path, va in leaves_a.items():
            vb = leaves_b[path]
            same = va is vb if va is None or vb is None else np.array_equal(va, vb, equal_nan=True)
            assert same, f"{where}: {path} = {va!r} vs {vb!r}"


# The tests of one env id share its reference episode: one xdist worker runs them.
ENV_IDS = [pytest.param(env_id, marks=pytest.mark.xdist_group(f"determinism {env_id}")) for env_id in vt_gym.ENV_IDS]


def _assert_touched(steps: list[Step], env_id: str) -> None:
    """The comparison is only worth something if the fingers reached the object."""
    if _spec(env_id).kind == "pick_from_bunch":
        return  # a few steps into its transit: what differed there was the reset (pipeline, park pose)
    assert steps[-1].info["contact_time_s"] is not None, f"{env_id}: no contact within {len(steps) - 1} steps"


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_two_envs_one_after_the_other_give_the_same_episode(env_id: str) -> None:
    n = _n_steps(env_id)
    reference = _fresh_env_episode(env_id, n)
    _assert_touched(reference, env_id)
    second = _make(env_id)
    try:
        _assert_same_episode(reference, _episode(second, n), f"{env_id}: second env")
    finally:
        second.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_two_envs_stepped_interleaved_give_the_same_episode(env_id: str) -> None:
    n = _n_steps(env_id)
    env_a, env_b = _make(env_id), _make(env_id)
    try:
        a, b = _Rollout(env_a, SEED), _Rollout(env_b, SEED)
        for _ in range(n):  # a step of one, then a step of the other, as SyncVectorEnv does
            a.step()
            b.step()
        _assert_touched(a.steps, env_id)
        _assert_same_episode(a.steps, b.steps, f"{env_id}: interleaved envs")
    finally:
        env_a.close()
        env_b.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_a_second_episode_with_the_same_seed_repeats_the_first(env_id: str) -> None:
    """The same env reset again (a vector env's autoreset, an evaluation worker's next job)."""
    n = _n_steps(env_id)
    env = _make(env_id)
    try:
        first = _episode(env, n)
        _assert_touched(first, env_id)
        _assert_same_episode(first, _episode(env, n), f"{env_id}: second episode of one env")
    finally:
        env.close()


def _squeeze_until_damaged(env: gym.Env, seed: int, n_steps: int) -> dict[str, Any]:
    """An episode that closes the gripper at full speed: it ends early by damage where the object can break (the
    glass is crushed, the egg broken, a fruit bursts) and leaves the fingers pressed into the object otherwise."""
    _, info = env.reset(seed=seed)
    for _ in range(n_steps):
        _, _, terminated, truncated, info = env.step(np.array([0.0, 0.0, 0.0, -1.0], dtype=np.float32))
        if terminated or truncated:
            break
    return info


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_a_reused_env_repeats_a_fresh_envs_episode(env_id: str) -> None:
    """Episodes with other seeds first (one crushing the object, one grasping it), then SEED: the episode of a fresh
    env's first reset, bit for bit."""
    n = _n_steps(env_id)
    reference = _fresh_env_episode(env_id, n)
    reused = _make(env_id)
    try:
        squeezed = _squeeze_until_damaged(reused, SEED + 1, 2 * n if n > BUNCH_STEPS else n)
        if env_id == "vt_gym/LiftGlass-v0":
            assert squeezed["damaged"], "the glass should have been crushed: the test covers an episode ended early"
        _episode(reused, n, SEED + 2)
        _assert_same_episode(reference, _episode(reused, n), f"{env_id}: reused env")
    finally:
        reused.close()


def test_a_grasp_repeats_across_interleaved_envs_and_a_reused_env() -> None:
    """The Franka Hand's grasp keeps state (where the fingers were blocked, the force): a second env stepped in turn
    and the same env's next episode repeat the first, so nothing of a grasp outlives its episode."""
    env_id, n = "vt_gym/UnplugRoughConnector-v0", RIGID_STEPS
    env_a = gym.make(env_id, gripper_command="grasp", **SMALL_TACTILE)
    env_b = gym.make(env_id, gripper_command="grasp", **SMALL_TACTILE)
    try:
        a, b = _Rollout(env_a, SEED), _Rollout(env_b, SEED)
        for _ in range(n):
            a.step()
            b.step()
        assert any(step.info["gripper_grasping"] for step in a.steps), "the scripted squeeze never blocked the fingers"
        _assert_same_episode(a.steps, b.steps, f"{env_id}: interleaved envs under a grasp")
        _assert_same_episode(a.steps, _episode(env_a, n), f"{env_id}: second episode of one env under a grasp")
    finally:
        env_a.close()
        env_b.close()
