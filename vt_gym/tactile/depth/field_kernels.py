"""Compiled per-frame pass of ``height_field.HeightField.depth``: the stored heights below a plane, clipped.

The plane terms, the plane minus the stored heights, the clip to [0, gel thickness] and the zero ring around the
block made seven NumPy/OpenCV calls over the stored points (a GEMM with the heights as its added term, a clip,
four ring fills); here they are one vectorised loop over the block, in the same float32 operations.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def _plane_terms(x_m: np.ndarray, cols: tuple[int, int], plane: tuple[float, float, float, float, float],
                 top_m: float) -> tuple[np.ndarray, np.float32, np.float32, np.float32]:
    """The float32 plane terms both indentation kernels use: x_term = (x_m[ca:cb] - e0) a_x + e2 over the block's
    columns, e1 and a_y (y_term = (y_m - e1) a_y, per row) and the clip's top."""
    ca, cb = cols
    e0, e1, e2 = np.float32(plane[0]), np.float32(plane[1]), np.float32(plane[2])
    a_x, a_y = np.float32(plane[3]), np.float32(plane[4])
    return (x_m[ca:cb] - e0) * a_x + e2, e1, a_y, np.float32(top_m)


@njit(cache=True, nogil=True)
def plane_indentation(heights: np.ndarray, x_m: np.ndarray, y_m: np.ndarray, rows: tuple[int, int],
                      cols: tuple[int, int], plane: tuple[float, float, float, float, float], top_m: float,
                      work: np.ndarray, pad: int) -> None:
    """Into ``work[ra:rb + 2 pad, ca:cb + 2 pad]``: zero ring ``pad`` wide around the block of stored points
    [ra, rb) x [ca, cb), and inside it clip(x_term[c] + y_term[r] - heights[r, c], 0, ``top_m``) with the plane
    terms x_term = (x_m - e0) a_x + e2, y_term = (y_m - e1) a_y, ``plane`` = (e0, e1, e2, a_x, a_y)."""
    ra, rb = rows
    ca, cb = cols
    x_term, e1, a_y, top = _plane_terms(x_m, cols, plane, top_m)
    zero = np.float32(0.0)
    n = cb - ca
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



# The box filter below sums in float64; every sum is exact (so any order gives the same, correctly rounded result)
# when all non-zero values lie in [2^-33, 2^-3] m: each is then a multiple of 2^-56, and a sum of 25 of them stays
# below 2^2 x 2^-3 < 2^53 x 2^-56. A block with a value outside that range is left to OpenCV.
_EXACT_MIN = np.float32(2.0 ** -33)
_EXACT_MAX = np.float32(2.0 ** -3)
_ABS_MASK = np.uint32(0x7FFFFFFF)
_MIN_BITS = np.array([_EXACT_MIN], np.float32).view(np.uint32)[0]
_SPAN_BITS = np.array([_EXACT_MAX], np.float32).view(np.uint32)[0] - _MIN_BITS
BOX_SIZE = 5  # the one filter size compiled here (the default supersampling); other sizes go to OpenCV


