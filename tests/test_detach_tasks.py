"""The paper's controller on the FEM detach tasks: the tomato and the grapes come off their stems without bursting."""

from __future__ import annotations

import numpy as np
import pytest
from support import assert_reproduces_committed, committed_episodes

GRAPES = ["vt_gym/DetachWhiteGrape-v0", "vt_gym/DetachBlackGrape-v0"]
# The grapes' seed-0 episodes serve the per-grape checks and the check that the committed evaluation is current.
GRAPE_BASELINE = pytest.mark.xdist_group("grape-baseline")


def _committed_grape_means(key: str) -> dict[str, float]:
    """``key``'s mean over the committed evaluation's seeds 0-2 of each grape (baselines/results/episodes.csv), whose
    seed 0 the tests below re-run; every one of them succeeded undamaged."""
    means = {}
    for env_id in GRAPES:
        runs = committed_episodes(env_id)
        assert [r["seed"] for r in runs] == [0, 1, 2], env_id
        assert all(r["success"] and not r["damaged"] for r in runs), env_id
        means[env_id] = float(np.mean([r[key] for r in runs]))
    return means


def test_black_grape_is_compressed_more_than_white_as_fitted():
    """Paper Table I: black grape 18.5 % compression, white 13.8 %.

    Fitted to Table I, not a prediction: the black grape's softer flesh and stronger pedicel were chosen to give the
    paper's orderings (envs/detach_black_grape.toml), on the coarse meshes of the time; the test guards that
    calibration."""
    compression = _committed_grape_means("compression_pct")
    white, black = GRAPES
    assert compression[black] > compression[white], compression


@pytest.mark.xfail(strict=True, reason="on the ringed meshes both grapes tighten three times (paper 2.67 and 1.33): "
                   "the white berry, touched at its pole, needs a third tightening (docs/results/table1.md)")
def test_black_grape_needs_more_tightening_than_white_as_fitted():
    """Paper Table I: black grape 2.67 slips, white 1.33. Fitted to Table I on the coarse meshes, as above."""
    slips = _committed_grape_means("slips")
    white, black = GRAPES
    assert slips[black] > slips[white], slips


@pytest.mark.episode
@GRAPE_BASELINE
@pytest.mark.parametrize("env_id", GRAPES)
def test_the_committed_grape_evaluation_is_what_the_code_gives_now(env_id, baseline_episode):
    assert_reproduces_committed(env_id, 0, *baseline_episode(env_id, seed=0))


@pytest.mark.slow  # a minute alone; shared with the check above in a full run
@GRAPE_BASELINE
@pytest.mark.parametrize("env_id", GRAPES)
def test_baseline_detaches_the_grape_without_damage(env_id, baseline_episode):
    info, policy = baseline_episode(env_id, seed=0)
    assert info["success"], info
    assert not info["damaged"] and not info["unstable"] and not info["dropped"]
    assert info["object"]["detached"] == 1.0
    assert policy.slip_count >= 1  # a grape softer than the gel needs at least one tightening to come off


TOMATO = "vt_gym/DetachTomato-v0"
TOMATO_BASELINE = pytest.mark.xdist_group("tomato-baseline")


@pytest.mark.slow
@TOMATO_BASELINE
def test_baseline_detaches_the_tomato_without_damage(baseline_episode):
    """The firm (1.5 MPa) tomato leaves a clear imprint at touch (about 0.14 N); the gripper keeps that squeeze when
    it stops, slips are seen and tightened on, and it comes off its stem undamaged (Table I: 43.5 s, 0.67 slips)."""
    info, policy = baseline_episode(TOMATO, seed=0, max_episode_steps=3600)  # 60 s
    assert info["success"], info
    assert not info["damaged"] and not info["unstable"] and not info["dropped"]
    assert info["object"]["detached"] == 1.0
    assert policy.slip_count >= 1


@pytest.mark.episode
@TOMATO_BASELINE
def test_the_committed_tomato_evaluation_is_what_the_code_gives_now(baseline_episode):
    assert_reproduces_committed(TOMATO, 0, *baseline_episode(TOMATO, seed=0, max_episode_steps=3600))
