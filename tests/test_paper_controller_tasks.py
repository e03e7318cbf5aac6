"""The paper's rule-based controller on the real tasks (Meta-World's pattern: the scripted policy must succeed)."""

from __future__ import annotations

import numpy as np
import pytest
from support import RIGID_IDS, assert_reproduces_committed, committed_episodes

from vt_gym.policies import ControllerState

RIGID = list(RIGID_IDS)
# The rigid tasks' seed-0 episodes serve the per-task checks, the check that the committed evaluation is current
# and the doubling's reference: one worker runs them all, each once.
RIGID_BASELINE = pytest.mark.xdist_group("rigid-baseline")
# A known failure of the elastic-layer default: the rough plug's seed 0 stays in its socket until the horizon.
ROUGH_SEED0_FAILS = pytest.mark.xfail(strict=True, reason=(
    "on the elastic-layer gel the rough connector's seed 0 tightens until the width target is 0 (clamped, 84 s "
    "in): the grip (6-9 N per finger) then holds the plug but does not pull it out of its socket within the 300 s "
    "horizon (the Franka Hand's force-controlled grasp is issue 26; docs/results/table1.md)"))


@pytest.mark.episode
@RIGID_BASELINE
@pytest.mark.parametrize("env_id", [pytest.param(e, marks=ROUGH_SEED0_FAILS) if "Rough" in e else e for e in RIGID])
def test_baseline_succeeds_without_damage(env_id, baseline_episode):
    info, policy = baseline_episode(env_id, seed=0)
    assert info["success"], info
    assert not info["damaged"] and not info["dropped"] and not info["unstable"]
    visited = {state for _, _, state in policy.state_log}
    assert {ControllerState.CLOSE, ControllerState.REFERENCE_HOLD, ControllerState.MANIPULATE} <= visited
    assert policy.touch_width_m is not None and 0 < policy.touch_width_m < 0.08
    # The task's policy-agnostic events measure what the controller did: its grip is the controller's tactile touch
    # (it stops the gripper there) and every slip it detected was followed by one tightening.
    (subtask,) = info["subtasks"]
    assert subtask["outcome"] == "success"
    # The controller reads the width from the float32 observation, the task from the scene: equal in float32.
    assert np.float32(subtask["grip_width_m"]) == np.float32(policy.touch_width_m)
    assert subtask["tightenings"] == policy.slip_count
    if "Unplug" in env_id:  # out of its 10 mm socket and carried 3 cm beyond (the paper's Fig. 4: it pulled on)
        assert info["object"]["unplugged_m"] >= 0.01 + 0.03 - 1e-3, info["object"]


@pytest.mark.episode
@RIGID_BASELINE
@pytest.mark.parametrize("env_id", RIGID)
def test_the_committed_evaluation_is_what_the_code_gives_now(env_id, baseline_episode):
    """Seed 0 re-run gives the committed row of baselines/results/episodes.csv exactly, so the ranking tests below,
    which read the committed three seeds, are about this code (a behaviour change fails here first)."""
    assert_reproduces_committed(env_id, 0, *baseline_episode(env_id, seed=0))


@pytest.fixture(scope="module")
def rigid_slip_means() -> dict[str, float]:
    """Mean slip count per rigid task over the committed evaluation's seeds 0-2 (each must succeed undamaged)."""
    means = {}
    for env_id in RIGID:
        runs = committed_episodes(env_id)
        assert [r["seed"] for r in runs] == [0, 1, 2], env_id
        means[env_id] = float(np.mean([r["slips"] for r in runs]))
    return means


@pytest.mark.parametrize("env_id", [pytest.param(e, marks=ROUGH_SEED0_FAILS) if "Rough" in e else e for e in RIGID])
def test_every_committed_rigid_episode_succeeds_without_damage(env_id):
    """The ranking tests below read these seeds; Table I's promise is that each of them succeeds undamaged."""
    for r in committed_episodes(env_id):
        assert r["success"] and not r["damaged"], r


