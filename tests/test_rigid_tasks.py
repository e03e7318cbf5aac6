"""Real physics of the four rigid tasks with a scripted close-squeeze-pull (no tactile needed, so rendered small)."""

from __future__ import annotations

import copy

import gymnasium as gym
import pytest

import vt_gym  # noqa: F401
from vt_gym.policies import ScriptedGrasp

pytestmark = pytest.mark.episode  # every test runs a scripted episode to its end

# Small images, and the pull at 5 mm/s as before issue #15 (the tasks' 1 mm/s would need 40-50 s per episode here):
# these tests are about the grip, which holds or slips whatever the pace.
FAST = {"tactile_width": 32, "tactile_height": 24, "motion_speed_m_s": 0.005}
# (env id, squeeze beyond first contact that holds firmly, squeeze that is too loose, overrides for the loose run)
CASES = [
    ("vt_gym/UnplugRoughConnector-v0", 0.0072, 0.0005, {}),
    ("vt_gym/UnplugSmoothConnector-v0", 0.004, 0.0003, {}),
    ("vt_gym/LiftEgg-v0", 0.003, 0.0, {}),
    # The 12 g glass hangs on even at first contact; a light touch slips once the glass is as slippery as wet ice.
    ("vt_gym/LiftGlass-v0", 0.0015, 0.0, {"friction": 0.02}),
]


# Every scripted episode is run once per process (read only): a shorter run of the same episode is its first steps.
_EPISODES: dict[tuple, tuple[list[dict], bool]] = {}


def _scripted_infos(env_id: str, squeeze_m: float, seed: int, max_steps: int, **kwargs) -> tuple[list[dict], bool]:
    """The info after each step of ScriptedGrasp from ``reset(seed)``, and whether the episode ended."""
    env = gym.make(env_id, **FAST, **kwargs)
    try:
        obs, info = env.reset(seed=seed)
        policy = ScriptedGrasp.from_env(env, squeeze_m=squeeze_m)
        infos = []
        for _ in range(max_steps):
            action, _ = policy.predict(obs)
            obs, _, terminated, truncated, info = env.step(action)
            infos.append(copy.deepcopy(info))
            if terminated or truncated:
                return infos, True
        return infos, False
    finally:
        env.close()


def run_scripted(env_id: str, squeeze_m: float, seed: int = 0, max_steps: int = 1500, **kwargs) -> dict:
    """The last info of the scripted episode, stopped after ``max_steps`` steps if it has not ended by then."""
    key = (env_id, squeeze_m, seed, tuple(sorted(kwargs.items())))
    infos, ended = _EPISODES.get(key, ([], False))
    if len(infos) < max_steps and not ended:
        infos, ended = _EPISODES[key] = _scripted_infos(env_id, squeeze_m, seed, max_steps, **kwargs)
    return infos[min(max_steps, len(infos)) - 1]


ROUGH = "vt_gym/UnplugRoughConnector-v0"
# The rough connector's firm episode also serves the gel test's hard squeeze (its first 200 steps): one xdist worker.
ROUGH_FIRM = pytest.mark.xdist_group("rigid-scripted-rough-firm")
FIRM_CASES = [pytest.param(*case, marks=ROUGH_FIRM) if case[0] == ROUGH else case for case in CASES]


@pytest.mark.parametrize(("env_id", "firm", "loose", "loose_kwargs"), FIRM_CASES)
def test_firm_grip_succeeds_without_damage(env_id, firm, loose, loose_kwargs):
    info = run_scripted(env_id, firm)
    assert info["success"], info
    assert not info["damaged"] and not info["dropped"] and not info["unstable"]


@pytest.mark.parametrize(("env_id", "firm", "loose", "loose_kwargs"), CASES)
def test_loose_grip_slips(env_id, firm, loose, loose_kwargs):
    info = run_scripted(env_id, loose, max_steps=900, **loose_kwargs)
    assert not info["success"], info
    assert not info["damaged"]


def test_squeezing_the_egg_past_its_break_force_breaks_it():
    info = run_scripted("vt_gym/LiftEgg-v0", 0.035)
    assert info["damaged"] and not info["success"]
    assert info["damage_cause"].startswith("broken: squeeze force")
    assert info["peak_squeeze_force_n"] > 25.0


def test_crushing_the_glass_is_damage():
    info = run_scripted("vt_gym/LiftGlass-v0", 0.012)
    assert info["damaged"] and info["damage_cause"].startswith("crushed")


@ROUGH_FIRM
def test_gel_gives_under_load_so_width_shrinks_with_force():
    """The compliant gel: a harder squeeze on the rigid connector leaves a measurably smaller width."""
    soft = run_scripted(ROUGH, 0.002, max_steps=200)
    hard = run_scripted(ROUGH, 0.0072, max_steps=200)  # the firm grip's squeeze
    assert hard["squeeze_force_n"] > soft["squeeze_force_n"] + 2.0
    assert soft["gripper_width_m"] - hard["gripper_width_m"] > 0.0003
