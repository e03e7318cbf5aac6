"""Compiled solve of the elastic-layer offset (``law_imprint.overlap_force_offset``), in the same float64 steps.

NumPy took a dozen calls per frame for it (the mask, the sort, the reversal, the partial sums, the reach, the
binary search), about a tenth of a millisecond on a gripped plug's ~3000 samples; here it is NumPy's sort and one
compiled pass. The steps are NumPy's: the positive overlaps in decreasing order, their partial sums accumulated in
that order (as ``np.cumsum``), the reach ``S_m - m h_(m+1)`` and the left binary search of ``np.searchsorted``, so
the offset is the same float.
"""

from __future__ import annotations

import numpy as np
from numba import njit

# force_offset's verdicts
NO_OVERLAP = 0  # nothing overlaps the gel, or no force: no imprint
SOLVED = 1  # the offset below carries the force
UNDECIDED = 2  # the overlap carries about the force or less at offset 0: left to the NumPy path (it scales)

# NumPy decides "the overlap carries less than the force" on its pairwise sum, this kernel sums in order; the two
# differ by at most n eps relative (about 3e-13 for 3000 samples), so a total this far above the need is above it
# for both, and anything closer is decided by NumPy itself.
_MARGIN = 1.0 + 1e-6


@njit(cache=True, nogil=True)
def force_offset(ascending_m: np.ndarray, target_m: float) -> tuple[int, float]:
    """(verdict, offset c) for the overlap sorted in increasing order (``np.sort(overlap, axis=None)``, float32:
    NumPy's vectorised sort is several times faster than a compiled one) and ``target_m`` = F / (k A), the sum of
    the indentations d = max(0, h - c) the force needs; c is meaningful only when the verdict is SOLVED."""
    size = ascending_m.shape[0]
    if size == 0 or not target_m > 0.0 or not ascending_m[size - 1] > 0.0:
        return NO_OVERLAP, 0.0
    if ascending_m[size - 1] != ascending_m[size - 1]:  # NaN (sorted last): NumPy's path drops it
        return UNDECIDED, 0.0
    n = 0  # the positive overlaps are the last n
    while n < size and ascending_m[size - 1 - n] > 0.0:
        n += 1
    partial = np.empty(n, np.float64)  # partial sums in decreasing order of the overlaps
    total = 0.0
    for k in range(n):
        total += np.float64(ascending_m[size - 1 - k])
        partial[k] = total
    if not total > target_m * _MARGIN:
        return UNDECIDED, 0.0
    # left binary search of target in reach[k] = partial[k] - (k + 1) h_(k+2), as np.searchsorted does it
    lo, hi = 0, n
    while lo < hi:
        mid = lo + ((hi - lo) >> 1)
        below = np.float64(ascending_m[size - 2 - mid]) if mid < n - 1 else 0.0
        if partial[mid] - np.float64(mid + 1) * below < target_m:
            lo = mid + 1
        else:
            hi = mid
    offset = (partial[lo] - target_m) / (lo + 1)
    return SOLVED, offset if offset > 0.0 else 0.0
