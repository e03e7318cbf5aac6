"""The paper's touch/slip detection equations (Sec. III-A) on hand-made images."""

from __future__ import annotations

import numpy as np
import pytest

from vt_gym.detection import ChangeDetector, noise_threshold, reference_image

H, W = 10, 20  # 200 pixels: ratios below are exact fractions of 200


def const(value: float, h: int = H, w: int = W) -> np.ndarray:
    return np.full((h, w, 3), value, dtype=np.float32)


def with_patch(base: np.ndarray, rows: slice, cols: slice, value: float) -> np.ndarray:
    img = base.copy()
    img[rows, cols, :] = value
    return img


PATCH = (slice(2, 6), slice(3, 8))  # 4 x 5 = 20 pixels = 0.1 of the image


# -- reference image (Eq. ref) ---------------------------------------------------------------
def test_reference_is_mean_of_frames() -> None:
    ref = reference_image([const(0.2), const(0.4), const(0.9)])
    assert ref.dtype == np.float32 and ref.shape == (H, W, 3)
    np.testing.assert_allclose(ref, 0.5, atol=1e-7)


def test_reference_of_uint8_is_normalised() -> None:
    frames = np.stack(
        [np.zeros((H, W, 3), np.uint8), np.full((H, W, 3), 255, np.uint8)]
    )
    np.testing.assert_allclose(reference_image(frames), 0.5, atol=1e-7)


def test_reference_is_per_pixel_and_channel() -> None:
    a = const(0.0)
    a[0, 0] = (0.3, 0.6, 0.9)
    ref = reference_image([a, const(0.0)])
    np.testing.assert_allclose(ref[0, 0], (0.15, 0.3, 0.45), atol=1e-7)
    assert float(ref[1:, 1:].max()) == 0.0


# -- noise threshold ---------------------------------------------------------------------------
def test_noise_threshold_is_mean_of_per_frame_max_of_channel_mean() -> None:
    ref = const(0.0)
    f1 = ref.copy()
    f1[1, 1] = (0.3, 0.3, 0.3)  # channel mean 0.3 (the max of this frame)
    f1[2, 2] = (0.3, 0.0, 0.0)  # channel mean 0.1
    f2 = ref.copy()
    f2[5, 5] = (0.0, 0.0, 0.3)  # channel mean 0.1 (the max of this frame)
    assert noise_threshold([f1, f2], ref) == pytest.approx((0.3 + 0.1) / 2, abs=1e-6)


def test_noise_threshold_uses_absolute_difference() -> None:
    ref = const(0.5)
    below = ref.copy()
    below[0, 0] = 0.2  # |0.2 - 0.5| = 0.3 on every channel
    assert noise_threshold([below], ref) == pytest.approx(0.3, abs=1e-6)


def test_noise_threshold_of_gaussian_noise_is_a_few_sigma() -> None:
    rng = np.random.default_rng(0)

    def noisy() -> np.ndarray:
        img = 120.0 + rng.normal(0.0, 7.0, (48, 64, 3))
        return np.clip(np.rint(img), 0, 255).astype(np.uint8)

    ref = reference_image([noisy() for _ in range(10)])
    tau_n = noise_threshold([noisy() for _ in range(20)], ref)
    # Channel-mean noise has std sqrt(7^2 * 1.1 / 3) ~ 4.2 grey levels; the max over
    # 3072 pixels is about 3 to 4.5 of those.
    assert 3.0 * 4.2 / 255 < tau_n < 4.5 * 4.2 / 255


# -- change detector ---------------------------------------------------------------------------
def test_ratio_starts_at_zero_and_clean_frames_never_fire() -> None:
    det = ChangeDetector(const(0.0), tau_n=0.5, tau_d=0.01)
    assert det.ratio == 0.0
    assert not any(det.update(const(0.0)) for _ in range(5))
    assert det.ratio == 0.0


def test_patch_for_one_frame_is_not_a_change() -> None:
    det = ChangeDetector(const(0.0), tau_n=0.5, tau_d=0.01)
    flicker = with_patch(const(0.0), *PATCH, 1.0)
    assert det.update(flicker) is False  # previous binary image starts all zeros
    assert det.ratio == 0.0
    assert det.update(const(0.0)) is False  # gone again: no pixel is 1 in both frames
    assert det.ratio == 0.0


def test_patch_in_two_consecutive_frames_is_a_change_with_exact_ratio() -> None:
    det = ChangeDetector(const(0.0), tau_n=0.5, tau_d=0.01)
    frame = with_patch(const(0.0), *PATCH, 1.0)
    assert det.update(frame) is False
    assert det.update(frame) is True
    assert det.ratio == 20 / 200


