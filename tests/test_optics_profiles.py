"""Opt-in DIGIT optics (shading "slopes", real capture backgrounds, profiles, optics randomisation) on the optics'
own sample grid with closed-form contacts (vt_gym.tactile.press_fields); the default frames stay those of before."""

from __future__ import annotations

import hashlib

import gymnasium as gym
import numpy as np
import pytest
from support import SMALL_TACTILE, bit_identical_here

import vt_gym  # noqa: F401
from vt_gym.bench.optics_bench import HALF_SIZE_M, Bench, ridge_contrast, saturated_percent
from vt_gym.tactile import press_fields as pf
from vt_gym.tactile.backgrounds import DIGIT_CAPTURE
from vt_gym.tactile.config import DigitConfig, ImageGrid
from vt_gym.tactile.optics import DigitOptics, NoiseBank
from vt_gym.tactile.profiles import PROFILES_ENV

# SHA-256 of the five default frames below, rendered by the code before the opt-in optics existed (commit becb056)
DEFAULT_FRAMES_SHA256 = "85577f0e5a643298dbee0228accee06c3787c326aa03003eb1f47d5fd725802f"


@bit_identical_here
def test_default_frames_are_bit_identical_to_before():
    cfg = DigitConfig()
    grid = ImageGrid.build(320, 240, cfg)
    optics = DigitOptics(grid, cfg)
    noise = NoiseBank(320, 240, cfg, np.random.default_rng(0))
    x, y = np.meshgrid(grid.xs_m, grid.ys_m)
    fields = [pf.ball(x, y, 0.01, 0.0015, (0.002, -0.001)), pf.flat_punch(x, y, 0.002), pf.ridged_plug(x, y, 0.0003),
              pf.ridged_plug(x, y, 0.001), np.zeros_like(x, dtype=np.float32)]
    digest = hashlib.sha256()
    for field in fields:
        digest.update(noise.apply(optics.render(optics.smooth(field), 0, 0)).tobytes())
    assert digest.hexdigest() == DEFAULT_FRAMES_SHA256


@pytest.mark.parametrize("config", [{"shading": "slopes"}, {"profile": "tacto_digit"}])
def test_slopes_model_keeps_hard_flat_presses_unsaturated_and_their_interior_at_the_background(config):
    bench, default = Bench(**config), Bench()
    flat = pf.flat_punch(bench.x, bench.y, 0.002, HALF_SIZE_M)
    for contact in (flat, pf.ball(bench.x, bench.y, 0.01, 0.0015),
                    pf.ridged_plug(bench.x, bench.y, 0.002, half_size_m=HALF_SIZE_M)):
        assert saturated_percent(bench.frame(contact)) < 2.0
    assert saturated_percent(default.frame(flat)) > 20.0  # what the default model does (issue 25)
    # the punch's interior (3 mm inside its edges) is the background within a level; the default turns it white
    inner = (slice(120 - 40, 120 + 40), slice(160 - 26, 160 + 26))
    change = bench.clean(flat).astype(int) - bench.optics.background
    assert np.abs(change[inner]).max() <= 1
    assert (default.clean(flat)[inner] == 255).mean() > 0.9


@pytest.mark.parametrize("config", [{"shading": "slopes"}, {"profile": "tacto_digit"}])
def test_ridge_contrast_grows_with_press_depth(config):
    bench = Bench(**config)
    contrast = [ridge_contrast(bench, d) for d in (0.0001, 0.0002, 0.0003, 0.0005, 0.001, 0.002)]
    assert all(b >= a - 1e-6 for a, b in zip(contrast, contrast[1:]))
    assert contrast[-1] > 3 * contrast[0]
    default = [ridge_contrast(Bench(), d) for d in (0.0003, 0.002)]
    assert default[1] < 0.5 * default[0]  # the default model washes the ridges out (white field)


