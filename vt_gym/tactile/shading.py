"""Compiled inner loops of ``optics.DigitOptics.render``: shading on the sample grid, then one pass over the pixels.

The NumPy/OpenCV version made a dozen passes over sample-size arrays and three over pixel-size float arrays
(bilinear upsampling of the colour change, its sum with the background, the rounding to the signed form), each a
separate call; here the shading is one loop over the samples and the pixels are written once.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def shade_samples(depth: np.ndarray, i0: int, j0: int, neg_lx: np.ndarray, neg_ly: np.ndarray, lz: np.ndarray,
                  gain: np.ndarray, bright_gain: np.ndarray, colors: np.ndarray, sobel_x: float, sobel_y: float,
                  bright_rate: float, brightness: bool) -> np.ndarray:
    """Colour change (h, w, 3) of the smoothed samples ``depth`` at ``[i0:, j0:]`` (see ``DigitOptics.render``).

    Gradient: 3x3 Sobel (border replicated) times ``sobel_x``/``sobel_y``; per LED l the Lambert term's change
    gain (max(n.l, 0) - n0.l) with n.l = (-h_x l_x - h_y l_y - l_z) / N; plus, if ``brightness``, the brightness
    expm1(depth x ``bright_rate``) x bright_gain in every channel.

    Row by row, each step a loop over slices indexed by the bare loop variable (an offset index keeps numba's
    negative-index check in the loop, which stops LLVM from vectorising it); the arithmetic and its float32/float64
    types are those of the per-sample formula.
    """
    h, w = depth.shape
    n_lights = lz.shape[0]
    out = np.empty((h, w, 3), np.float32)
    gx = np.empty(w, np.float64)
    gy = np.empty(w, np.float64)
    inv_n = np.empty(w, np.float64)
    acc = np.empty((3, w), np.float64)
    # column neighbours (border replicated) of every sample column
    jm = np.empty(w, np.int64)
    jp = np.empty(w, np.int64)
    for j in range(w):
        jm[j] = max(j - 1, 0)
        jp[j] = min(j + 1, w - 1)
    for i in range(h):
        top, mid, bot = depth[max(i - 1, 0)], depth[i], depth[min(i + 1, h - 1)]
        si = i0 + i
        for j in range(w):
            a, b = jm[j], jp[j]
            gx[j] = ((top[b] - top[a]) + 2.0 * (mid[b] - mid[a]) + (bot[b] - bot[a])) * sobel_x
            gy[j] = ((bot[a] - top[a]) + 2.0 * (bot[j] - top[j]) + (bot[b] - top[b])) * sobel_y
        for j in range(w):
            inv_n[j] = 1.0 / math.sqrt(1.0 + gx[j] * gx[j] + gy[j] * gy[j])
        if brightness:
            bright_row = bright_gain[si, j0:j0 + w]
            for j in range(w):
                # expm1(0) x gain is 0 (expm1 is a library call per sample: most of the loop's cost)
                bright = 0.0 if mid[j] == 0.0 else math.expm1(mid[j] * bright_rate) * bright_row[j]
                acc[0, j] = bright * colors[n_lights, 0]
                acc[1, j] = bright * colors[n_lights, 1]
                acc[2, j] = bright * colors[n_lights, 2]
        else:
            acc[:, :] = 0.0
        for li in range(n_lights):
            lx_row = neg_lx[li, si, j0:j0 + w]
            ly_row = neg_ly[li, si, j0:j0 + w]
            lz_row = lz[li, si, j0:j0 + w]
            gain_row = gain[li, si, j0:j0 + w]
            cr, cg, cb = colors[li, 0], colors[li, 1], colors[li, 2]
            r_row, g_row, b_row = acc[0], acc[1], acc[2]
            for j in range(w):
                l_z = lz_row[j]
                ndotl = (lx_row[j] * gx[j] + ly_row[j] * gy[j] - l_z) * inv_n[j]
                term = (max(ndotl, 0.0) + l_z) * gain_row[j]
                r_row[j] += term * cr
                g_row[j] += term * cg
                b_row[j] += term * cb
        o = out[i]
        for j in range(w):
            o[j, 0] = acc[0, j]
            o[j, 1] = acc[1, j]
            o[j, 2] = acc[2, j]
    return out


@njit(cache=True, nogil=True)
def _taps(n_px: int, origin_px: int, step: int, n_samples: int) -> tuple[np.ndarray, np.ndarray]:
    """Bilinear taps of ``cv2.resize`` (INTER_LINEAR, integer factor ``step``, border replicated): for each of
    ``n_px`` pixels from ``origin_px`` on, the lower sample index and the upper sample's weight."""
    index = np.empty(n_px, np.int64)
    weight = np.empty(n_px, np.float64)
    for p in range(n_px):
        f = (origin_px + p + 0.5) / step - 0.5
        k = int(math.floor(f))
        a = f - k
        if k < 0:
            k, a = 0, 0.0
        if k >= n_samples - 1:
            k, a = n_samples - 1, 0.0
        index[p] = k
        weight[p] = a
    return index, weight


