"""Analytic primitives: where vertical rays from inside the gel enter a sphere, box, capsule or cylinder.

Exact ray/primitive intersection in NumPy, and much cheaper than ``rayTestBatch``, whose convex-cast intersection
with a sphere is tens of micrometres off at 1 mm depth and reports a hit at the ray start when that start is within
about a millimetre of a surface.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pybullet

SPHERE, BOX = pybullet.GEOM_SPHERE, pybullet.GEOM_BOX
CAPSULE, CYLINDER = pybullet.GEOM_CAPSULE, pybullet.GEOM_CYLINDER
HULL = -1  # not a PyBullet kind: a convex mesh's hull, rasterised (see hulls.py)
EPS = 1e-12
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
    if s.kind == SPHERE:
        r2 = s.radius**2 - (gx - centre[0]) ** 2 - (gy - centre[1]) ** 2
        with np.errstate(invalid="ignore"):
            zl = centre[2] - np.sqrt(r2)
            zu = centre[2] + np.sqrt(r2)
        return np.where((r2 >= 0.0) & (zu >= z0), np.maximum(zl, z0), np.inf)
    # Ray origin o and direction d in the shape frame (d = gel +z axis seen from the shape).
    dx, dy, d = gx - centre[0], gy - centre[1], z0 - centre[2]
    o = [dx * srot[0, k] + dy * srot[1, k] + d * srot[2, k] for k in range(3)]
    dvec = srot[2, :]
    if s.kind == BOX:
        t_in = np.full(np.broadcast(gx, gy).shape, -np.inf)
        t_out = np.full_like(t_in, np.inf)
        for k in range(3):
            h = s.half[k]
            if abs(dvec[k]) < EPS:
                outside = np.abs(o[k]) > h
                t_out = np.where(outside, -np.inf, t_out)
                continue
            t1 = (-h - o[k]) / dvec[k]
            t2 = (h - o[k]) / dvec[k]
            t_in = np.maximum(t_in, np.minimum(t1, t2))
            t_out = np.minimum(t_out, np.maximum(t1, t2))
        t = np.where((t_out >= np.maximum(t_in, 0.0)), np.maximum(t_in, 0.0), np.inf)
        return z0 + t
    r, hl = s.radius, s.half[2]
    # Lateral surface of the infinite cylinder around the shape's z axis, kept where |z| <= hl.
    t = np.full(np.broadcast(gx, gy).shape, np.inf)
    a = dvec[0] ** 2 + dvec[1] ** 2
    if a > EPS:
        b = o[0] * dvec[0] + o[1] * dvec[1]
        c = o[0] ** 2 + o[1] ** 2 - r * r
        disc = b * b - a * c
        with np.errstate(invalid="ignore"):
            sq = np.sqrt(disc)
        t_in, t_out = (-b - sq) / a, (-b + sq) / a
        ts = np.maximum(t_in, 0.0)
        zs = o[2] + ts * dvec[2]
        ok = (disc >= 0.0) & (t_out >= 0.0) & (np.abs(zs) <= hl)
        t = np.where(ok, ts, t)
    if s.kind == CAPSULE:
        for zc in (-hl, hl):
            oz = o[2] - zc
            b = o[0] * dvec[0] + o[1] * dvec[1] + oz * dvec[2]
            c = o[0] ** 2 + o[1] ** 2 + oz**2 - r * r
            disc = b * b - c
            with np.errstate(invalid="ignore"):
                sq = np.sqrt(disc)
            ok = (disc >= 0.0) & (-b + sq >= 0.0)
            t = np.where(ok, np.minimum(t, np.maximum(-b - sq, 0.0)), t)
    else:  # cylinder caps
        inside = (o[0] ** 2 + o[1] ** 2 <= r * r) & (np.abs(o[2]) <= hl)
        if abs(dvec[2]) > EPS:
            for zc in (-hl, hl):
                tc = (zc - o[2]) / dvec[2]
                ok = (tc >= 0.0) & ((o[0] + tc * dvec[0]) ** 2 + (o[1] + tc * dvec[1]) ** 2 <= r * r)
                t = np.where(ok, np.minimum(t, tc), t)
        t = np.where(inside, 0.0, t)
    return z0 + t


def box_entry_height_grid(
    s: Shape, centre: np.ndarray, srot: np.ndarray, xs: np.ndarray, ys: np.ndarray, z0: float
) -> np.ndarray:
    """``entry_height`` of a box on the grid ``xs`` x ``ys`` (float32, rows = ys), from planes.

    All rays are parallel, so each slab's entry and exit parameters are linear in (x, y): a plane, evaluated as a
    row plus a column (one pass over the grid). Entry = the last slab entered, exit = the first left; about a
    third of the passes of the per-point slab test, in float32 (a plane's rounding is below 0.1 um here).
    """
    dvec = srot[2, :]  # the ray direction (gel +z) in the box frame
    # Ray origin in the box frame, o_k = ox_k x + oy_k y + oc_k.
    ox, oy = srot[0, :], srot[1, :]
    oc = -centre[0] * ox - centre[1] * oy + (z0 - centre[2]) * dvec
    t_in = t_out = outside = None
    for k in range(3):
        h = float(s.half[k])
        if abs(dvec[k]) < EPS:  # parallel to this slab: inside it or missed everywhere
            o = _plane(ox[k], oy[k], oc[k], xs, ys)
            off = np.abs(o) > h
            outside = off if outside is None else outside | off
            continue
        # t = (+-h - o_k) / d_k; the near face is -h for d_k > 0.
        near, far = (-h, h) if dvec[k] > 0 else (h, -h)
        inv = 1.0 / dvec[k]
        t1 = _plane(-ox[k] * inv, -oy[k] * inv, (near - oc[k]) * inv, xs, ys)
        t2 = _plane(-ox[k] * inv, -oy[k] * inv, (far - oc[k]) * inv, xs, ys)
        t_in = t1 if t_in is None else np.maximum(t_in, t1, out=t_in)
        t_out = t2 if t_out is None else np.minimum(t_out, t2, out=t_out)
    shape = (len(ys), len(xs))
    if t_in is None:  # degenerate rotation: never happens for a unit direction
        return np.full(shape, np.inf, np.float32)
    np.maximum(t_in, 0.0, out=t_in)
    miss = t_out < t_in
    if outside is not None:
        miss |= outside
    t_in += np.float32(z0)
    t_in[miss] = np.inf
    return t_in


def _plane(a: float, b: float, c: float, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """a x + b y + c on the grid xs x ys (rows = ys), float32."""
    return (a * xs).astype(np.float32)[None, :] + (b * ys + c).astype(np.float32)[:, None]
