"""The per-frame noise add of ``optics.NoiseBank``: signed-form image + a bank window -> the uint8 frame, one pass.

``cv2.add`` (saturating int8) followed by the XOR back to uint8 makes two passes over the frame and reads the
bank window through OpenCV's strided view; here each output byte is written once, in a loop LLVM vectorises.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def add_noise(signed: np.ndarray, bank: np.ndarray, dy: int, dx: int) -> np.ndarray:
    """uint8 image clip(level + noise, 0, 255) of the signed-form (level - 128) HxWx3 ``signed`` and the noise
    ``bank[dy:dy + H, dx:dx + W]`` (int8, (H + pad) x (W + pad) x 3)."""
    h, w = signed.shape[0], signed.shape[1] * 3
    out = np.empty(signed.shape, np.uint8)
    src = signed.reshape(h, w)
    dst = out.reshape(h, w)
    noise = bank.reshape(bank.shape[0], bank.shape[1] * 3)
    for r in range(h):
        a = src[r]
        n = noise[r + dy, 3 * dx:3 * dx + w]
        o = dst[r]
        for x in range(w):
            v = min(max(np.int32(a[x]) + np.int32(n[x]), -128), 127)
            o[x] = np.uint8(v + 128)
    return out
