"""Compiled entry heights of a box on a regular grid of gel points (the box compounds' height fields' inner loop).

A ridged connector is a compound of a dozen boxes, each a few float32 passes over its window in NumPy, which made
its field builds the slowest frames of the task. Here, per grid row, the slab test's linear inequalities give the
interval of columns whose rays can hit the box (widened by a column each side), and only those points are
tested, in float64 (the NumPy version's float32 planes rounded to 0.1 um). The grid must be evenly spaced.
"""

from __future__ import annotations

import numpy as np
from numba import njit

_PARALLEL_EPS = 1e-12  # a ray direction component below this is parallel to the slab


@njit(cache=True, nogil=True)
def _clip_interval(a: float, b: float, lo: float, hi: float) -> tuple[float, float]:
    """[lo, hi] intersected with {x: a x + b <= 0}."""
    if a > 0.0:
        hi = min(hi, -b / a)
    elif a < 0.0:
        lo = max(lo, -b / a)
    elif b > 0.0:
        lo, hi = 1.0, 0.0
    return lo, hi


@njit(cache=True, nogil=True)
def lower_to_box_entry(half: np.ndarray, centre: np.ndarray, srot: np.ndarray, xs: np.ndarray, ys: np.ndarray,
                       z0: float, out: np.ndarray) -> None:
    """Lower ``out[i, j]`` to the gel height where the ray from (xs[j], ys[i], z0) along +z enters the box.

    ``srot``: the box axes (columns) in the gel frame; a ray starting inside the box enters at z0. Along the ray,
    slab k is entered at t1_k = p_k x + q_k and left at t2_k = p_k x + r_k (x the column position, q and r
    per row); the ray hits where max(t1, 0) <= min(t2), and parallel slabs hold |o_k| <= h_k.
    """
    nx = xs.size
    if nx == 0:
        return
    x_first, x_last = xs[0], xs[nx - 1]
    step = (x_last - x_first) / (nx - 1) if nx > 1 else 1.0
    p = np.zeros(3)
    q = np.zeros(3)
    r = np.zeros(3)
    par = np.zeros(3, dtype=np.bool_)
    for i in range(ys.size):
        y = ys[i]
        for k in range(3):
            # ray origin in the box frame: o_k = ox_k x + c_k
            ox = srot[0, k]
            c = (y - centre[1]) * srot[1, k] + (z0 - centre[2]) * srot[2, k] - centre[0] * srot[0, k]
            d = srot[2, k]
            h = half[k]
            if abs(d) < _PARALLEL_EPS:
                par[k] = True
                p[k] = ox
                q[k] = c - h  # o - h <= 0 and -o - h <= 0
                r[k] = c + h
                continue
            par[k] = False
            inv = 1.0 / d
            near, far = (-h, h) if d > 0.0 else (h, -h)
            p[k] = -ox * inv
            q[k] = (near - c) * inv
            r[k] = (far - c) * inv
        lo, hi = x_first - step, x_last + step
        for k in range(3):
            if par[k]:
                lo, hi = _clip_interval(p[k], q[k], lo, hi)
                lo, hi = _clip_interval(-p[k], -r[k], lo, hi)
                continue
            lo, hi = _clip_interval(-p[k], -r[k], lo, hi)  # t2_k >= 0
            for m in range(3):
                if not par[m]:
                    lo, hi = _clip_interval(p[m] - p[k], q[m] - r[k], lo, hi)  # t1_m <= t2_k
        if hi < lo:
            continue
        j0 = max(0, int(np.floor((lo - x_first) / step)) - 1) if nx > 1 else 0
        j1 = min(nx, int(np.ceil((hi - x_first) / step)) + 2) if nx > 1 else 1
        for j in range(j0, j1):
            x = xs[j]
            t_in = 0.0
            t_out = np.inf
            miss = False
            for k in range(3):
                if par[k]:
                    o = p[k] * x + q[k]
                    if o > 0.0 or p[k] * x + r[k] < 0.0:
                        miss = True
                    continue
                t1 = p[k] * x + q[k]
                t2 = p[k] * x + r[k]
                if t1 > t_in:
                    t_in = t1
                if t2 < t_out:
                    t_out = t2
            if miss or t_out < t_in:
                continue
            z = z0 + t_in
            if z < out[i, j]:
                out[i, j] = z