def test_slip_counts_rank_as_in_table_1_partly_fitted(rigid_slip_means):
    """Paper Table I: rough connector (11) > smooth connector (5) > egg (1), over 3 seeds.

    Partly fitted to Table I: the smooth connector's 1 N holding force was chosen below the datasheets' 3-20 N so
    that it needs fewer tightenings than the rough one (envs/unplug_smooth_connector.toml), so rough > smooth checks
    that calibration. smooth > egg is a prediction of the objects' cited frictions and masses.
    """
    rough, smooth, egg, glass = (rigid_slip_means[i] for i in RIGID)
    assert rough > smooth > egg, rigid_slip_means
    assert glass <= 1.0, rigid_slip_means


@pytest.mark.xfail(strict=True, reason="on the elastic-layer gel the egg slips twice in every seed (paper: once): the "
                   "touch is seen at the 0.15-0.17 N the finger feels, which does not hold the egg (docs/gel.md)")
def test_the_egg_slips_at_most_once_as_in_table_1(rigid_slip_means):
    """Paper Table I: the egg slips once (1.0 +- 0.0); a prediction."""
    assert rigid_slip_means["vt_gym/LiftEgg-v0"] <= 1.0, rigid_slip_means


def test_the_egg_slips_at_least_as_often_as_the_glass_as_in_table_1(rigid_slip_means):
    """Paper Table I: egg (1) >= glass (0.67), a prediction (nothing was fitted to it).

    It holds as 2 >= 0 on the elastic-layer gel (0 >= 0 on the per-point gel, where neither lift needed a
    tightening). With the earlier 5 mm/s pull one glass seed slipped once and this was an expected failure."""
    egg, glass = rigid_slip_means["vt_gym/LiftEgg-v0"], rigid_slip_means["vt_gym/LiftGlass-v0"]
    assert egg >= glass, rigid_slip_means


@pytest.mark.slow
@RIGID_BASELINE
@ROUGH_SEED0_FAILS  # the doubled run of seed 0 no longer unplugs the plug, which this test's comparison needs
def test_without_threshold_doubling_slips_never_end(baseline_episode):
    """Paper Discussion: without raising tau_d the tighter grasp keeps 'slipping' on minor image changes: in the time
    the doubling needs to unplug the plug, the constant threshold detects more than twice as many slips and does not."""
    doubled, doubled_policy = baseline_episode("vt_gym/UnplugRoughConnector-v0", seed=0)
    assert doubled["success"]
    info, policy = baseline_episode("vt_gym/UnplugRoughConnector-v0", seed=0, threshold_gain=1.0,
                                max_episode_steps=doubled_policy.step_index)
    assert not info["success"]
    assert policy.slip_count > 2 * doubled_policy.slip_count


@pytest.mark.slow
def test_the_bounded_threshold_keeps_a_slippery_rough_plug_in_hand_where_the_literal_doubling_drops_it(
    baseline_episode,
):
    """Issue 15's robustness case: at friction x0.7 the literal doubling reaches tau_d = 1.28 after 7 slips, sees no
    more and lets the plug slide out; bounded at tau_d_max = 0.32 it keeps detecting and tightening and holds it.

    With the joint-controlled arm the bounded controller also unplugged it; with the compliant hand it tightens to a
    width target of 0 (8 tightenings on the 8 mm plug) and holds it without pulling it out until the horizon
    (README). Run on the per-point gel, where tau_d_max was chosen from the plug's change ratios (on the default
    elastic layer the detector sees other images, so other change ratios)."""
    slippery = {"friction": 0.7, "gel_model": "per_point_spring"}
    (literal, literal_policy), (bounded, bounded_policy) = baseline_episode.many([  # the two at once
        ("vt_gym/UnplugRoughConnector-v0", 3, {"env_kwargs": slippery, "tau_d_max": float("inf")}),
        ("vt_gym/UnplugRoughConnector-v0", 3, {"env_kwargs": slippery}),
    ])
    assert literal["dropped"] and not literal["success"] and literal_policy.slip_count == 7, literal
    assert not bounded["dropped"] and not bounded["damaged"], bounded
    assert bounded_policy.slip_count > 7 and bounded_policy.tau_d == pytest.approx(0.32)
