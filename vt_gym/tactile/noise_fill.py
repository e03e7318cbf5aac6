"""Rounded Gaussian noise levels (int8) drawn in one compiled pass, for the noise banks of ``optics.NoiseBank``.

NumPy's float normals, scaled, rounded, clipped and cast make five passes per bank, and a sensor draws three banks
on its first frames (the env builds two sensors per reset). Here one 64-bit seed drawn from the sensor's generator
drives a SplitMix64 stream, and each 32-bit half of an output u picks its level by exact inverse transform:
level v where u / 2^32 lies in [Phi((v - 0.5) / std), Phi((v + 0.5) / std)), clipped to +-127, i.e. the rounded
N(0, std^2) to a probability of 2^-32. A 2^14-entry int8 table (it stays in the L1 cache) gives the level of u's
bin directly when the whole bin lies in one level (all but a few dozen bins, so the branch is predictable);
otherwise the integer level edges finish the search from the bin's first level.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

_LEVEL_LIMIT = 127
_BIN_BITS = 14
_MIXED = -_LEVEL_LIMIT - 1  # table entry of a bin that straddles a level edge
_TABLES: dict[float, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}


def level_tables(std: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per 2^(32 - _BIN_BITS)-wide bin of u: its level, or _MIXED if it straddles a level edge (int8), and its
    first level (int16); the 254 integer edges of u between levels (uint64)."""
    tables = _TABLES.get(std)
    if tables is None:
        edges = [0.5 * math.erfc(-(v + 0.5) / (std * math.sqrt(2.0))) for v in range(-_LEVEL_LIMIT, _LEVEL_LIMIT)]
        thresholds = np.array([min(math.floor(e * 2.0**32), 2**32) for e in edges], dtype=np.uint64)
        starts = np.arange(2**_BIN_BITS, dtype=np.uint64) << np.uint64(32 - _BIN_BITS)
        ends = starts + np.uint64(2 ** (32 - _BIN_BITS) - 1)
        first = np.searchsorted(thresholds, starts, side="right") - _LEVEL_LIMIT
        last = np.searchsorted(thresholds, ends, side="right") - _LEVEL_LIMIT
        # Straddling bins store their first level below the sentinel range: first - 512 (in [-639, -385]).
        table = np.where(first == last, first, _MIXED).astype(np.int8)
        tables = (table, first.astype(np.int16), thresholds)
        _TABLES[std] = tables
    return tables


@njit(cache=True, nogil=True, inline="always")
def _level(u: np.uint64, table: np.ndarray, first: np.ndarray, thresholds: np.ndarray) -> np.int8:
    k = u >> np.uint64(32 - _BIN_BITS)
    v = np.int64(table[k])
    if v != _MIXED:
        return np.int8(v)
    v = np.int64(first[k])
    while v < _LEVEL_LIMIT and u >= thresholds[v + _LEVEL_LIMIT]:
        v += 1
    return np.int8(v)


@njit(cache=True, nogil=True)
def fill_levels(out: np.ndarray, seed: np.uint64, table: np.ndarray, first: np.ndarray, thresholds: np.ndarray) -> None:
    """Fill the flat int8 array ``out`` with levels from the SplitMix64 stream of ``seed`` (see the module doc)."""
    s = np.uint64(seed)
    n = out.size
    low32 = np.uint64(0xFFFFFFFF)
    for i in range(0, n - 1, 2):
        s += np.uint64(0x9E3779B97F4A7C15)
        z = s
        z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        z = z ^ (z >> np.uint64(31))
        out[i] = _level(z & low32, table, first, thresholds)
        out[i + 1] = _level(z >> np.uint64(32), table, first, thresholds)
    if n % 2:
        s += np.uint64(0x9E3779B97F4A7C15)
        z = s
        z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        z = z ^ (z >> np.uint64(31))
        out[n - 1] = _level(z & low32, table, first, thresholds)