def test_change_image_is_the_overlap_of_consecutive_binary_images() -> None:
    det = ChangeDetector(const(0.0), tau_n=0.5, tau_d=0.0)
    det.update(with_patch(const(0.0), slice(0, 4), slice(0, 10), 1.0))  # 40 pixels
    det.update(with_patch(const(0.0), slice(2, 6), slice(0, 10), 1.0))  # overlap 20
    assert det.ratio == 20 / 200


def test_tau_d_boundary_is_inclusive() -> None:
    frame = with_patch(const(0.0), *PATCH, 1.0)
    for tau_d, expected in ((0.1, True), (0.1 + 1e-9, False), (0.0999, True)):
        det = ChangeDetector(const(0.0), tau_n=0.5, tau_d=tau_d)
        det.update(frame)
        assert det.update(frame) is expected, tau_d


def test_tau_n_boundary_is_inclusive() -> None:
    ref = const(0.0)
    at = with_patch(ref, *PATCH, 0.5)  # Dbar = 0.5 exactly on the patch
    det = ChangeDetector(ref, tau_n=0.5, tau_d=0.1)
    det.update(at)
    assert det.update(at) is True
    det = ChangeDetector(ref, tau_n=0.5 + 1e-6, tau_d=0.01)
    det.update(at)
    assert det.update(at) is False and det.ratio == 0.0


def test_noise_threshold_compares_channel_mean_not_single_channel() -> None:
    ref = const(0.0)
    one_channel = ref.copy()
    one_channel[PATCH[0], PATCH[1], 0] = 0.9  # channel mean 0.3 < tau_n
    det = ChangeDetector(ref, tau_n=0.4, tau_d=0.01)
    det.update(one_channel)
    assert det.update(one_channel) is False


def test_tau_d_above_one_can_never_fire() -> None:
    """tau_d = 0.01 * 2**7 = 1.28 after 7 doublings: even a total change cannot reach it."""
    det = ChangeDetector(const(0.0), tau_n=0.1, tau_d=0.01 * 2**7)
    det.update(const(1.0))
    assert det.update(const(1.0)) is False
    assert det.ratio == 1.0
    det.tau_d = 1.0
    assert det.update(const(1.0)) is True


def test_uint8_and_float_inputs_agree() -> None:
    rng = np.random.default_rng(1)
    frames = [rng.integers(90, 160, (H, W, 3), dtype=np.uint8) for _ in range(12)]
    ref_u8 = reference_image(frames[:4])
    ref_f = reference_image([f / np.float32(255) for f in frames[:4]])
    np.testing.assert_array_equal(ref_u8, ref_f)
    tau_u8 = noise_threshold(frames[4:8], ref_u8)
    assert tau_u8 == noise_threshold([f / 255.0 for f in frames[4:8]], ref_f)
    dets = [ChangeDetector(ref_u8, tau_u8 * 0.5, 0.05) for _ in range(3)]
    for f in frames[8:]:
        results = [
            dets[0].update(f),
            dets[1].update(f / np.float32(255)),
            dets[2].update(f.astype(np.float64) / 255.0),
        ]
        assert len(set(results)) == 1
        assert dets[0].ratio == dets[1].ratio == dets[2].ratio
    assert dets[0].ratio > 0.0  # the comparison was not vacuous


def test_reset_clears_previous_binary_image_and_sets_reference() -> None:
    det = ChangeDetector(const(0.0), tau_n=0.5, tau_d=0.05)
    frame = with_patch(const(0.0), *PATCH, 1.0)
    det.update(frame)
    det.reset()
    assert det.ratio == 0.0
    assert det.update(frame) is False  # previous binary image was cleared
    assert det.update(frame) is True
    det.reset(reference=frame)  # the patch is now part of the reference
    assert det.update(frame) is False and det.update(frame) is False
    np.testing.assert_array_equal(det.reference, frame)


def test_reset_accepts_reference_of_new_shape() -> None:
    det = ChangeDetector(const(0.0), tau_n=0.5, tau_d=0.05)
    det.reset(const(0.0, 4, 4))
    det.update(const(1.0, 4, 4))
    assert det.update(const(1.0, 4, 4)) is True


def test_tau_d_is_settable_and_validated() -> None:
    det = ChangeDetector(const(0.0), tau_n=0.5, tau_d=0.01)
    det.tau_d = 0.02
    assert det.tau_d == 0.02
    det.tau_d = 5.0  # allowed: the controller doubles it beyond 1 (never fires then)
    for bad in (-0.1, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="tau_d"):
            det.tau_d = bad
    with pytest.raises(ValueError, match="tau_d"):
        ChangeDetector(const(0.0), tau_n=0.5, tau_d=-1.0)


