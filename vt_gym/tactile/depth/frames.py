"""PyBullet poses as NumPy arrays, and their expression in the gel frame."""

from __future__ import annotations

import numpy as np

from vt_gym.sim.client import BoundClient


def rotation(pb: BoundClient, orn: tuple[float, ...]) -> np.ndarray:
    """Rotation matrix (3, 3) of a PyBullet quaternion."""
    return np.array(pb.getMatrixFromQuaternion(orn), dtype=float).reshape(3, 3)


def link_pose(pb: BoundClient, body: int, link: int) -> tuple[np.ndarray, np.ndarray]:
    """World position and rotation of a link's inertial frame (the frame its collision shapes are given in)."""
    if link < 0:
        pos, orn = pb.getBasePositionAndOrientation(body)
    else:
        pos, orn = pb.getLinkState(body, link, computeForwardKinematics=True)[:2]
    return np.asarray(pos, dtype=float), rotation(pb, orn)


def in_gel(origin: np.ndarray, rot: np.ndarray, pos: np.ndarray, axes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A world pose (position, rotation) seen from the gel frame at ``origin`` with axes ``rot``."""
    return rot.T @ (pos - origin), rot.T @ axes
