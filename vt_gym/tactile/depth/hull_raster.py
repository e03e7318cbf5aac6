"""Compiled z-buffer of a hull's lower faces on a regular grid of gel points (the hull height fields' inner loop).

A field of the egg's hull is ~10^5 fine points under a few hundred faces; NumPy's point-in-triangle pairs made its
builds the slowest frames of all tasks. Here each face scans, row by row, the grid points between its edges (plus
a column each side, where the same edge test as before decides). ``cache=True``: the compilation is paid once per
machine (numba's on-disk cache), not per process.
"""

from __future__ import annotations

import numpy as np
from numba import njit

EDGE_TOLERANCE_M2 = 1e-14  # points on a shared edge belong to both faces, no cracks (as hulls.hull_entry_height)


@njit(cache=True, nogil=True)
def _first_at_least(values: np.ndarray, x: float) -> int:
    lo, hi = 0, values.size
    while lo < hi:
        mid = (lo + hi) // 2
        if values[mid] < x:
            lo = mid + 1
        else:
            hi = mid
    return lo


@njit(cache=True, nogil=True)
def raster_lower_faces(tri: np.ndarray, normal: np.ndarray, offset: np.ndarray, xs: np.ndarray, ys: np.ndarray,
                       out: np.ndarray, lift_m: float = 0.0) -> None:
    """Lower ``out[i, j]`` to the height where the vertical ray at (xs[j], ys[i]) enters one of the faces, plus
    ``lift_m`` (faces placed in a lowered frame).

    tri (K, 3, 3), normal (K, 3), offset (K,): the faces' corners, normals (z < 0) and plane offsets n.p. ``out``
    may be float32: rounding is monotonic, so lowering it in place gives the rounded minimum over the faces.
    """
    tol = EDGE_TOLERANCE_M2
    pad = 1e-9
    for k in range(tri.shape[0]):
        ax, ay = tri[k, 0, 0], tri[k, 0, 1]
        bx, by = tri[k, 1, 0], tri[k, 1, 1]
        cx, cy = tri[k, 2, 0], tri[k, 2, 1]
        j0 = _first_at_least(xs, min(ax, bx, cx) - pad)
        j1 = _first_at_least(xs, max(ax, bx, cx) + pad)
        i0 = _first_at_least(ys, min(ay, by, cy) - pad)
        i1 = _first_at_least(ys, max(ay, by, cy) + pad)
        if j1 <= j0 or i1 <= i0:
            continue
        nx, ny, nz, d = normal[k, 0], normal[k, 1], normal[k, 2], offset[k]
        for i in range(i0, i1):
            py = ys[i]
            # the row's crossing of the triangle: x range of its edges at y = py, widened by a column each side
            # (the edge tests below decide; the range only skips points that are surely outside)
            lo, hi = np.inf, -np.inf
            for (ux, uy, vx, vy) in ((ax, ay, bx, by), (bx, by, cx, cy), (cx, cy, ax, ay)):
                if min(uy, vy) - pad <= py <= max(uy, vy) + pad:
                    if abs(vy - uy) > pad:
                        t = min(max((py - uy) / (vy - uy), 0.0), 1.0)
                        x = ux + t * (vx - ux)
                        lo, hi = min(lo, x), max(hi, x)
                    else:  # an edge along the row: both its ends
                        lo, hi = min(lo, ux, vx), max(hi, ux, vx)
            if hi < lo:
                continue
            ja = max(j0, _first_at_least(xs, lo - pad) - 1)
            jb = min(j1, _first_at_least(xs, hi + pad) + 1)
            for j in range(ja, jb):
                px = xs[j]
                e0 = (bx - ax) * (py - ay) - (by - ay) * (px - ax)
                e1 = (cx - bx) * (py - by) - (cy - by) * (px - bx)
                e2 = (ax - cx) * (py - cy) - (ay - cy) * (px - cx)
                if (e0 >= -tol and e1 >= -tol and e2 >= -tol) or (e0 <= tol and e1 <= tol and e2 <= tol):
                    z = (d - nx * px - ny * py) / nz + lift_m
                    if z < out[i, j]:
                        out[i, j] = z
