"""The compiled per-frame passes of the DIGIT's height fields give what the NumPy/OpenCV/Python steps they replace
give, to the bit, on random blocks and motions (the frames of the rigid tasks are also pinned by
test_explore_frames.py)."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from vt_gym.tactile.config import DigitConfig, ImageGrid
from vt_gym.tactile.depth.field_kernels import (
    below_span,
    field_window,
    plane_indentation,
    plane_indentation_box,
    positive_box,
)
from vt_gym.tactile.depth.height_field import HeightField
from vt_gym.tactile.depth.sampling import GelSamples

PAD = 3  # HeightField's zero ring at the default 5x supersampling


def _block(rng: np.random.Generator) -> tuple:
    h, w = int(rng.integers(10, 120)), int(rng.integers(10, 160))
    ridged = np.where(rng.random((h, w)) < 0.5, -4e-4, 2e-4) + rng.normal(0, 1e-5)
    heights = (ridged if rng.random() < 0.5 else rng.normal(-2e-4, 5e-4, (h, w))).astype(np.float32)
    x_m = (np.arange(w) * 7.5e-5 - 0.012).astype(np.float32)
    y_m = (np.arange(h) * 7.5e-5 - 0.009).astype(np.float32)
    ra, rb = sorted(int(q) for q in rng.integers(0, h, 2))
    ca, cb = sorted(int(q) for q in rng.integers(0, w, 2))
    plane = tuple(float(q) for q in rng.normal(0, (1e-4, 1e-4, 5e-4, 0.03, 0.03)))
    top = 3e-3 if rng.random() < 0.5 else math.inf
    return heights, x_m, y_m, (ra, rb + 1), (ca, cb + 1), plane, top


def _opencv_ring(heights, x_m, y_m, rows, cols, plane, top) -> np.ndarray:
    (ra, rb), (ca, cb) = rows, cols
    work = np.full((heights.shape[0] + 2 * PAD, heights.shape[1] + 2 * PAD), np.nan, np.float32)
    plane_indentation(heights, x_m, y_m, rows, cols, plane, top, work, PAD)
    ring = work[ra:rb + 2 * PAD, ca:cb + 2 * PAD]
    cv2.blur(ring, (5, 5), dst=ring, borderType=cv2.BORDER_CONSTANT)
    return ring


def test_the_fused_indentation_and_box_filter_equal_opencv_to_the_bit():
    rng = np.random.default_rng(0)
    for _ in range(60):
        args = _block(rng)
        fused = plane_indentation_box(*args, PAD)
        assert fused.shape == _opencv_ring(*args).shape
        assert np.array_equal(fused.view(np.uint32), _opencv_ring(*args).view(np.uint32))


@pytest.mark.parametrize("height", [-1e-12, np.nan, -0.5])
def test_the_fused_pass_declines_values_its_sums_would_round(height):
    heights, x_m, y_m, rows, cols, _, _ = _block(np.random.default_rng(1))
    heights[rows[0], cols[0]] = height  # the plane is z = 0 below: the indentation there is -height
    assert plane_indentation_box(heights, x_m, y_m, rows, cols, (0.0,) * 5, math.inf, PAD).size == 0


def test_the_first_last_and_bounding_box_scans_equal_numpy_and_opencv():
    rng = np.random.default_rng(2)
    for _ in range(300):
        values = rng.normal(size=int(rng.integers(1, 200))).astype(np.float32)
        limit = float(values[rng.integers(values.size)]) + float(rng.choice([0.0, 1e-12, -1e-12]))
        for typed in (np.float32(limit), np.float64(limit)):  # NumPy compares a Python float in float32
            below = np.flatnonzero(values < (limit if typed.dtype == np.float32 else typed))
            expected = (0, 0) if below.size == 0 else (int(below[0]), int(below[-1]) + 1)
            assert below_span(values, typed) == expected
        samples = np.where(rng.random((int(rng.integers(1, 40)), int(rng.integers(1, 60)))) < 0.05,
                           rng.normal(size=1), 0.0).astype(np.float32)
        assert positive_box(samples) == tuple(cv2.boundingRect((samples > 0.0).view(np.uint8)))


def test_the_compiled_window_bookkeeping_equals_the_python_one():
    cfg = DigitConfig()
    samples = GelSamples.of(ImageGrid.build(320, 240, cfg), cfg)
    fine = samples.fine
    rng = np.random.default_rng(3)
    heights = np.clip(rng.normal(8e-4, 4e-4, (200, 330)), samples.z_from_m, 1.5e-3).astype(np.float32)
    field = HeightField(heights, -10, -12, fine, np.zeros(3), np.eye(3), samples.half_extent_m,
                        cfg.gel_thickness_m, floor_m=samples.z_from_m)
    seen = set()
    for _ in range(400):
        angle = rng.normal(0, 0.02, 3)
        c, s = np.cos(angle), np.sin(angle)
        d = (np.array([[c[2], -s[2], 0], [s[2], c[2], 0], [0, 0, 1]])
             @ np.array([[1, 0, 0], [0, c[0], -s[0]], [0, s[0], c[0]]])
             @ np.array([[c[1], 0, s[1]], [0, 1, 0], [-s[1], 0, c[1]]]))
        e = rng.normal(0, (2e-3, 2e-3, 1e-3)) * (1 if rng.random() < 0.8 else 20)
        status, ints, floats = field_window(d, e, field._grid_params, field._field_params, field._row_min,
                                            field._col_min, (field._rows_all_below, field._cols_all_below))
        window = field._window(d, e)
        seen.add(status)
        if window is None:
            assert status == 0
        else:
            assert status == 1 and ints.tolist() == list(window[1]) and floats.tolist() == list(window[2])
    assert seen == {0, 1}
