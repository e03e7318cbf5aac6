"""``vt-gym warmup`` reaches the compiled kernels of the DIGIT frame, the detector features and the FEM contact."""

from __future__ import annotations

import pytest

from vt_gym.bench.warmup import warm_up
from vt_gym.detection import change_detector
from vt_gym.tactile import shading
from vt_gym.tactile.depth import splats


@pytest.mark.episode  # a few seconds: four short episodes
def test_warm_up_compiles_the_frame_detector_and_soft_contact_kernels():
    assert warm_up(steps=40) > 0.0
    for kernel in (shading.shade_samples, shading.compose_noisy, splats.splat_paraboloids):
        assert kernel.signatures, kernel
    assert any(getattr(f, "signatures", None) for f in vars(change_detector).values())
