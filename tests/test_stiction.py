"""The stick band that holds an FEM fruit's contact nodes where they stuck on a gel pad (vt_gym.sim.fruits.stiction).

Pure NumPy: a pad is a frame and a list of contacts, the fruit a node array, as the scene hands them over.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from vt_gym.sim.fruits.stiction import PadStiction
from vt_gym.sim.objects_base import PadTouch

DT_S = 1.0 / 720.0
BAND_M_S = 0.0005
IDENTITY = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
NORMAL = (0.0, 1.0, 0.0)  # the pads face each other along y


def pad(origin: tuple[float, float, float], nodes: np.ndarray, touching: list[int],
        rotation: tuple[float, ...] = IDENTITY) -> PadTouch:
    return PadTouch(origin, rotation, tuple((tuple(nodes[i].tolist()), NORMAL) for i in touching))


def no_pad() -> PadTouch:
    return PadTouch((0.0, 0.0, 0.0), IDENTITY, ())


def rotation_about_z(angle_rad: float) -> tuple[float, ...]:
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return (c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)


def test_a_node_creeping_inside_the_band_is_put_back_where_it_stuck():
    nodes = np.array([[0.0, 0.01, 0.0], [0.0, -0.01, 0.0]])
    stiction = PadStiction(BAND_M_S)
    assert not stiction.apply(nodes, (pad((0, 0.011, 0), nodes, [0]), no_pad()), DT_S)
    stuck_at = nodes[0].copy()
    for _ in range(100):  # 100 steps of a 0.1 mm/s creep along the pad, each inside the band
        nodes[0, 2] -= 0.0001 * DT_S
        assert stiction.apply(nodes, (pad((0, 0.011, 0), nodes, [0]), no_pad()), DT_S)
    assert np.allclose(nodes[0], stuck_at, atol=1e-12)
    assert stiction.stuck_nodes() == (1, 0)


def test_the_normal_coordinate_stays_the_simulations():
    nodes = np.array([[0.0, 0.01, 0.0]])
    stiction = PadStiction(BAND_M_S)
    stiction.apply(nodes, (pad((0, 0.011, 0), nodes, [0]), no_pad()), DT_S)
    nodes[0] += [0.0001 * DT_S, 0.0002, 0.0]  # a little along the pad, 0.2 mm into it
    stiction.apply(nodes, (pad((0, 0.011, 0), nodes, [0]), no_pad()), DT_S)
    assert nodes[0] == pytest.approx([0.0, 0.0102, 0.0], abs=1e-12)


def test_a_node_moving_faster_than_the_band_slides_and_sticks_again_where_it_is():
    nodes = np.array([[0.0, 0.01, 0.0]])
    stiction = PadStiction(BAND_M_S)
    stiction.apply(nodes, (pad((0, 0.011, 0), nodes, [0]), no_pad()), DT_S)
    nodes[0, 2] -= 0.002 * DT_S  # 2 mm/s: Bullet's friction let it go
    assert not stiction.apply(nodes, (pad((0, 0.011, 0), nodes, [0]), no_pad()), DT_S)
    slid_to = nodes[0].copy()
    assert slid_to[2] == pytest.approx(-0.002 * DT_S)
    nodes[0, 2] -= 0.0001 * DT_S  # slowed down: stuck where it slid to
    assert stiction.apply(nodes, (pad((0, 0.011, 0), nodes, [0]), no_pad()), DT_S)
    assert np.allclose(nodes[0], slid_to, atol=1e-12)


def test_a_stuck_node_moves_with_its_pad():
    nodes = np.array([[0.0, 0.01, 0.0]])
    stiction = PadStiction(BAND_M_S)
    stiction.apply(nodes, (pad((0, 0.011, 0), nodes, [0]), no_pad()), DT_S)
    # the pad turns 0.1 mrad about its normal-crossing z axis and rises 0.3 um: the node, left behind by the
    # simulation, is carried with it (less than the band's 0.7 um per step either way)
    angle = 1e-4
    origin = (0.0, 0.011, 0.0003e-3)
    stiction.apply(nodes, (pad(origin, nodes, [0], rotation_about_z(angle)), no_pad()), DT_S)
    rotation = np.array(rotation_about_z(angle)).reshape(3, 3)
    carried = np.asarray(origin) + rotation @ np.array([0.0, -0.001, 0.0])
    along_pad = np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])
    for axis in along_pad:
        assert nodes[0] @ axis == pytest.approx(carried @ axis, abs=1e-12)


def test_a_node_that_left_the_pad_is_forgotten():
    nodes = np.array([[0.0, 0.01, 0.0]])
    stiction = PadStiction(BAND_M_S)
    stiction.apply(nodes, (pad((0, 0.011, 0), nodes, [0]), no_pad()), DT_S)
    stiction.apply(nodes, (no_pad(), no_pad()), DT_S)
    assert stiction.stuck_nodes() == (0, 0)
    nodes[0, 2] -= 0.0001 * DT_S  # back in contact: it sticks where it is now, not where it first stuck
    assert not stiction.apply(nodes, (pad((0, 0.011, 0), nodes, [0]), no_pad()), DT_S)
    assert nodes[0, 2] == pytest.approx(-0.0001 * DT_S)


def test_each_contact_is_taken_as_its_nearest_node_once():
    nodes = np.array([[0.0, 0.01, 0.0], [0.0, 0.01, 0.005], [0.0, -0.01, 0.0]])
    stiction = PadStiction(BAND_M_S)
    near_first = PadTouch((0, 0.011, 0), IDENTITY, (((0.0, 0.0101, 0.0001), NORMAL), ((0.0, 0.0101, 0.0), NORMAL),
                                                    ((0.0, 0.0101, 0.0049), NORMAL)))
    stiction.apply(nodes, (near_first, pad((0, -0.011, 0), nodes, [2])), DT_S)
    assert stiction.stuck_nodes() == (2, 1)


def test_reset_forgets_every_stuck_node():
    nodes = np.array([[0.0, 0.01, 0.0], [0.0, -0.01, 0.0]])
    stiction = PadStiction(BAND_M_S)
    stiction.apply(nodes, (pad((0, 0.011, 0), nodes, [0]), pad((0, -0.011, 0), nodes, [1])), DT_S)
    stiction.reset()
    assert stiction.stuck_nodes() == (0, 0)


@pytest.mark.parametrize("band", [0.0, -0.001, math.nan, math.inf])
def test_the_band_must_be_a_positive_finite_speed(band):
    with pytest.raises(ValueError, match="band_m_s"):
        PadStiction(band)


def test_the_scene_hands_a_fruit_its_pads_and_a_rigid_object_nothing():
    """The fruit's grip carries each pad's frame and contacts (one getLinkStates per substep); a rigid object's does
    not, and a fruit with the band off asks for none."""
    import gymnasium as gym

    import vt_gym  # noqa: F401

    for env_id, kwargs, wanted in (("vt_gym/DetachWhiteGrape-v0", {}, True),
                                   ("vt_gym/DetachWhiteGrape-v0", {"stick_band_m_s": 0.0}, False),
                                   ("vt_gym/LiftGlass-v0", {}, False)):
        env = gym.make(env_id, tactile_enabled=False, **kwargs)
        try:
            env.reset(seed=0)
            env.step(np.array([0.0, 0.0, 0.0, -1.0], dtype=np.float32))
            touches = env.unwrapped.scene.grip.pad_touches
            assert (touches is not None) is wanted
            if wanted:
                assert len(touches) == 2 and all(len(t.rotation) == 9 and len(t.position_m) == 3 for t in touches)
        finally:
            env.close()