@njit(cache=True, nogil=True)
def plane_indentation_box(heights: np.ndarray, x_m: np.ndarray, y_m: np.ndarray, rows: tuple[int, int],
                          cols: tuple[int, int], plane: tuple[float, float, float, float, float],
                          top_m: float, pad: int) -> np.ndarray:
    """The ring ``plane_indentation`` writes (the block of stored points [ra, rb) x [ca, cb) inside a zero ring
    ``pad`` wide) after ``cv2.blur(ring, (5, 5), borderType=BORDER_CONSTANT)``, as a new contiguous float32 array;
    an empty (0 x 0) one when a value falls outside the range where the float64 sums are exact (then call the two
    steps instead).

    OpenCV's box filter of float32 sums in float64 and scales by 1 / 25: with exact sums its result is
    float32(sum x (1 / 25)) whatever the order of the additions, which is what this computes: the indentation
    (the same float32 operations as ``plane_indentation``) inside a zero border, then per output row the column
    sums of five rows and the sum of five neighbouring column sums, loops over contiguous rows that LLVM
    vectorises.
    """
    ra, rb = rows
    ca, cb = cols
    x_term, e1, a_y, top = _plane_terms(x_m, cols, plane, top_m)
    zero = np.float32(0.0)
    n = cb - ca
    n_rows, n_cols = rb - ra + 2 * pad, n + 2 * pad
    half = BOX_SIZE // 2
    field = np.zeros((n_rows + 2 * half, n_cols + 2 * half), np.float32)  # the ring inside the filter's border
    bits = field.view(np.uint32)
    outside = 0
    for r in range(rb - ra):
        z = heights[ra + r, ca:cb]
        y = (y_m[ra + r] - e1) * a_y
        inner = field[half + pad + r, half + pad:half + pad + n]
        for c in range(n):
            v = (x_term[c] + y) - z[c]
            v = zero if v < zero else v
            inner[c] = top if v > top else v
        # on the bit patterns: +-0, or a positive float in [_EXACT_MIN, _EXACT_MAX] (NaN and inf are outside)
        row_bits = bits[half + pad + r, half + pad:half + pad + n]
        for c in range(n):
            b = row_bits[c]
            outside += ((b & _ABS_MASK) != 0) & ((b - _MIN_BITS) > _SPAN_BITS)
    if outside:
        return np.zeros((0, 0), np.float32)
    scale = 1.0 / (BOX_SIZE * BOX_SIZE)
    ring = np.empty((n_rows, n_cols), np.float32)
    width = n_cols + 2 * half
    column = np.zeros(width, np.float64)  # sum of the five field rows around the output row (exact)
    for t in range(BOX_SIZE - 1):
        f = field[t]
        for c in range(width):
            column[c] += np.float64(f[c])
    pairs = np.empty(width - 1, np.float64)
    for r in range(n_rows):
        enter = field[r + BOX_SIZE - 1]
        for c in range(width):
            column[c] += np.float64(enter[c])
        for c in range(width - 1):
            pairs[c] = column[c] + column[c + 1]
        p0, p2, c4 = pairs[0:n_cols], pairs[2:n_cols + 2], column[4:n_cols + 4]
        dst = ring[r]
        for c in range(n_cols):
            dst[c] = np.float32(((p0[c] + p2[c]) + c4[c]) * scale)
        leave = field[r]
        for c in range(width):
            column[c] -= np.float64(leave[c])
    return ring


@njit(cache=True, nogil=True)
def below_span(values: np.ndarray, limit: float) -> tuple[int, int]:
    """First index and one past the last index of ``values`` below ``limit`` ((0, 0) if none), as
    ``np.flatnonzero(values < limit)[[0, -1]]`` finds them when ``limit`` has the type NumPy compares in."""
    n = values.shape[0]
    first = 0
    while first < n and not values[first] < limit:
        first += 1
    if first == n:
        return 0, 0
    last = n - 1
    while not values[last] < limit:
        last -= 1
    return first, last + 1


@njit(cache=True, nogil=True)
def positive_box(samples: np.ndarray) -> tuple[int, int, int, int]:
    """``cv2.boundingRect((samples > 0).view(np.uint8))``: (x, y, width, height) of the positive samples,
    (0, 0, 0, 0) if none."""
    h, w = samples.shape
    r0, r1, c0, c1 = h, -1, w, -1
    for r in range(h):
        row = samples[r]
        lo, hi = w, -1
        for c in range(w):
            if row[c] > 0.0:
                lo = min(lo, c)
                hi = c
        if hi >= 0:
            r0 = min(r0, r)
            r1 = r
            c0 = min(c0, lo)
            c1 = max(c1, hi)
    if r1 < 0:
        return 0, 0, 0, 0
    return c0, r0, c1 - c0 + 1, r1 - r0 + 1


