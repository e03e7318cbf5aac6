"""The DIGIT bench's world: a fixed gel finger like the robot's and a kinematic sphere to press into it.

``vt-gym bench tactile`` (vt_gym.bench.tactile_bench) times the sensor on it; the tests build balls from ``icosphere``.
"""

from __future__ import annotations

import numpy as np
import pybullet

from vt_gym.sim.client import BulletClient, direct_client


def icosphere(subdivisions: int) -> tuple[np.ndarray, np.ndarray]:
    """Unit icosphere vertices and outward-wound triangles."""
    t = (1.0 + 5.0**0.5) / 2.0
    verts = [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t), (0, -1, -t), (0, 1, -t),
             (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]
    faces = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4), (11, 10, 2),
             (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9), (4, 9, 5), (2, 4, 11),
             (6, 2, 10), (8, 6, 7), (9, 8, 1)]
    v = [np.array(p, float) / np.linalg.norm(p) for p in verts]
    cache: dict[tuple[int, int], int] = {}

    def mid(a: int, b: int) -> int:
        key = (min(a, b), max(a, b))
        if key not in cache:
            m = v[a] + v[b]
            v.append(m / np.linalg.norm(m))
            cache[key] = len(v) - 1
        return cache[key]

    for _ in range(subdivisions):
        new = []
        for a, b, c in faces:
            ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
            new += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        faces = new
    return np.array(v), np.array(faces)


PRESS_OBJECTS = ("sphere", "hull_sphere", "mesh_sphere")  # a primitive, its convex hull, a concave triangle mesh


def press_scene(obj: str, sphere_radius_m: float) -> tuple[BulletClient, int, int]:
    """A fixed finger (base frame = gel frame, +z up) and a kinematic sphere; returns (client, gel, sphere).

    ``obj``: one of PRESS_OBJECTS, the sphere as a primitive, as its convex hull or as a concave triangle mesh.
    """
    client = direct_client()
    # Like the robot's finger: a 3 mm pad behind the gel surface and the DIGIT housing behind it, one body.
    pad = client.createCollisionShapeArray(
        [pybullet.GEOM_BOX, pybullet.GEOM_BOX], halfExtents=[[0.012, 0.009, 0.0015], [0.011, 0.013, 0.009]],
        collisionFramePositions=[[0, 0, -0.0015], [0, 0, -0.012]])
    gel = client.createMultiBody(0.0, pad)
    client.changeDynamics(gel, -1, contactStiffness=3000.0, contactDamping=30.0)
    v, f = icosphere(3)
    if obj == "mesh_sphere":
        shape = client.createCollisionShape(pybullet.GEOM_MESH, vertices=(v * sphere_radius_m).tolist(),
                                            indices=f.ravel().tolist(), flags=pybullet.GEOM_FORCE_CONCAVE_TRIMESH)
    elif obj == "hull_sphere":
        shape = client.createCollisionShape(pybullet.GEOM_MESH, vertices=(v * sphere_radius_m).tolist())
    else:
        shape = client.createCollisionShape(pybullet.GEOM_SPHERE, radius=sphere_radius_m)
    sphere = client.createMultiBody(0.0, shape, basePosition=[0, 0, 0.05])
    return client, gel, sphere


class PushedSphere:
    """A free sphere in an existing world that slides along one axis only (a prismatic constraint to the world, no
    rotation), pushed by a world-frame force at its centre: ``vt-gym bench contact`` presses one into a robot's DIGIT
    with a known force, whatever gel model the robot's pads have. Free, a sphere pressed on a vertical pad rolls off."""

    def __init__(self, client: BulletClient, radius_m: float, mass_kg: float, position_m: np.ndarray,
                 axis: np.ndarray) -> None:
        self.client = client
        shape = client.createCollisionShape(pybullet.GEOM_SPHERE, radius=radius_m)
        start = [float(v) for v in position_m]
        self.body = client.createMultiBody(mass_kg, shape, basePosition=start)
        client.createConstraint(self.body, -1, -1, -1, pybullet.JOINT_PRISMATIC, [float(v) for v in axis],
                                [0.0, 0.0, 0.0], start)
        self.mass_kg = mass_kg
        # the world's own gravity (zero in rigid worlds, whose weights are applied as forces): cancelled by push()
        self._gravity = float(client.getPhysicsEngineParameters()["gravityAccelerationZ"])

    def push(self, force_n: np.ndarray) -> None:
        """Apply ``force_n`` (world frame) at the centre for the next physics step, the sphere's weight cancelled."""
        position, _ = self.client.getBasePositionAndOrientation(self.body)
        fx, fy, fz = (float(v) for v in force_n)
        self.client.applyExternalForce(self.body, -1, [fx, fy, fz - self.mass_kg * self._gravity], position,
                                       pybullet.WORLD_FRAME)

    def remove(self) -> None:
        self.client.removeBody(self.body)
