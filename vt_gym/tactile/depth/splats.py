"""Compiled max-combination of paraboloid footprints on the sample grid (the soft bodies' node and contact splats).

A squeezed fruit presses hundreds of FEM nodes and contacts into the gel; NumPy evaluated every footprint over the
whole window (chunks of 64 x window), here each footprint only over the samples within its radius.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def splat_paraboloids(cx: np.ndarray, cy: np.ndarray, peak: np.ndarray, radius: np.ndarray, xs: np.ndarray,
                      ys: np.ndarray) -> np.ndarray:
    """max over n of peak[n] (1 - d^2 / radius[n]^2), clipped at 0, d the distance of sample (xs[j], ys[i]) from
    (cx[n], cy[n]); xs and ys ascending."""
    depth = np.zeros((ys.size, xs.size))
    for n in range(cx.size):
        r = radius[n]
        inv_r2 = 1.0 / (r * r)
        j0, j1 = np.searchsorted(xs, cx[n] - r), np.searchsorted(xs, cx[n] + r, side="right")
        i0, i1 = np.searchsorted(ys, cy[n] - r), np.searchsorted(ys, cy[n] + r, side="right")
        for i in range(i0, i1):
            dy2 = (ys[i] - cy[n]) ** 2
            for j in range(j0, j1):
                foot = peak[n] * (1.0 - (dy2 + (xs[j] - cx[n]) ** 2) * inv_r2)
                if foot > depth[i, j]:
                    depth[i, j] = foot
    return depth
