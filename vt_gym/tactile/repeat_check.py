"""Whether a frame's indentation repeats the last one's (then only its noise is new), in one compiled pass."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def same_values(a: np.ndarray, b: np.ndarray) -> bool:
    """``np.array_equal(a, b)`` for two float32 2-D arrays of one shape (values compared, so 0.0 == -0.0 and NaN
    differs from everything), stopping at the first difference: a frame asks whether its indentation repeats
    the last one's, and NumPy's comparison, reduction and call cost several microseconds."""
    h, w = a.shape
    for i in range(h):
        ra, rb = a[i], b[i]
        for j in range(w):
            if not ra[j] == rb[j]:
                return False
    return True
