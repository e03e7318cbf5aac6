"""Analytic primitives: where vertical rays from inside the gel enter a sphere, box, capsule or cylinder.

Exact ray/primitive intersection (compiled loops in primitive_kernels.py and box_raster.py), much cheaper than
``rayTestBatch``, whose convex-cast intersection with a sphere is tens of micrometres off at 1 mm depth and reports a
hit at the ray start when that start is within about a millimetre of a surface.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pybullet

from vt_gym.tactile.depth.box_raster import lower_to_box_entry
from vt_gym.tactile.depth.primitive_kernels import (
    KIND_BOX,
    KIND_CAPSULE,
    KIND_CYLINDER,
    KIND_SPHERE,
    entry_heights,
)

SPHERE, BOX = pybullet.GEOM_SPHERE, pybullet.GEOM_BOX
CAPSULE, CYLINDER = pybullet.GEOM_CAPSULE, pybullet.GEOM_CYLINDER
HULL = -1  # not a PyBullet kind: a convex mesh's hull, rasterised (see hulls.py)
KERNEL_KIND = {SPHERE: KIND_SPHERE, BOX: KIND_BOX, CAPSULE: KIND_CAPSULE, CYLINDER: KIND_CYLINDER}
# 12 edges of a box whose 8 corners are numbered by their sign bits (x: 4, y: 2, z: 1)
BOX_EDGES = np.array([(a, a | bit) for bit in (1, 2, 4) for a in range(8) if not a & bit])
CORNER_SIGNS = np.array([[1 if a & 4 else -1, 1 if a & 2 else -1, 1 if a & 1 else -1] for a in range(8)], dtype=float)


@dataclass(frozen=True)
class Shape:
    """A primitive collision shape (or a convex mesh's hull) in its link's inertial (centre-of-mass) frame."""

    kind: int
    half: np.ndarray  # box: half extents; capsule/cylinder: (radius, radius, half length); sphere: (r, r, r)
    radius: float
    pos: np.ndarray
    rot: np.ndarray
    verts: np.ndarray | None = None  # convex hull: vertices (V, 3) and outward triangles (F, 3)
    faces: np.ndarray | None = None


def below_plane_window(s: Shape, centre: np.ndarray, srot: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """Gel-frame (x, y) bounds of the part of a shape below z = 0, or None if it is entirely above."""
    if s.kind == SPHERE:
        if centre[2] - s.radius >= 0.0:
            return None
        rho = math.sqrt(max(s.radius**2 - max(centre[2], 0.0) ** 2, 0.0))
        return centre[:2] - rho, centre[:2] + rho
    half = s.half.copy()
    if s.kind == CAPSULE:
        half[2] += s.radius
    corners = centre + (CORNER_SIGNS * half) @ srot.T
    if corners[:, 2].min() >= 0.0:
        return None
    below = corners[corners[:, 2] < 0.0, :2]
    a, b = corners[BOX_EDGES[:, 0]], corners[BOX_EDGES[:, 1]]
    cross = (a[:, 2] < 0.0) != (b[:, 2] < 0.0)
    if cross.any():
        a, b = a[cross], b[cross]
        t = a[:, 2] / (a[:, 2] - b[:, 2])
        below = np.vstack([below, a[:, :2] + t[:, None] * (b[:, :2] - a[:, :2])])
    return below.min(0), below.max(0)


def entry_height(
    s: Shape, centre: np.ndarray, srot: np.ndarray, gx: np.ndarray, gy: np.ndarray, z0: float
) -> np.ndarray:
    """Gel height where vertical rays from (gx, gy, z0) enter the shape (z0 if they start inside; inf: miss)."""
    shape = np.broadcast(gx, gy).shape
    xs = np.ascontiguousarray(np.broadcast_to(gx, shape), dtype=np.float64).reshape(-1)
    ys = np.ascontiguousarray(np.broadcast_to(gy, shape), dtype=np.float64).reshape(-1)
    heights = entry_heights(KERNEL_KIND[s.kind], float(s.radius), np.asarray(s.half, dtype=np.float64),
                            np.asarray(centre, dtype=np.float64), np.ascontiguousarray(srot, dtype=np.float64), xs,
                            ys, float(z0))
    return heights.reshape(shape)


def box_entry_height_grid(
    s: Shape, centre: np.ndarray, srot: np.ndarray, xs: np.ndarray, ys: np.ndarray, z0: float
) -> np.ndarray:
    """``entry_height`` of a box on the grid ``xs`` x ``ys`` (float32, rows = ys), by the compiled slab test."""
    out = np.full((len(ys), len(xs)), np.inf, np.float32)
    lower_to_box_entry(np.asarray(s.half, dtype=np.float64), np.asarray(centre, dtype=np.float64),
                       np.asarray(srot, dtype=np.float64), np.ascontiguousarray(xs, dtype=np.float64),
                       np.ascontiguousarray(ys, dtype=np.float64), float(z0), out)
    return out
