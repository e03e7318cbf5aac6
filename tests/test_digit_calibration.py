"""``vt-gym calibrate-digit``: the fit recovers known optics from frames our renderer made of known ball presses, the
profile it writes loads by name, and it never overwrites one without --force."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from vt_gym.cli import main
from vt_gym.tactile import press_fields as pf
from vt_gym.tactile.config import DigitConfig, ImageGrid
from vt_gym.tactile.optics import DigitOptics, NoiseBank
from vt_gym.tactile.profiles import PROFILES_ENV, load_profile

RADIUS_M = 0.004
PRESSES = [((0.0, 0.0), 0.0006), ((0.003, -0.002), 0.001), ((-0.004, 0.003), 0.0014)]


def _sensor_frames(tmp_path, truth: DigitConfig, n_backgrounds: int = 2) -> tuple[list[str], list[str]]:
    """No-contact and ball-press frames (with noise) of a sensor with the optics ``truth``, written as PNGs."""
    grid = ImageGrid.build(320, 240, truth)
    optics = DigitOptics(grid, truth)
    noise = NoiseBank(320, 240, truth, np.random.default_rng(1))
    x, y = np.meshgrid(grid.xs_m, grid.ys_m)
    paths: tuple[list[str], list[str]] = ([], [])
    fields = [np.zeros_like(x, np.float32)] * n_backgrounds + [pf.ball(x, y, RADIUS_M, d, c) for c, d in PRESSES]
    for k, field in enumerate(fields):
        path = tmp_path / f"frame{k}.png"
        cv2.imwrite(str(path), noise.apply(optics.render(optics.smooth(field), 0, 0))[..., ::-1])
        paths[k >= n_backgrounds].append(str(path))
    return paths


def test_fit_recovers_the_gain_layout_and_noise_of_a_known_sensor(tmp_path, monkeypatch):
    truth = DigitConfig.create(shading="slopes", background="digit_capture", shading_gain=90.0,
                               light_angles_deg=(70.0, 190.0, 310.0), noise_std=5.0)
    backgrounds, presses = _sensor_frames(tmp_path, truth)
    monkeypatch.setenv(PROFILES_ENV, str(tmp_path / "profiles"))
    args = ["calibrate-digit", *sum((["--background", p] for p in backgrounds), []),
            *sum((["--press", p] for p in presses), []), "--ball-radius-m", str(RADIUS_M), "--name", "mine"]
    assert main(args) == 0
    values = load_profile("mine")
    assert values["shading"] == "slopes"
    assert values["shading_gain"] == pytest.approx(90.0, rel=0.1)
    assert values["light_angles_deg"] == pytest.approx([70.0, 190.0, 310.0], abs=10.0)
    # two captures: the per-pixel variance of two draws of std 5 (rounded to levels: + 1/12), its mean over pixels
    assert values["noise_std"] == pytest.approx(5.0, rel=0.05)
    config = DigitConfig.create(profile="mine")
    background = DigitOptics(ImageGrid.build(320, 240, config), config).background
    truth_background = DigitOptics(ImageGrid.build(320, 240, truth), truth).background
    assert np.abs(background.astype(int) - truth_background).mean() < 4.0  # the mean of two noisy captures
    with pytest.raises(SystemExit):  # exists: refused without --force
        main(args)
    assert main([*args, "--force"]) == 0


def test_background_only_calibration_keeps_gain_and_noise(tmp_path):
    backgrounds, _ = _sensor_frames(tmp_path, DigitConfig.create(background="digit_capture"), n_backgrounds=1)
    assert main(["calibrate-digit", "--background", backgrounds[0], "--name", "bg_only",
                 "--out", str(tmp_path / "p")]) == 0
    text = (tmp_path / "p" / "bg_only.toml").read_text()
    assert "shading_gain" not in text and "noise_std =" not in text and 'background = "bg_only.png"' in text


def test_press_without_radius_is_a_clear_error(tmp_path, capsys):
    backgrounds, presses = _sensor_frames(tmp_path, DigitConfig(), n_backgrounds=1)
    with pytest.raises(SystemExit):
        main(["calibrate-digit", "--background", backgrounds[0], "--press", presses[0], "--name", "x",
              "--out", str(tmp_path)])
    assert "--ball-radius-m" in capsys.readouterr().err