@njit(cache=True, nogil=True)
def field_window(d: np.ndarray, e: np.ndarray, grid: tuple[float, float, float, float, int, int, int],
                 field: tuple[float, float, float, float, int, int], row_min: np.ndarray, col_min: np.ndarray,
                 all_below: tuple[float, float]) -> tuple[int, np.ndarray, np.ndarray]:
    """The bookkeeping of ``HeightField.depth`` between the motion test and the compiled pass, in the same float64
    operations in the same order (no contraction into fused multiply-adds), for a field read by the cell filter.

    ``grid`` = (x0_m, y0_m, pitch_x_m, pitch_y_m, sub, n_cols, n_rows) of the FineGrid; ``field`` = (lo_x, lo_y,
    hi_x, hi_y, f0, g0) of the stored window; ``all_below`` = (rows_all_below, cols_all_below).
    Returns (status, ints, floats): status 0 when nothing can indent the gel (valid, no part), 2 when D or e is
    not finite (the Python bookkeeping then runs, and fails, as it did), 1 otherwise with
    ints = (i0, i1, j0, j1, ra, rb, ca, cb) and floats = (u0, u1, v0, v1, x_c, y_c, a_x, a_y, plane_top).
    """
    ints = np.zeros(8, np.int64)
    floats = np.zeros(9, np.float64)
    if not (np.all(np.isfinite(d)) and np.all(np.isfinite(e))):
        return 2, ints, floats
    d00, d01, d10, d11, d20, d21 = d[0, 0], d[0, 1], d[1, 0], d[1, 1], d[2, 0], d[2, 1]
    e0, e1, e2 = e[0], e[1], e[2]
    x0_m, y0_m, px, py, s, n_cols, n_rows = grid
    lo_x, lo_y, hi_x, hi_y, f0, g0 = field
    # where the stored window lands now: its corners (lo, lo), (lo, hi), (hi, lo), (hi, hi) moved
    nx0 = (lo_x - e0) * d00 + (lo_y - e1) * d10
    nx1 = (lo_x - e0) * d00 + (hi_y - e1) * d10
    nx2 = (hi_x - e0) * d00 + (lo_y - e1) * d10
    nx3 = (hi_x - e0) * d00 + (hi_y - e1) * d10
    ny0 = (lo_x - e0) * d01 + (lo_y - e1) * d11
    ny1 = (lo_x - e0) * d01 + (hi_y - e1) * d11
    ny2 = (hi_x - e0) * d01 + (lo_y - e1) * d11
    ny3 = (hi_x - e0) * d01 + (hi_y - e1) * d11
    f_lo = max(math.floor((min(min(nx0, nx1), min(nx2, nx3)) - x0_m) / px), 0)
    f_hi = min(math.ceil((max(max(nx0, nx1), max(nx2, nx3)) - x0_m) / px) + 1, n_cols * s)
    g_lo = max(math.floor((min(min(ny0, ny1), min(ny2, ny3)) - y0_m) / py), 0)
    g_hi = min(math.ceil((max(max(ny0, ny1), max(ny2, ny3)) - y0_m) / py) + 1, n_rows * s)
    j0, j1 = max(0, f_lo // s), min(n_cols, -(-f_hi // s))
    i0, i1 = max(0, g_lo // s), min(n_rows, -(-g_hi // s))
    if j1 <= j0 or i1 <= i0:
        return 0, ints, floats
    a_x = d20 * d00 + d21 * d01
    a_y = d20 * d10 + d21 * d11
    plane_top = abs(a_x) * max(abs(lo_x - e0), abs(hi_x - e0)) + abs(a_y) * max(abs(lo_y - e1), abs(hi_y - e1)) + e2
    # the rows and columns whose lowest stored height is below the plane's top (NumPy's float32 comparison of
    # ``_reaching``), widened by a cell
    if plane_top > all_below[0]:
        ra, rb = 0, row_min.shape[0]
    else:
        first, end = below_span(row_min, np.float32(plane_top))
        if end == 0:
            return 0, ints, floats
        ra, rb = max(0, first - s), min(row_min.shape[0], end + s)
    if plane_top > all_below[1]:
        ca, cb = 0, col_min.shape[0]
    else:
        first, end = below_span(col_min, np.float32(plane_top))
        if end == 0:
            return 0, ints, floats
        ca, cb = max(0, first - s), min(col_min.shape[0], end + s)
    centre = (s - 1) / 2.0
    sx, sy = s * px, s * py
    x_c, y_c = x0_m + (j0 * s + centre) * px, y0_m + (i0 * s + centre) * py
    u0, u1, u2 = d00 * sx / px, d01 * sy / px, (d00 * x_c + d01 * y_c + e0 - x0_m) / px - f0
    v0, v1, v2 = d10 * sx / py, d11 * sy / py, (d10 * x_c + d11 * y_c + e1 - y0_m) / py - g0
    reach = s // 2 + 2
    last_j, last_i = j1 - j0 - 1, i1 - i0 - 1
    us1, us2, us3 = u2 + u0 * last_j, u2 + u1 * last_i, u2 + u0 * last_j + u1 * last_i
    vs1, vs2, vs3 = v2 + v0 * last_j, v2 + v1 * last_i, v2 + v0 * last_j + v1 * last_i
    ca = max(ca, math.floor(min(min(u2, us1), min(us2, us3))) - reach)
    cb = min(cb, math.floor(max(max(u2, us1), max(us2, us3))) + 1 + reach)
    ra = max(ra, math.floor(min(min(v2, vs1), min(vs2, vs3))) - reach)
    rb = min(rb, math.floor(max(max(v2, vs1), max(vs2, vs3))) + 1 + reach)
    if cb <= ca or rb <= ra:
        return 0, ints, floats
    ints[0], ints[1], ints[2], ints[3], ints[4], ints[5], ints[6], ints[7] = i0, i1, j0, j1, ra, rb, ca, cb
    floats[0], floats[1], floats[2], floats[3] = u0, u1, v0, v1
    floats[4], floats[5], floats[6], floats[7], floats[8] = x_c, y_c, a_x, a_y, plane_top
    return 1, ints, floats
