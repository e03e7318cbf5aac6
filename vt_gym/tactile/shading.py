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
                  bright_rate: float) -> np.ndarray:
    """Colour change (h, w, 3) of the smoothed samples ``depth`` at ``[i0:, j0:]`` (see ``DigitOptics.render``).

    Gradient: 3x3 Sobel (border replicated) times ``sobel_x``/``sobel_y``; per LED l the Lambert term's change
    gain (max(n.l, 0) - n0.l) with n.l = (-h_x l_x - h_y l_y - l_z) / N; plus the brightness
    expm1(depth x ``bright_rate``) x bright_gain in every channel.
    """
    h, w = depth.shape
    n_lights = lz.shape[0]
    out = np.empty((h, w, 3), np.float32)
    for i in range(h):
        im, ip = max(i - 1, 0), min(i + 1, h - 1)
        for j in range(w):
            jm, jp = max(j - 1, 0), min(j + 1, w - 1)
            gx = ((depth[im, jp] - depth[im, jm]) + 2.0 * (depth[i, jp] - depth[i, jm])
                  + (depth[ip, jp] - depth[ip, jm])) * sobel_x
            gy = ((depth[ip, jm] - depth[im, jm]) + 2.0 * (depth[ip, j] - depth[im, j])
                  + (depth[ip, jp] - depth[im, jp])) * sobel_y
            inv_n = 1.0 / math.sqrt(1.0 + gx * gx + gy * gy)
            si, sj = i0 + i, j0 + j
            bright = math.expm1(depth[i, j] * bright_rate) * bright_gain[si, sj]
            r = bright * colors[n_lights, 0]
            g = bright * colors[n_lights, 1]
            b = bright * colors[n_lights, 2]
            for li in range(n_lights):
                l_z = lz[li, si, sj]
                ndotl = (neg_lx[li, si, sj] * gx + neg_ly[li, si, sj] * gy - l_z) * inv_n
                term = (max(ndotl, 0.0) + l_z) * gain[li, si, sj]
                r += term * colors[li, 0]
                g += term * colors[li, 1]
                b += term * colors[li, 2]
            out[i, j, 0] = r
            out[i, j, 1] = g
            out[i, j, 2] = b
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
    h, w = delta.shape[0], delta.shape[1]
    ri, rw = _taps(b - a, a - r0, step_v, h)
    ci, cw = _taps(f - e, e - c0, step_u, w)
    n = (f - e) * 3
    across = np.empty((h, n), np.float32)  # sample rows interpolated to the pixel columns
    for k in range(h):
        for q in range(f - e):
            m, s = ci[q], np.float32(cw[q])
            m1 = min(m + 1, w - 1)
            for c in range(3):
                across[k, 3 * q + c] = delta[k, m, c] + s * (delta[k, m1, c] - delta[k, m, c])
    flat_bg = background_signed.reshape(background_signed.shape[0], -1)
    flat_out = out.reshape(out.shape[0], -1)
    lo, hi = np.float32(-128.0), np.float32(127.0)
    for p in range(b - a):
        k, t = ri[p], np.float32(rw[p])
        top, bottom = across[k], across[min(k + 1, h - 1)]
        bg = flat_bg[a + p, 3 * e:3 * f]
        dst = flat_out[a + p, 3 * e:3 * f]
        for x in range(n):
            # the background is a whole level: adding it before or after the rounding is the same sum
            v = np.rint(top[x] + t * (bottom[x] - top[x])) + np.float32(bg[x])
            dst[x] = np.int8(min(max(v, lo), hi))
    return out