@njit(cache=True, nogil=True)
def _across(delta: np.ndarray, ci: np.ndarray, cw: np.ndarray, n_cols: int) -> np.ndarray:
    """The sample rows of ``delta`` (h, w, 3) interpolated to ``n_cols`` pixel columns with the taps ``ci``/``cw``
    of ``_taps``: (h, 3 n_cols), pixel q's channel c at 3 q + c, delta[m] + s (delta[m + 1] - delta[m]) in float32.

    The pixels of one sample cell share their two taps, so each cell's value and difference are read once.
    """
    h, w = delta.shape[0], delta.shape[1]
    across = np.empty((h, 3 * n_cols), np.float32)
    weight = np.empty(n_cols, np.float32)
    for q in range(n_cols):
        weight[q] = np.float32(cw[q])
    for k in range(h):
        row, dst = delta[k], across[k]
        prev = -1
        a0 = a1 = a2 = b0 = b1 = b2 = np.float32(0.0)
        for q in range(n_cols):
            m = ci[q]
            if m != prev:
                m1 = min(m + 1, w - 1)
                a0, a1, a2 = row[m, 0], row[m, 1], row[m, 2]
                b0, b1, b2 = row[m1, 0] - a0, row[m1, 1] - a1, row[m1, 2] - a2
                prev = m
            s = weight[q]
            dst[3 * q] = a0 + s * b0
            dst[3 * q + 1] = a1 + s * b1
            dst[3 * q + 2] = a2 + s * b2
    return across


