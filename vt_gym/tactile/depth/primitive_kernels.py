"""Compiled ray/primitive entry heights (sphere, box, capsule, cylinder) at a list of gel points.

The exact per-link path evaluates a curved primitive at every sample of its window and at 25 sub-samples of each
rim sample, every frame the link moves; NumPy's dozen passes per shape cost most of such a frame.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

_EPS = 1e-12  # a ray direction component below this is parallel to the slab or the axis
KIND_SPHERE, KIND_BOX, KIND_CAPSULE, KIND_CYLINDER = 0, 1, 2, 3


@njit(cache=True, nogil=True, inline="always")
def _entry(kinds: np.ndarray, radii: np.ndarray, halves: np.ndarray, centres: np.ndarray, srots: np.ndarray, n: int,
           x: float, y: float, z0: float) -> float:
    """Gel height where the ray from (x, y, z0) along gel +z enters shape n (z0 from inside, inf: miss).

    Shape n: kinds[n], radii[n], halves[n] (3,), centres[n] (3,) and axes srots[n] (3, 3), read by element (a
    view per call would cost more than the intersection).
    """
    kind, radius = kinds[n], radii[n]
    dx, dy = x - centres[n, 0], y - centres[n, 1]
    cz = centres[n, 2]
    if kind == KIND_SPHERE:
        r2 = radius * radius - dx * dx - dy * dy
        if r2 < 0.0:
            return np.inf
        root = math.sqrt(r2)
        if cz + root < z0:
            return np.inf
        return max(cz - root, z0)
    d = z0 - cz
    o0 = dx * srots[n, 0, 0] + dy * srots[n, 1, 0] + d * srots[n, 2, 0]
    o1 = dx * srots[n, 0, 1] + dy * srots[n, 1, 1] + d * srots[n, 2, 1]
    o2 = dx * srots[n, 0, 2] + dy * srots[n, 1, 2] + d * srots[n, 2, 2]
    v0, v1, v2 = srots[n, 2, 0], srots[n, 2, 1], srots[n, 2, 2]
    if kind == KIND_BOX:
        t_in, t_out = -np.inf, np.inf
        for k in range(3):
            o = o0 if k == 0 else (o1 if k == 1 else o2)
            v = v0 if k == 0 else (v1 if k == 1 else v2)
            h = halves[n, k]
            if abs(v) < _EPS:
                if abs(o) > h:
                    t_out = -np.inf
                continue
            t1, t2 = (-h - o) / v, (h - o) / v
            t_in = max(t_in, min(t1, t2))
            t_out = min(t_out, max(t1, t2))
        t0 = max(t_in, 0.0)
        return z0 + t0 if t_out >= t0 else np.inf
    r, hl = radius, halves[n, 2]
    t = np.inf
    a = v0 * v0 + v1 * v1
    if a > _EPS:  # lateral surface of the infinite cylinder, kept where |z| <= hl
        b = o0 * v0 + o1 * v1
        c = o0 * o0 + o1 * o1 - r * r
        disc = b * b - a * c
        if disc >= 0.0:
            sq = math.sqrt(disc)
            ts = max((-b - sq) / a, 0.0)
            if (-b + sq) / a >= 0.0 and abs(o2 + ts * v2) <= hl:
                t = ts
    if kind == KIND_CAPSULE:
        for zc in (-hl, hl):
            oz = o2 - zc
            b = o0 * v0 + o1 * v1 + oz * v2
            c = o0 * o0 + o1 * o1 + oz * oz - r * r
            disc = b * b - c
            if disc >= 0.0:
                sq = math.sqrt(disc)
                if -b + sq >= 0.0:
                    t = min(t, max(-b - sq, 0.0))
    else:  # cylinder caps
        if abs(v2) > _EPS:
            for zc in (-hl, hl):
                tc = (zc - o2) / v2
                if tc >= 0.0 and (o0 + tc * v0) ** 2 + (o1 + tc * v1) ** 2 <= r * r:
                    t = min(t, tc)
        if o0 * o0 + o1 * o1 <= r * r and abs(o2) <= hl:
            t = 0.0
    return z0 + t


@njit(cache=True, nogil=True)
def entry_heights(kind: int, radius: float, half: np.ndarray, centre: np.ndarray, srot: np.ndarray, xs: np.ndarray,
                  ys: np.ndarray, z0: float) -> np.ndarray:
    """``_entry`` of one shape at the points (xs[p], ys[p])."""
    kinds, radii = np.array([kind]), np.array([radius])
    halves, centres, srots = half.reshape(1, 3), centre.reshape(1, 3), srot.reshape(1, 3, 3)
    out = np.empty(xs.size)
    for p in range(xs.size):
        out[p] = _entry(kinds, radii, halves, centres, srots, 0, xs[p], ys[p], z0)
    return out


@njit(cache=True, nogil=True)
def _first_above(values: np.ndarray, x: float, right: bool) -> int:
    """np.searchsorted(values, x, side="right" if right else "left")."""
    lo, hi = 0, values.size
    while lo < hi:
        mid = (lo + hi) // 2
        if values[mid] < x or (right and values[mid] == x):
            lo = mid + 1
        else:
            hi = mid
    return lo


@njit(cache=True, nogil=True)
def exact_indentation(kinds: np.ndarray, radii: np.ndarray, halves: np.ndarray, centres: np.ndarray,
                      srots: np.ndarray, windows: np.ndarray, xs: np.ndarray, ys: np.ndarray, z0: float,
                      thickness_m: float, sub: int, threshold_m: float, pitch_x_m: float,
                      pitch_y_m: float) -> np.ndarray:
    """Indentation (m) of primitives at the sample grid xs x ys, supersampled where it bends sharply.

    As ``ExactLinkSource._measure`` with ``placement.shape_indentation``: shape n counts at the samples within
    ``windows[n]`` (x0, x1, y0, y1, already widened by a pitch); samples whose second difference (zero outside)
    exceeds ``threshold_m`` become the mean of ``sub`` x ``sub`` sub-samples over their cell.
    """
    h, w = ys.size, xs.size
    depth = np.zeros((h, w))
    for n in range(kinds.size):
        j0, j1 = _first_above(xs, windows[n, 0], False), _first_above(xs, windows[n, 1], True)
        i0, i1 = _first_above(ys, windows[n, 2], False), _first_above(ys, windows[n, 3], True)
        for i in range(i0, i1):
            for j in range(j0, j1):
                z = _entry(kinds, radii, halves, centres, srots, n, xs[j], ys[i], z0)
                depth[i, j] = max(depth[i, j], min(max(-z, 0.0), thickness_m))
    if sub <= 1:
        return depth
    out = depth.copy()
    for i in range(h):
        for j in range(w):
            d = depth[i, j]
            up = depth[i - 1, j] if i > 0 else 0.0
            down = depth[i + 1, j] if i + 1 < h else 0.0
            left = depth[i, j - 1] if j > 0 else 0.0
            right = depth[i, j + 1] if j + 1 < w else 0.0
            if max(abs(up - 2.0 * d + down), abs(left - 2.0 * d + right)) <= threshold_m:
                continue
            cx, cy = xs[j], ys[i]
            lowest = np.full((sub, sub), np.inf)  # entry height per sub-sample over the shapes that count here
            for n in range(kinds.size):
                if not (windows[n, 0] <= cx <= windows[n, 1] and windows[n, 2] <= cy <= windows[n, 3]):
                    continue
                for a in range(sub):
                    y = cy + (a - (sub - 1) / 2.0) / sub * pitch_y_m
                    for b in range(sub):
                        x = cx + (b - (sub - 1) / 2.0) / sub * pitch_x_m
                        lowest[a, b] = min(lowest[a, b], _entry(kinds, radii, halves, centres, srots, n, x, y, z0))
            total = 0.0
            for a in range(sub):
                for b in range(sub):
                    total += min(max(-lowest[a, b], 0.0), thickness_m)
            out[i, j] = total / (sub * sub)
    return out
