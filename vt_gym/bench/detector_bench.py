"""``vt-gym bench detector``: the paper's change detector (:class:`ChangeDetector`) per 320x240 frame.

Its cost does not depend on the picture (one branch-free pass per frame), so the frames are a DIGIT-like
background with sensor noise and a moving contact patch. ``first_call_s`` is the first update of the process: the
compiled pass loaded from numba's on-disk cache (or compiled, once per machine, if the cache is empty).
"""

from __future__ import annotations

import platform
import time
from dataclasses import dataclass

import numpy as np

from vt_gym.detection import ChangeDetector, noise_threshold, reference_image


@dataclass
class DetectorBenchRow:
    width: int
    height: int
    frames: int
    ms_per_frame: float  # median over repeated blocks of frames
    ms_per_frame_min: float
    first_call_s: float


def bench_detector(width: int = 320, height: int = 240, frames: int = 2000, seed: int = 0) -> DetectorBenchRow:
    rng = np.random.default_rng(seed)
    background = rng.integers(60, 200, (height, width, 3))

    def noisy() -> np.ndarray:
        return np.clip(background + rng.normal(0.0, 2.0, background.shape), 0, 255).astype(np.uint8)

    calibration = [noisy() for _ in range(10)]
    reference = reference_image(calibration)
    detector = ChangeDetector(reference, noise_threshold(calibration, reference), 0.01)
    stream = [noisy() for _ in range(16)]
    for k, frame in enumerate(stream):  # a contact patch that moves from frame to frame
        frame[40 + k: 140 + k, 60 + 2 * k: 200 + 2 * k] //= 2
    t0 = time.perf_counter()
    detector.update(stream[0])
    first_call_s = time.perf_counter() - t0
    block, blocks = len(stream), max(1, frames // len(stream))
    per_frame = []
    for _ in range(blocks):
        t = time.perf_counter()
        for frame in stream:
            detector.update(frame)
        per_frame.append((time.perf_counter() - t) / block)
    return DetectorBenchRow(width, height, block * blocks, 1e3 * float(np.median(per_frame)),
                            1e3 * float(np.min(per_frame)), first_call_s)


def format_detector_bench(row: DetectorBenchRow) -> str:
    return "\n".join([
        f"machine: {platform.processor() or platform.machine()}, Python {platform.python_version()}",
        "| frame | frames | ms/frame (median) | ms/frame (best block) | first call (s) |",
        "|---|---|---|---|---|",
        f"| {row.width}x{row.height} | {row.frames} | {row.ms_per_frame:.3f} | {row.ms_per_frame_min:.3f} | "
        f"{row.first_call_s:.3f} |",
    ])