@njit(cache=True, nogil=True)
def _reach(delta: np.ndarray, ci: np.ndarray, n_cols: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Where the colour change ``delta`` (h, w, 3) reaches the pixels: per sample row the columns [first, last]
    holding a change, and per sample column m the pixel columns [q_from[m], q_to[m]) whose taps (``ci``, lower tap
    per pixel column, monotonic) reach it. Pixels outside keep the background."""
    h, w = delta.shape[0], delta.shape[1]
    first = np.full(h, w, np.int64)
    last = np.full(h, -1, np.int64)
    for k in range(h):
        src = delta[k]
        for m in range(w):
            if src[m, 0] != 0.0 or src[m, 1] != 0.0 or src[m, 2] != 0.0:
                first[k] = min(first[k], m)
                last[k] = m
    q_from = np.full(w + 1, n_cols, np.int64)  # first pixel column whose upper tap is >= m
    q_to = np.zeros(w + 1, np.int64)  # one past the last pixel column whose lower tap is <= m
    for q in range(n_cols - 1, -1, -1):
        q_from[min(ci[q] + 1, w - 1)] = q
    for m in range(w - 1, -1, -1):
        q_from[m] = min(q_from[m], q_from[m + 1])
    for q in range(n_cols):
        q_to[ci[q]] = q + 1
    for m in range(1, w):
        q_to[m] = max(q_to[m], q_to[m - 1])
    return first, last, q_from, q_to


@njit(cache=True, nogil=True)
def _upsampling(delta: np.ndarray, r0: int, c0: int, step_u: int, step_v: int, rows: tuple[int, int],
                cols: tuple[int, int]) -> tuple:
    """What ``compose`` and ``compose_noisy`` share: the row taps (index, weight) of pixel rows [a, b), the sample
    rows interpolated to the pixel columns [e, f) (``across``), and the span of each sample row that is non-zero
    (``_reach``)."""
    a, b = rows
    e, f = cols
    ri, rw = _taps(b - a, a - r0, step_v, delta.shape[0])
    ci, cw = _taps(f - e, e - c0, step_u, delta.shape[1])
    across = _across(delta, ci, cw, f - e)
    first, last, q_from, q_to = _reach(delta, ci, f - e)
    return ri, rw, across, first, last, q_from, q_to


@njit(cache=True, nogil=True)
def compose(delta: np.ndarray, r0: int, c0: int, step_u: int, step_v: int, rows: tuple[int, int],
            cols: tuple[int, int], background_signed: np.ndarray) -> np.ndarray:
    """The signed-form frame: the background, and inside pixel rows/cols [a, b) x [e, f) the background plus the
    sample colour change ``delta`` (its pixel block starting at (r0, c0)) upsampled bilinearly, rounded half to
    even and saturated to int8 (what ``cv2.add(..., dtype=CV_8S)`` does).

    Each sample row is interpolated along x once; every pixel row is then one contiguous, vectorisable blend of
    two such rows with the background row.
    """
    out = background_signed.copy()
    a, b = rows
    e, f = cols
    h = delta.shape[0]
    # A pixel whose four taps are all zero is rint(0) + background, which the copy already holds
    ri, rw, across, first, last, q_from, q_to = _upsampling(delta, r0, c0, step_u, step_v, rows, cols)
    flat_bg = background_signed.reshape(background_signed.shape[0], -1)
    flat_out = out.reshape(out.shape[0], -1)
    lo, hi = np.float32(-128.0), np.float32(127.0)
    for p in range(b - a):
        k, t = ri[p], np.float32(rw[p])
        k1 = min(k + 1, h - 1)
        m_hi = max(last[k], last[k1])
        if m_hi < 0:
            continue
        x0, x1 = 3 * q_from[min(first[k], first[k1])], 3 * q_to[m_hi]
        if x1 <= x0:
            continue
        # slices indexed by the bare loop variable (an offset index keeps numba's negative-index check in the loop)
        top, bottom = across[k, x0:x1], across[k1, x0:x1]
        bg = flat_bg[a + p, 3 * e + x0:3 * e + x1]
        dst = flat_out[a + p, 3 * e + x0:3 * e + x1]
        for x in range(x1 - x0):
            # the background is a whole level: adding it before or after the rounding is the same sum
            v = np.rint(top[x] + t * (bottom[x] - top[x])) + np.float32(bg[x])
            dst[x] = np.int8(min(max(v, lo), hi))
    return out


@njit(cache=True, nogil=True)
def compose_noisy(delta: np.ndarray, r0: int, c0: int, step_u: int, step_v: int, rows: tuple[int, int],
                  cols: tuple[int, int], background_signed: np.ndarray, bank: np.ndarray, dy: int,
                  dx: int) -> np.ndarray:
    """``noise_add.add_noise(compose(...), bank, dy, dx)`` in one pass over the frame: each output byte is the
    composed level (saturated to int8 as ``compose`` does) plus its noise entry, saturated to 0..255.

    The two calls copy the background, write the imprint into the copy, then read the copy back to add the noise
    (three passes over 0.23 MB at 320x240); here the background row and the noise row are read once and the frame
    is written once.
    """
    height, n3 = background_signed.shape[0], background_signed.shape[1] * 3
    out = np.empty(background_signed.shape, np.uint8)
    a, b = rows
    e, f = cols
    h = delta.shape[0]
    ri, rw, across, first, last, q_from, q_to = _upsampling(delta, r0, c0, step_u, step_v, rows, cols)
    flat_bg = background_signed.reshape(height, n3)
    flat_out = out.reshape(height, n3)
    noise = bank.reshape(bank.shape[0], bank.shape[1] * 3)
    lo, hi = np.float32(-128.0), np.float32(127.0)
    for r in range(height):
        src, dst, nz = flat_bg[r], flat_out[r], noise[r + dy, 3 * dx:3 * dx + n3]
        x0 = x1 = 0  # the imprint's interleaved columns [x0, x1) in this row (none: the background)
        p = r - a
        if 0 <= p < b - a:
            k = ri[p]
            k1 = min(k + 1, h - 1)
            m_hi = max(last[k], last[k1])
            if m_hi >= 0:
                x0, x1 = 3 * e + 3 * q_from[min(first[k], first[k1])], 3 * e + 3 * q_to[m_hi]
                x1 = max(x0, x1)
        for x in range(x0):
            dst[x] = np.uint8(min(max(np.int32(src[x]) + np.int32(nz[x]), -128), 127) + 128)
        if x1 > x0:
            k, t = ri[p], np.float32(rw[p])
            k1 = min(k + 1, h - 1)
            # slices indexed by the bare loop variable (an offset index keeps numba's negative-index check)
            top, bottom = across[k, x0 - 3 * e:x1 - 3 * e], across[k1, x0 - 3 * e:x1 - 3 * e]
            bg, part, nzp = src[x0:x1], dst[x0:x1], nz[x0:x1]
            for x in range(x1 - x0):
                v = np.rint(top[x] + t * (bottom[x] - top[x])) + np.float32(bg[x])
                level = np.int32(np.int8(min(max(v, lo), hi)))
                part[x] = np.uint8(min(max(level + np.int32(nzp[x]), -128), 127) + 128)
        tail_src, tail_dst, tail_nz = src[x1:], dst[x1:], nz[x1:]
        for x in range(n3 - x1):
            tail_dst[x] = np.uint8(min(max(np.int32(tail_src[x]) + np.int32(tail_nz[x]), -128), 127) + 128)
    return out
