"""Compiled per-frame pass of ``height_field.HeightField.depth``: the stored heights below a plane, clipped.

The plane terms, the plane minus the stored heights, the clip to [0, gel thickness] and the zero ring around the
block made seven NumPy/OpenCV calls over the stored points (a GEMM with the heights as its added term, a clip,
four ring fills); here they are one vectorised loop over the block, in the same float32 operations.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def plane_indentation(heights: np.ndarray, x_m: np.ndarray, y_m: np.ndarray, rows: tuple[int, int],
                      cols: tuple[int, int], plane: tuple[float, float, float, float, float], top_m: float,
                      work: np.ndarray, pad: int) -> None:
    """Into ``work[ra:rb + 2 pad, ca:cb + 2 pad]``: zero ring ``pad`` wide around the block of stored points
    [ra, rb) x [ca, cb), and inside it clip(x_term[c] + y_term[r] - heights[r, c], 0, ``top_m``) with the plane
    terms x_term = (x_m - e0) a_x + e2, y_term = (y_m - e1) a_y, ``plane`` = (e0, e1, e2, a_x, a_y)."""
    ra, rb = rows
    ca, cb = cols
    e0, e1, e2 = np.float32(plane[0]), np.float32(plane[1]), np.float32(plane[2])
    a_x, a_y = np.float32(plane[3]), np.float32(plane[4])
    top = np.float32(top_m)
    zero = np.float32(0.0)
    n = cb - ca
    x_term = (x_m[ca:cb] - e0) * a_x + e2
    # Rows and blocks are sliced first so that every inner loop indexes with its bare loop variable: an offset
    # index (ca + c) keeps numba's negative-index check in the loop, which stops LLVM from vectorising it.
    for r in range(ra, rb + 2 * pad):
        o = work[r, ca:cb + 2 * pad]
        if r < ra + pad or r >= rb + pad:
            o[:] = zero
            continue
        o[:pad] = zero
        o[n + pad:] = zero
        z = heights[r - pad, ca:cb]
        y = (y_m[r - pad] - e1) * a_y
        inner = o[pad:pad + n]
        for c in range(n):
            v = (x_term[c] + y) - z[c]
            v = zero if v < zero else v
            inner[c] = top if v > top else v