@njit(cache=True, nogil=True)
def lower_to_boxes_entry(halves: np.ndarray, centres: np.ndarray, srots: np.ndarray, windows: np.ndarray,
                         xs: np.ndarray, ys: np.ndarray, z0: float, out: np.ndarray) -> None:
    """``lower_to_box_entry`` of each box n on the grid points inside its window (x0, x1, y0, y1) = windows[n]
    (xs[j] in [x0, x1], ys[i] in [y0, y1]): one call for a compound of many boxes instead of one per box."""
    for n in range(halves.shape[0]):
        j0 = np.searchsorted(xs, windows[n, 0])
        j1 = np.searchsorted(xs, windows[n, 1], side="right")
        i0 = np.searchsorted(ys, windows[n, 2])
        i1 = np.searchsorted(ys, windows[n, 3], side="right")
        if j1 <= j0 or i1 <= i0:
            continue
        lower_to_box_entry(halves[n], centres[n], srots[n], xs[j0:j1], ys[i0:i1], z0, out[i0:i1, j0:j1])


@njit(cache=True, nogil=True)
def place_boxes(origin: np.ndarray, rot: np.ndarray, com_pos: np.ndarray, com_rot: np.ndarray, pos: np.ndarray,
                rots: np.ndarray, half: np.ndarray, lift_m: float) -> tuple[np.ndarray, ...]:
    """Boxes of one link (centres ``pos``, axes ``rots``, half sizes ``half`` in its inertial frame at world
    (com_pos, com_rot)) in the gel frame at (origin, rot): centres (N, 3), axes (N, 3, 3), and the (x, y) bounds
    lo, hi (N, 2) of each one's part below z = lift_m, with ``below`` (N,) False for a box entirely above it."""
    n = pos.shape[0]
    axes = np.zeros((3, 3))  # rot^T com_rot, and base = rot^T (com_pos - origin), by element (no BLAS in numba)
    base = np.zeros(3)
    for i in range(3):
        for k in range(3):
            base[i] += rot[k, i] * (com_pos[k] - origin[k])
            for j in range(3):
                axes[i, j] += rot[k, i] * com_rot[k, j]
    centres = np.empty((n, 3))
    srots = np.empty((n, 3, 3))
    lo = np.full((n, 2), np.inf)
    hi = np.full((n, 2), -np.inf)
    below = np.zeros(n, dtype=np.bool_)
    corners = np.empty((8, 3))
    for b in range(n):
        for i in range(3):
            centres[b, i] = base[i] + axes[i, 0] * pos[b, 0] + axes[i, 1] * pos[b, 1] + axes[i, 2] * pos[b, 2]
            for j in range(3):
                srots[b, i, j] = axes[i, 0] * rots[b, 0, j] + axes[i, 1] * rots[b, 1, j] + axes[i, 2] * rots[b, 2, j]
        for c in range(8):  # corner c: sign bits x 4, y 2, z 1 (primitives.CORNER_SIGNS)
            sx = half[b, 0] if c & 4 else -half[b, 0]
            sy = half[b, 1] if c & 2 else -half[b, 1]
            sz = half[b, 2] if c & 1 else -half[b, 2]
            for i in range(3):
                corners[c, i] = centres[b, i] + srots[b, i, 0] * sx + srots[b, i, 1] * sy + srots[b, i, 2] * sz
        for c in range(8):
            if corners[c, 2] - lift_m < 0.0:
                below[b] = True
                for i in range(2):
                    lo[b, i] = min(lo[b, i], corners[c, i])
                    hi[b, i] = max(hi[b, i], corners[c, i])
        for c in range(8):  # edges (c, c | bit) that cross the plane
            for bit in (1, 2, 4):
                if c & bit:
                    continue
                m = c | bit
                za, zb = corners[c, 2] - lift_m, corners[m, 2] - lift_m
                if (za < 0.0) == (zb < 0.0):
                    continue
                below[b] = True
                t = za / (za - zb)
                for i in range(2):
                    v = corners[c, i] + t * (corners[m, i] - corners[c, i])
                    lo[b, i] = min(lo[b, i], v)
                    hi[b, i] = max(hi[b, i], v)
    return centres, srots, lo, hi, below
