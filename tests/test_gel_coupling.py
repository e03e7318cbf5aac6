"""PadSprings (vt_gym.sim.gel_coupling) on a bench pad: the contact force of a body pressed with a known force
follows the elastic-layer law, and gel_model is validated at make time."""

from __future__ import annotations

import gymnasium as gym
import pybullet
import pytest

from vt_gym.sim.client import direct_client
from vt_gym.sim.gel_coupling import CONTACT_SLOP_M, PadSprings
from vt_gym.sim.gel_law import ElasticLayer
from vt_gym.tactile.config import DigitConfig
from vt_gym.tactile.geometry import GelGeometry

DT, SUBSTEPS = 1.0 / 120.0, 2


def _press(shape: str, force_n: float, steps: int = 60) -> tuple[float, float, ElasticLayer]:
    """A fixed 24 x 18 x 3 mm pad (link 0, frame at the gel surface, +z out) and a 0.4 kg sphere (R 10 mm) or box
    pressed onto it with a force ramped to ``force_n``; returns (Bullet's normal force, deepest overlap, law)."""
    c = direct_client()
    c.setPhysicsEngineParameter(fixedTimeStep=DT, numSolverIterations=30, contactSlop=CONTACT_SLOP_M)
    c.setGravity(0, 0, 0)
    pad = c.createCollisionShape(pybullet.GEOM_BOX, halfExtents=[0.012, 0.009, 0.0015],
                                 collisionFramePosition=[0, 0, -0.0015])
    base = c.createCollisionShape(pybullet.GEOM_BOX, halfExtents=[0.011, 0.013, 0.009],
                                  collisionFramePosition=[0, 0, -0.012])
    finger = c.createMultiBody(0.0, base, linkMasses=[0.005], linkCollisionShapeIndices=[pad],
                               linkVisualShapeIndices=[-1], linkPositions=[[0, 0, 0]], linkOrientations=[[0, 0, 0, 1]],
                               linkInertialFramePositions=[[0, 0, 0]], linkInertialFrameOrientations=[[0, 0, 0, 1]],
                               linkParentIndices=[0], linkJointTypes=[pybullet.JOINT_FIXED], linkJointAxis=[[0, 0, 1]])
    if shape == "sphere":
        col, z = c.createCollisionShape(pybullet.GEOM_SPHERE, radius=0.01), 0.01
    else:
        col, z = c.createCollisionShape(pybullet.GEOM_BOX, halfExtents=[0.006, 0.0048, 0.005]), 0.005
    body = c.createMultiBody(0.4, col, basePosition=[0.001, 0.0005, z + 1e-5])
    layer = ElasticLayer()
    geometry = GelGeometry(c, finger, 0, 60, 45, DigitConfig())
    springs = PadSprings(c, finger, [0], [geometry], layer, 5.0e3, 0.4)
    for step in range(steps):
        springs.update()
        for _ in range(SUBSTEPS):
            position = c.getBasePositionAndOrientation(body)[0]
            c.applyExternalForce(body, -1, [0, 0, -force_n * min(1.0, step / 30)], position, pybullet.WORLD_FRAME)
            c.stepSimulation()
    normal = sum(cp[9] for cp in c.getContactPoints(bodyA=finger, bodyB=body))
    patch = geometry.compute()
    c.disconnect()
    return normal, float(patch.depth.max()), layer


@pytest.mark.parametrize("force_n", [0.3, 3.0])
def test_pressed_sphere_sinks_as_the_law_says(force_n):
    normal, depth, layer = _press("sphere", force_n)
    assert normal == pytest.approx(force_n, rel=0.01)  # at rest: the contact holds the applied force
    assert depth == pytest.approx(layer.sphere_indentation_m(0.01, force_n), rel=0.2)


def test_pressed_box_sinks_as_the_law_says():
    normal, depth, layer = _press("box", 3.0)
    area_m2 = 0.012 * 0.0096
    assert depth == pytest.approx(3.0 / (layer.stiffness_per_area_pa_m * area_m2), rel=0.2)


def test_gel_model_is_validated_at_make_time():
    with pytest.raises(ValueError, match="gel_model"):
        gym.make("vt_gym/UnplugSmoothConnector-v0", gel_model="rubber", tactile_enabled=False)
