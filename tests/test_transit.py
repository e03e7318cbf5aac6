"""The scripted hand moves of the bunch task (vt_gym.environment.transit): straight legs, constant steps, slerp."""

from __future__ import annotations

import numpy as np
import pytest

from vt_gym.environment.transit import Transit, Waypoint, commanded_poses, slerp

DOWN = (1.0, 0.0, 0.0, 0.0)
SIDE = (0.7071067811865476, 0.0, 0.0, 0.7071067811865476)


def test_slerp_ends_on_its_endpoints_and_takes_the_short_way():
    np.testing.assert_allclose(slerp(DOWN, SIDE, 0.0), DOWN, atol=1e-12)
    np.testing.assert_allclose(slerp(DOWN, SIDE, 1.0), SIDE, atol=1e-12)
    half = np.asarray(slerp(DOWN, SIDE, 0.5))
    assert np.linalg.norm(half) == pytest.approx(1.0)
    # -q is the same rotation: the interpolation must not turn the long way round
    np.testing.assert_allclose(np.abs(slerp(DOWN, tuple(-v for v in SIDE), 0.5)), np.abs(half), atol=1e-12)


def test_a_transit_walks_its_legs_at_constant_steps_turning_along_the_first():
    start = np.zeros(3)
    legs = [Waypoint(np.array([0.1, 0.0, 0.0]), SIDE), Waypoint(np.array([0.1, 0.05, 0.0]), SIDE)]
    transit = Transit(start, DOWN, legs, step_m=0.001, label="test")
    target, path, turns = start.copy(), [start.copy()], []
    for _ in range(transit.step_limit):
        move, orientation = transit.step(target)
        target = target + move
        path.append(target.copy())
        turns.append(orientation)
        if transit.done(target, target):  # an ideal hand that is where it is commanded
            break
    else:
        pytest.fail("the transit did not arrive")
    steps = np.linalg.norm(np.diff(path, axis=0), axis=1)
    assert steps.max() <= 0.001 + 1e-12
    np.testing.assert_allclose(path[-1], legs[-1].position_m, atol=1e-12)
    np.testing.assert_allclose(turns[-1], SIDE, atol=1e-9)
    halfway = int(round(0.05 / 0.001))  # halfway along the first leg: half turned
    np.testing.assert_allclose(turns[halfway - 1], slerp(DOWN, SIDE, 0.5), atol=2e-2)
    assert not transit.timed_out


def test_a_blocked_transit_times_out():
    transit = Transit(np.zeros(3), DOWN, [Waypoint(np.array([0.01, 0.0, 0.0]), DOWN)], step_m=0.001, label="x")
    for _ in range(transit.step_limit + 1):
        transit.step(np.zeros(3))  # the arm refuses every move: the target stays
        assert not transit.done(np.zeros(3), np.zeros(3))
    assert transit.timed_out
    with pytest.raises(ValueError, match="step_m"):
        Transit(np.zeros(3), DOWN, [], step_m=0.0, label="x")


def test_commanded_poses_are_the_transit_followed_to_its_goal():
    start = np.zeros(3)
    legs = [Waypoint(np.array([0.1, 0.0, 0.0]), SIDE), Waypoint(np.array([0.1, 0.05, 0.0]), SIDE)]
    poses = list(commanded_poses(start, DOWN, legs, step_m=0.001))
    targets = np.array([start, *(p for p, _ in poses)])
    assert np.linalg.norm(np.diff(targets, axis=0), axis=1).max() <= 0.001 + 1e-12
    np.testing.assert_allclose(targets[-1], legs[-1].position_m, atol=1e-12)  # it stops on the goal ...
    assert len(poses) == int(round(0.15 / 0.001))  # ... after the legs' 150 mm at 1 mm per step, no settling
    np.testing.assert_allclose(poses[-1][1], SIDE, atol=1e-9)
    # the same steps a Transit driven by an arm that follows every command makes
    transit, target = Transit(start, DOWN, legs, step_m=0.001, label="x"), start.copy()
    for expected, orientation in poses:
        move, turn = transit.step(target)
        target = target + move
        np.testing.assert_array_equal(target, expected)
        assert turn == orientation