# -- bad input ---------------------------------------------------------------------------------
def test_bad_inputs_raise_value_error_naming_the_parameter() -> None:
    det = ChangeDetector(const(0.0), tau_n=0.5, tau_d=0.01)
    with pytest.raises(ValueError, match="frame has shape"):
        det.update(const(0.0, H + 1, W))
    with pytest.raises(ValueError, match="frame has shape"):
        det.update(np.zeros((H, W), np.float32))
    nan_frame = const(0.0)
    nan_frame[0, 0, 0] = np.nan
    with pytest.raises(ValueError, match="frame contains NaN"):
        det.update(nan_frame)
    with pytest.raises(ValueError, match=r"frame float values must lie in \[0, 1\]"):
        det.update(const(2.0))
    with pytest.raises(ValueError, match="frame must be uint8 or float"):
        det.update(np.zeros((H, W, 3), np.int32))
    with pytest.raises(ValueError, match="reference contains NaN"):
        ChangeDetector(nan_frame, tau_n=0.5, tau_d=0.01)
    with pytest.raises(ValueError, match=r"reference must have shape \(H, W, 3\)"):
        ChangeDetector(np.zeros((H, W, 4), np.float32), tau_n=0.5, tau_d=0.01)
    for tau_n in (-0.1, 1.5, float("nan")):
        with pytest.raises(ValueError, match="tau_n"):
            ChangeDetector(const(0.0), tau_n=tau_n, tau_d=0.01)


def test_bad_frame_leaves_detector_state_untouched() -> None:
    det = ChangeDetector(const(0.0), tau_n=0.5, tau_d=0.05)
    frame = with_patch(const(0.0), *PATCH, 1.0)
    det.update(frame)
    with pytest.raises(ValueError):
        det.update(const(2.0))
    assert det.update(frame) is True  # the good frame before the bad one still counts


def test_reference_and_noise_inputs_are_validated() -> None:
    with pytest.raises(ValueError, match="at least one frame"):
        reference_image([])
    with pytest.raises(ValueError, match="single image"):
        reference_image(const(0.0))
    with pytest.raises(ValueError, match=r"frames\[1\] has shape"):
        reference_image([const(0.0), const(0.0, 5, 5)])
    with pytest.raises(ValueError, match=r"frames\[0\] contains NaN"):
        reference_image([np.full((H, W, 3), np.nan)])
    with pytest.raises(ValueError, match="reference has shape"):
        noise_threshold([const(0.0)], const(0.0, 5, 5))
    with pytest.raises(ValueError, match=r"reference must have shape"):
        noise_threshold([const(0.0)], np.zeros((H, W)))


def _numpy_update(frame: np.ndarray, reference: np.ndarray, tau_n: float, previous: np.ndarray) -> np.ndarray:
    """The equations as NumPy float32 array expressions (the detector's arithmetic before it was compiled)."""
    unit = np.divide(frame, np.float32(255.0), dtype=np.float32) if frame.dtype == np.uint8 else frame
    d = np.abs(unit - reference)
    dbar = (d[..., 0] + d[..., 1] + d[..., 2]) / np.float32(3.0)
    return dbar >= np.float32(tau_n)


@pytest.mark.parametrize("tau_n", [0.0, 0.004, 0.0123, 0.02, 0.05, 1.0 / 3.0, 1.0])
def test_compiled_update_equals_the_numpy_equations_bit_for_bit(tau_n: float) -> None:
    rng = np.random.default_rng(7)
    base = rng.integers(40, 220, (48, 64, 3))
    refs = [np.clip(base + rng.integers(-4, 5, base.shape), 0, 255).astype(np.uint8) for _ in range(7)]
    ref = reference_image(refs)
    det = ChangeDetector(ref, tau_n, 0.0)
    previous = np.zeros((48, 64), bool)
    for k in range(12):
        frame = np.clip(base + rng.integers(-12, 13, base.shape), 0, 255).astype(np.uint8)
        if k % 3 == 1:
            frame[10:30, 20:50] = rng.integers(0, 256, (20, 30, 3))
        if k % 4 == 2:  # a float frame and a non-contiguous view take the same path
            frame = np.asfortranarray(frame.astype(np.float32) / np.float32(255.0))
        current = _numpy_update(frame, ref, tau_n, previous)
        det.update(frame)
        assert det.ratio == np.count_nonzero(current & previous) / current.size
        previous = current


def test_tau_n_threshold_holds_at_the_float32_boundary() -> None:
    """A channel mean exactly at tau_n (in float32) counts, the next float32 below does not."""
    tau_n = float(np.float32(0.02))
    ref = np.zeros((4, 4, 3), np.float32)
    at = np.full((4, 4, 3), np.float32(tau_n), np.float32)
    below = np.full((4, 4, 3), np.nextafter(np.float32(tau_n), np.float32(0.0)), np.float32)
    det = ChangeDetector(ref, tau_n, 1.0)
    det.update(at)
    assert det.update(at) and det.ratio == 1.0
    det.reset()
    det.update(below)
    det.update(below)
    assert det.ratio == 0.0