def test_capture_background_is_the_shipped_frame_turned_to_landscape():
    import cv2

    raw = cv2.imread(str(DIGIT_CAPTURE))[..., ::-1]
    assert raw.shape == (320, 240, 3)
    bench = Bench(background="digit_capture")
    assert np.array_equal(bench.optics.background, cv2.rotate(raw, cv2.ROTATE_90_CLOCKWISE))
    small = DigitOptics(ImageGrid.build(160, 120, bench.config), bench.config).background
    assert small.shape == (120, 160, 3)
    assert np.abs(small.reshape(-1, 3).mean(0) - raw.reshape(-1, 3).mean(0)).max() < 1.0
    brighter = Bench(background="digit_capture", background_brightness=1.2,
                     background_color_gains_rgb=(1.0, 0.5, 1.0)).optics.background.astype(float)
    expected = np.clip(np.rint(bench.optics.background * np.array([1.2, 0.6, 1.2])), 0, 255)
    assert np.array_equal(brighter, expected)


def test_background_and_profile_errors_name_the_parameter(tmp_path, monkeypatch):
    with pytest.raises(ValueError, match="tactile_background must be one of"):
        DigitConfig.create(background=str(tmp_path / "missing.png"))
    with pytest.raises(ValueError, match="tactile_shading must be one of"):
        DigitConfig.create(shading="phong")
    monkeypatch.setenv(PROFILES_ENV, str(tmp_path))
    with pytest.raises(ValueError, match=r"no DIGIT profile named 'nope'.*profiles found: tacto_digit"):
        gym.make("vt_gym/LiftGlass-v0", tactile_profile="nope", **SMALL_TACTILE)


def test_profile_values_are_defaults_and_explicit_fields_win():
    cfg = DigitConfig.create(profile="tacto_digit", noise_std=3.0)
    assert cfg.shading == "slopes" and cfg.noise_std == 3.0 and cfg.background.endswith("tacto_digit.png")
    assert cfg.shading_gain != DigitConfig().shading_gain


RANDOM_OPTICS = {"tactile_noise_std": (0.5, 1.5), "tactile_shading_gain": (0.8, 1.2),
                 "tactile_background_brightness": (0.8, 1.2), "tactile_background_color_gains_rgb": (0.9, 1.1),
                 "tactile_light_intensities": (0.8, 1.2)}


def _first_frames(env: gym.Env, seed: int) -> tuple[dict, list[np.ndarray]]:
    obs, info = env.reset(seed=seed)
    frames = [obs["tactile_left"].copy()]
    for _ in range(3):
        obs, *_ = env.step(np.zeros(4, np.float32))
        frames.append(obs["tactile_left"].copy())
    return info, frames


def test_optics_randomisation_is_seeded_and_recorded():
    env = gym.make("vt_gym/LiftGlass-v0", randomize=RANDOM_OPTICS, tactile_profile="tacto_digit", **SMALL_TACTILE)
    info_a, frames_a = _first_frames(env, 3)
    info_b, frames_b = _first_frames(env, 4)
    info_a2, frames_a2 = _first_frames(env, 3)
    fresh = gym.make("vt_gym/LiftGlass-v0", randomize=RANDOM_OPTICS, tactile_profile="tacto_digit", **SMALL_TACTILE)
    info_f, frames_f = _first_frames(fresh, 3)
    assert info_a["randomized"] == info_a2["randomized"] == info_f["randomized"] != info_b["randomized"]
    assert all(np.array_equal(a, b) and np.array_equal(a, f) for a, b, f in zip(frames_a, frames_a2, frames_f))
    assert not np.array_equal(frames_a[0], frames_b[0])
    drawn = info_b["randomized"]
    assert set(drawn) == set(RANDOM_OPTICS) and 3.5 <= drawn["tactile_noise_std"] <= 10.5
    assert env.unwrapped.sensors[0].config.noise_std == info_a2["randomized"]["tactile_noise_std"]  # the last reset
    with pytest.raises(ValueError, match="tactile_noise_std x 5 is not allowed"):
        gym.make("vt_gym/LiftGlass-v0", randomize={"tactile_noise_std": (1.0, 5.0)}, **SMALL_TACTILE)
    env.close()
    fresh.close()


def test_optics_randomisation_leaves_the_object_draws_alone():
    plain = gym.make("vt_gym/LiftEgg-v0", **SMALL_TACTILE)
    optics = gym.make("vt_gym/LiftEgg-v0", randomize={"tactile_noise_std": (0.5, 1.5)}, **SMALL_TACTILE)
    _, info_plain = plain.reset(seed=5)
    _, info_optics = optics.reset(seed=5)
    assert info_optics["randomized"]["mass_kg"] == info_plain["randomized"]["mass_kg"]
    plain.close()
    optics.close()
