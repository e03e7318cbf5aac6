"""Rounded Gaussian noise levels (int8) drawn in one compiled pass, for the noise banks of ``optics.NoiseBank``.

NumPy's float normals, scaled, rounded, clipped and cast make five passes per bank, and a sensor draws three banks
when it is built (the env builds two sensors per reset). Here one 64-bit seed drawn from the sensor's generator
drives a SplitMix64 stream, and each 32-bit half of an output u picks its level by exact inverse transform:
level v where u / 2^32 lies in [Phi((v - 0.5) / std), Phi((v + 0.5) / std)), clipped to +-127 as before, i.e. the
rounded N(0, std^2) to a probability of 2^-32. A 4096-entry table gives the level at the start of u's bin, the
integer level edges finish the search (a bin spans at most a few levels).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

_LEVEL_LIMIT = 127
_BIN_BITS = 12
_TABLES: dict[float, tuple[np.ndarray, np.ndarray]] = {}


def level_tables(std: float) -> tuple[np.ndarray, np.ndarray]:
    """(level at the start of each 2^20-wide bin of u (int16), the 254 integer edges of u between levels (uint64))."""
    tables = _TABLES.get(std)
    if tables is None:
        edges = [0.5 * math.erfc(-(v + 0.5) / (std * math.sqrt(2.0))) for v in range(-_LEVEL_LIMIT, _LEVEL_LIMIT)]
        thresholds = np.array([min(math.floor(e * 2.0**32), 2**32) for e in edges], dtype=np.uint64)
        starts = np.arange(2**_BIN_BITS, dtype=np.uint64) << np.uint64(32 - _BIN_BITS)
        first = (np.searchsorted(thresholds, starts, side="right") - _LEVEL_LIMIT).astype(np.int16)
        tables = (first, thresholds)
        _TABLES[std] = tables
    return tables


@njit(cache=True, nogil=True)
def _level(u: np.uint64, first: np.ndarray, thresholds: np.ndarray) -> np.int8:
    v = np.int64(first[u >> np.uint64(32 - _BIN_BITS)])
    while v < _LEVEL_LIMIT and u >= thresholds[v + _LEVEL_LIMIT]:
        v += 1
    return np.int8(v)


@njit(cache=True, nogil=True)
def fill_levels(out: np.ndarray, seed: np.uint64, first: np.ndarray, thresholds: np.ndarray) -> None:
    """Fill the flat int8 array ``out`` with levels from the SplitMix64 stream of ``seed`` (see the module doc)."""
    s = np.uint64(seed)
    n = out.size
    low32 = np.uint64(0xFFFFFFFF)
    for i in range(0, n, 2):
        s += np.uint64(0x9E3779B97F4A7C15)
        z = s
        z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        z = z ^ (z >> np.uint64(31))
        out[i] = _level(z & low32, first, thresholds)
        if i + 1 < n:
            out[i + 1] = _level(z >> np.uint64(32), first, thresholds)

