"""The fruit's per-physics-step passes, compiled (numba, cached on disk): anchor force, stability, stem, centre.

Each keeps the operation order of the NumPy formulation it replaced, so its results are bit-identical to it.
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def pairwise_sum(a: np.ndarray) -> float:
    """NumPy's summation order for a contiguous row (8 accumulators, halves above 128), so sums match it bit for bit."""
    n = a.size
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[i]
        return res
    if n > 128:
        half = n // 2
        half -= half % 8
        return pairwise_sum(a[:half]) + pairwise_sum(a[half:])
    r0, r1, r2, r3, r4, r5, r6, r7 = a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7]
    i = 8
    whole = n - n % 8
    while i < whole:
        r0 += a[i]
        r1 += a[i + 1]
        r2 += a[i + 2]
        r3 += a[i + 3]
        r4 += a[i + 4]
        r5 += a[i + 5]
        r6 += a[i + 6]
        r7 += a[i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[i]
        i += 1
    return res


@numba.njit(cache=True, nogil=True)
def anchor_force(nodes: np.ndarray, tets: np.ndarray, dm_inv: np.ndarray, g: np.ndarray, mu: float, lam: float,
                 anchored_mass_kg: float, gravity: np.ndarray, out: np.ndarray) -> None:
    """AnchorReaction's force into ``out`` (3,): the arithmetic of its NumPy form, operation for operation."""
    n = tets.shape[0]
    pg = np.empty((3, n))
    e1 = np.empty(3)
    e2 = np.empty(3)
    e3 = np.empty(3)
    f0 = np.empty(3)
    f1 = np.empty(3)
    f2 = np.empty(3)
    for t in range(n):
        i0, i1, i2, i3 = tets[t, 0], tets[t, 1], tets[t, 2], tets[t, 3]
        for r in range(3):
            x0 = nodes[i0, r]
            e1[r] = nodes[i1, r] - x0
            e2[r] = nodes[i2, r] - x0
            e3[r] = nodes[i3, r] - x0
        for r in range(3):
            f0[r] = e1[r] * dm_inv[0, 0, t] + e2[r] * dm_inv[1, 0, t] + e3[r] * dm_inv[2, 0, t]
            f1[r] = e1[r] * dm_inv[0, 1, t] + e2[r] * dm_inv[1, 1, t] + e3[r] * dm_inv[2, 1, t]
            f2[r] = e1[r] * dm_inv[0, 2, t] + e2[r] * dm_inv[1, 2, t] + e3[r] * dm_inv[2, 2, t]
        # the columns of cof(F)
        c12x, c12y, c12z = f1[1] * f2[2] - f1[2] * f2[1], f1[2] * f2[0] - f1[0] * f2[2], f1[0] * f2[1] - f1[1] * f2[0]
        c20x, c20y, c20z = f2[1] * f0[2] - f2[2] * f0[1], f2[2] * f0[0] - f2[0] * f0[2], f2[0] * f0[1] - f2[1] * f0[0]
        c01x, c01y, c01z = f0[1] * f1[2] - f0[2] * f1[1], f0[2] * f1[0] - f0[0] * f1[2], f0[0] * f1[1] - f0[1] * f1[0]
        j = f0[0] * c12x + f0[1] * c12y + f0[2] * c12z
        i_c = ((f0[0] * f0[0] + f1[0] * f1[0] + f2[0] * f2[0]) + (f0[1] * f0[1] + f1[1] * f1[1] + f2[1] * f2[1])
               + (f0[2] * f0[2] + f1[2] * f1[2] + f2[2] * f2[2]))
        c1 = mu * (1.0 - 1.0 / (i_c + 1.0))
        c2 = lam * (j - 1.0) - 0.75 * mu
        g0, g1, g2 = g[0, t], g[1, t], g[2, t]
        pg[0, t] = c1 * (f0[0] * g0 + f1[0] * g1 + f2[0] * g2) + c2 * (c12x * g0 + c20x * g1 + c01x * g2)
        pg[1, t] = c1 * (f0[1] * g0 + f1[1] * g1 + f2[1] * g2) + c2 * (c12y * g0 + c20y * g1 + c01y * g2)
        pg[2, t] = c1 * (f0[2] * g0 + f1[2] * g1 + f2[2] * g2) + c2 * (c12z * g0 + c20z * g1 + c01z * g2)
    for r in range(3):
        out[r] = pairwise_sum(pg[r]) - anchored_mass_kg * gravity[r]


# stability_code's verdict for an inverted tetrahedron (SoftFruit.trace_stability lets only this one go on).
INVERTED_CODE = 4


@numba.njit(cache=True, nogil=True)
def stability_code(nodes: np.ndarray, tets: np.ndarray, rest_centre: np.ndarray, distance_limit_sq: float,
                   span_limit_sq: float) -> int:
    """The mesh's state as an index into SoftFruit's unstable causes (vt_gym.sim.fruits.fruit): 0 stable, 1 non-finite,
    2 runaway (bounding box's far corner), 3 grown, 4 inverted."""
    far_sq = 0.0
    span_sq = 0.0
    finite = True
    for r in range(3):
        hi = nodes[0, r]
        lo = hi
        for i in range(nodes.shape[0]):
            v = nodes[i, r]
            if v != v:
                finite = False
            hi = max(hi, v)
            lo = min(lo, v)
        far = max(hi - rest_centre[r], rest_centre[r] - lo)
        far_sq += far * far
        span_sq += (hi - lo) * (hi - lo)
    if not finite or not math.isfinite(far_sq + span_sq):
        return 1
    if far_sq > distance_limit_sq:
        return 2
    if span_sq > span_limit_sq:
        return 3
    for t in range(tets.shape[0]):
        i0, i1, i2, i3 = tets[t, 0], tets[t, 1], tets[t, 2], tets[t, 3]
        a0, a1, a2 = nodes[i1, 0] - nodes[i0, 0], nodes[i1, 1] - nodes[i0, 1], nodes[i1, 2] - nodes[i0, 2]
        b0, b1, b2 = nodes[i2, 0] - nodes[i0, 0], nodes[i2, 1] - nodes[i0, 1], nodes[i2, 2] - nodes[i0, 2]
        c0, c1, c2 = nodes[i3, 0] - nodes[i0, 0], nodes[i3, 1] - nodes[i0, 1], nodes[i3, 2] - nodes[i0, 2]
        det = a0 * (b1 * c2 - b2 * c1) + a1 * (b2 * c0 - b0 * c2) + a2 * (b0 * c1 - b1 * c0)
        if det <= 0.0:
            return INVERTED_CODE
    return 0


@numba.njit(cache=True, nogil=True)
def relax_stem(nodes: np.ndarray, tets: np.ndarray, dm_inv: np.ndarray, g: np.ndarray, mu: float, lam: float,
               anchored_mass_kg: float, gravity: np.ndarray, stem_stiffness_n_m: float, gain: float,
               offset: np.ndarray, anchored: np.ndarray, anchor_rest: np.ndarray) -> None:
    """One step of the kinematic pedicel: ``offset`` (3,) relaxes towards the spring's balance, the anchors follow."""
    force = np.empty(3)
    anchor_force(nodes, tets, dm_inv, g, mu, lam, anchored_mass_kg, gravity, force)
    for r in range(3):
        target = -force[r] / stem_stiffness_n_m
        offset[r] = offset[r] + gain * (target - offset[r])
    for k in range(anchored.size):
        for r in range(3):
            nodes[anchored[k], r] = anchor_rest[k, r] + offset[r]


@numba.njit(cache=True, nogil=True)
def node_centre(nodes: np.ndarray, inv_n: float, out: np.ndarray) -> None:
    """Mean of the nodes into ``out`` (3,), summed row after row as NumPy's ``sum(axis=0)`` does."""
    for r in range(3):
        out[r] = nodes[0, r]
    for i in range(1, nodes.shape[0]):
        for r in range(3):
            out[r] += nodes[i, r]
    for r in range(3):
        out[r] *= inv_n
