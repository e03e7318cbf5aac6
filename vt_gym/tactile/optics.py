"""DIGIT optics: gel indentation (metres) -> RGB image. NumPy/OpenCV and compiled loops (shading.py), no physics.

Kept apart from the contact geometry like robosuite's Observable keeps the corrupter apart from the reading:

1. gel elasticity: Gaussian smoothing of the indentation (sigma in metres, from the config);
2. surface normals from the gradient of the pressed surface;
3. three coloured point LEDs behind the gel (red, green, blue from different sides, as on the DIGIT and in TACTO),
   Lambertian coating: the change of n.l against the flat gel colours the slopes of the imprint, plus (shading
   "lambert_brightness", the default) a lumped brightness term that grows with the indentation, or not ("slopes");
4. added to the no-contact image: procedural and deterministic (tint + the flat gel lit by the same LEDs, with
   vignetting, the default) or a real DIGIT capture (:mod:`vt_gym.tactile.backgrounds`);
5. per-pixel Gaussian noise from the sensor's own generator (:class:`NoiseBank`).

Only the contact region is shaded, on the geometry's sample grid; the rest of the frame is the precomputed
background.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import cv2
import numpy as np

from vt_gym.tactile.backgrounds import load_capture
from vt_gym.tactile.config import DigitConfig, ImageGrid
from vt_gym.tactile.noise_add import add_noise
from vt_gym.tactile.noise_fill import fill_levels, level_tables
from vt_gym.tactile.shading import compose, compose_noisy, shade_samples

# Frames are built in a signed form, int8 = uint8 level - 128 (the same bits with the top one flipped), so that adding
# the signed noise is one saturating int8 add, clip(level + noise, 0, 255) in one SIMD pass (see ``noise_add``):
# uint8 + int8 has no saturating instruction. A bank holds +-127 levels, over 4 sigma up to config.NOISE_STD_MAX.
SIGNED_OFFSET = 128


def to_signed(image: np.ndarray) -> np.ndarray:
    """The signed form (int8, level - 128) of a uint8 image, as a new array."""
    return np.bitwise_xor(image, np.uint8(SIGNED_OFFSET)).view(np.int8)


def to_unsigned(signed: np.ndarray) -> np.ndarray:
    """The uint8 image of a signed-form one, in place (returns a uint8 view of the same memory)."""
    out = signed.view(np.uint8)
    np.bitwise_xor(out, np.uint8(SIGNED_OFFSET), out=out)
    return out


class Shaded(NamedTuple):
    """An imprint's colour change on the samples (float32 h x w x 3, levels) and where it lands: its pixel block's
    top-left (r0, c0) and its part inside the image, pixel rows and columns [a, b), [e, f)."""

    delta: np.ndarray
    r0: int
    c0: int
    rows: tuple[int, int]
    cols: tuple[int, int]


class DigitOptics:
    """Per-pixel background and per-sample light geometry for one image size.

    The imprint is smoothed, differentiated and shaded on the fine sample grid of the geometry (the rays carry no
    finer detail than that), then the depth and the three colour deltas are upsampled together to pixels with
    bilinear interpolation and added to the background.
    """

    def __init__(self, grid: ImageGrid, config: DigitConfig):
        self.grid = grid
        self.width, self.height = grid.width, grid.height
        self.config = cfg = config
        self.pitch_x_m = grid.step_u * grid.px_x_m
        self.pitch_y_m = grid.step_v * grid.px_y_m
        self.sigma_u = cfg.gel_smoothing_sigma_m / self.pitch_x_m  # in samples
        self.sigma_v = cfg.gel_smoothing_sigma_m / self.pitch_y_m
        x = ((np.arange(self.width) + 0.5) / self.width - 0.5) * cfg.sensing_width_m
        y = ((np.arange(self.height) + 0.5) / self.height - 0.5) * cfg.sensing_height_m
        colors = np.asarray(cfg.light_colors_rgb, dtype=np.float64)
        self.background = self._background(x, y, colors)
        self.background.setflags(write=False)
        # The signed form (level - 128, see SIGNED_OFFSET) that frames are built in before the noise is added.
        self.background_signed = to_signed(self.background)
        self.background_signed.setflags(write=False)
        # Shading coefficients at every sample: delta_c = sum_l colour_lc * gain * w_l * vig * (n.l - n0.l).
        sx, sy = np.meshgrid(grid.xs_m, grid.ys_m)
        vig_s, lights_s = self._lights(sx, sy)
        # Per LED (leading axis): -l_x, -l_y, l_z and gain x weight x vignetting at every sample.
        self.neg_lx = -np.stack([q[0] for q in lights_s]).astype(np.float32)
        self.neg_ly = -np.stack([q[1] for q in lights_s]).astype(np.float32)
        self.lz = np.stack([q[2] for q in lights_s]).astype(np.float32)
        self.gain = np.stack([cfg.shading_gain * q[3] * vig_s for q in lights_s]).astype(np.float32)
        # (L + 1, 3): LED l's RGB, and white for the brightness plane of ``render``
        self.colors = np.vstack([colors, np.ones((1, 3))]).astype(np.float32)
        # brightness = levels x (1 - exp(-depth / scale)) x vignetting = expm1(-depth / scale) x this
        self.bright_gain = (-cfg.indentation_levels * vig_s).astype(np.float32)
        # the "slopes" model has no brightness term (config.shading)
        self._brightness = cfg.shading == "lambert_brightness"
        # Sobel kernel sum (8) and pitch: gradient of the pressed surface per metre; brightness exponent per metre.
        self._sobel_x = 1.0 / (8.0 * self.pitch_x_m)
        self._sobel_y = 1.0 / (8.0 * self.pitch_y_m)
        self._bright_rate = -1.0 / cfg.indentation_scale_m

    def _background(self, x: np.ndarray, y: np.ndarray, colors: np.ndarray) -> np.ndarray:
        """The no-contact image (uint8 HxWx3, read-only): procedural or a capture (config.background), times the
        brightness and the per-channel gains."""
        cfg = self.config
        if cfg.background == "procedural":
            # tint + flat gel lit by the LEDs, times vignetting
            px, py = np.meshgrid(x, y)
            vig, lights = self._lights(px, py)
            background = np.asarray(cfg.background_tint_rgb, dtype=np.float64) + 0.0 * px[..., None]
            for i, (_, _, lz, w) in enumerate(lights):
                background += (cfg.background_light_levels * w * -lz)[..., None] * colors[i]
            background *= vig[..., None]
        else:
            background = load_capture(cfg.background, self.width, self.height).astype(np.float64)
        gains = cfg.background_brightness * np.asarray(cfg.background_color_gains_rgb, dtype=np.float64)
        if np.any(gains != 1.0):
            background = background * gains
        image = np.clip(np.rint(background), 0, 255).astype(np.uint8)
        image.setflags(write=False)
        return image

    def _lights(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, list[tuple[np.ndarray, ...]]]:
        """Vignetting and, per LED, the unit vector to it (lx, ly, lz) and its weight at gel points (x, y, 0)."""
        cfg = self.config
        r2 = (x**2 + y**2) / ((cfg.sensing_width_m / 2) ** 2 + (cfg.sensing_height_m / 2) ** 2)
        vig = 1.0 - cfg.vignetting * r2  # the DIGIT's wide-angle lens darkens the corners
        out = []
        for ang, inten in zip(cfg.light_angles_deg, cfg.light_intensities):
            a = math.radians(ang)
            q = np.array([cfg.light_radius_m * math.cos(a), cfg.light_radius_m * math.sin(a), -cfg.light_depth_m])
            dx, dy, dz = q[0] - x, q[1] - y, np.full_like(x, q[2])
            dist = np.sqrt(dx**2 + dy**2 + dz**2)
            weight = inten * (np.linalg.norm(q) / dist) ** 2  # inverse-square fall-off, 1 at the gel centre
            out.append((dx / dist, dy / dist, dz / dist, weight))
        return vig, out

    def smooth(self, depth: np.ndarray) -> np.ndarray:
        """Gel elasticity: Gaussian blur (sigma in metres from the config) of the raw indentation samples."""
        if self.sigma_u < 0.2 and self.sigma_v < 0.2:
            return depth
        return cv2.GaussianBlur(depth, (0, 0), sigmaX=self.sigma_u, sigmaY=self.sigma_v,
                                borderType=cv2.BORDER_REPLICATE)

    def render(self, depth: np.ndarray, i0: int, j0: int) -> np.ndarray:
        """The noise-free frame, in the signed form NoiseBank.apply takes, of the smoothed samples ``[i0:, j0:]``.

        Signed form: int8 = uint8 level - 128 (see SIGNED_OFFSET). Everything is computed on the sample grid except
        the final bilinear upsampling of the colour change and its saturating sum with the exact per-pixel
        background, written in one compiled pass over the pixels (see ``shading``): pixel-size float arrays are
        0.85 MB each, and every pass over one is memory-bound.
        """
        return self._compose(self.shade(depth, i0, j0))

    def shade(self, depth: np.ndarray, i0: int, j0: int) -> Shaded:
        """The sample colour change of the smoothed samples ``[i0:, j0:]`` and its pixel window: what ``render``
        and :meth:`frame` compose with the background."""
        h, w = depth.shape
        delta = shade_samples(np.ascontiguousarray(depth, dtype=np.float32), i0, j0, self.neg_lx, self.neg_ly,
                              self.lz, self.gain, self.bright_gain, self.colors, self._sobel_x, self._sobel_y,
                              self._bright_rate, self._brightness)
        r0, c0, a, b, e, f = self._pixel_window(h, w, i0, j0)
        return Shaded(delta, r0, c0, (a, b), (e, f))

    def frame(self, shaded: Shaded, noise: NoiseBank) -> np.ndarray:
        """The uint8 frame of a shaded imprint with this frame's noise: ``noise.apply(render(...))`` in one pass
        over the pixels (the same frame, the same draws from the noise generator)."""
        window = noise.draw()
        if window is None:
            return to_unsigned(self._compose(shaded))
        bank, dy, dx = window
        g = self.grid
        return compose_noisy(shaded.delta, shaded.r0, shaded.c0, g.step_u, g.step_v, shaded.rows, shaded.cols,
                             self.background_signed, bank, dy, dx)

    def _compose(self, shaded: Shaded) -> np.ndarray:
        g = self.grid
        return compose(shaded.delta, shaded.r0, shaded.c0, g.step_u, g.step_v, shaded.rows, shaded.cols,
                       self.background_signed)

    def shading_delta(self, depth: np.ndarray, i0: int = 0, j0: int = 0) -> np.ndarray:
        """The colour change (float32 HxWx3, levels, before rounding and saturation) that ``render`` adds to the
        background for the smoothed samples ``[i0:, j0:]``: what the calibration fits against a real press."""
        h, w = depth.shape
        delta = shade_samples(np.ascontiguousarray(depth, dtype=np.float32), i0, j0, self.neg_lx, self.neg_ly,
                              self.lz, self.gain, self.bright_gain, self.colors, self._sobel_x, self._sobel_y,
                              self._bright_rate, self._brightness)
        r0, c0, a, b, e, f = self._pixel_window(h, w, i0, j0)
        image = np.zeros((self.height, self.width, 3), np.float32)
        image[a:b, e:f] = self._upsample(delta)[a - r0:b - r0, e - c0:f - c0]
        return image

    def depth_pixels(self, depth: np.ndarray, i0: int, j0: int) -> tuple[np.ndarray, int, int]:
        """The smoothed samples ``[i0:, j0:]`` upsampled to image pixels: (float32 block in metres, row, col)."""
        r0, c0, a, b, e, f = self._pixel_window(*depth.shape, i0, j0)
        return self._upsample(depth)[a - r0:b - r0, e - c0:f - c0], a, e

    def _upsample(self, samples: np.ndarray) -> np.ndarray:
        """Bilinear from samples to pixels: exact to p^2 / (8 R) (2 um for a sphere of R = 8 mm at 0.375 mm pitch)
        on the smoothed field, no overshoot at edges, and 6x cheaper than OpenCV's bicubic (whose ripple is larger).
        """
        su, sv = self.grid.step_u, self.grid.step_v
        if su == 1 and sv == 1:
            return samples
        h, w = samples.shape[:2]
        return cv2.resize(samples, (w * su, h * sv), interpolation=cv2.INTER_LINEAR)

    def _pixel_window(self, h: int, w: int, i0: int, j0: int) -> tuple[int, int, int, int, int, int]:
        """Pixel block of samples ``[i0:i0+h, j0:j0+w]``: its top-left (r0, c0) and its part inside the image,
        rows [a, b) and columns [e, f) (cells may stick out of the image at the borders)."""
        g = self.grid
        su, sv = g.step_u, g.step_v
        r0 = int(g.rows[i0]) - (sv - 1) // 2
        c0 = int(g.cols[j0]) - (su - 1) // 2
        a, b = max(r0, 0), min(r0 + h * sv, self.height)
        e, f = max(c0, 0), min(c0 + w * su, self.width)
        return r0, c0, a, b, e, f


class NoiseBank:
    """Per-pixel temporal Gaussian noise without drawing H*W*3 normals per frame.

    ``banks`` frames of (H + pad) x (W + pad) x 3 i.i.d. N(0, std^2) noise (rounded to integer levels, so the std
    is sqrt(std^2 + 1/12)) are drawn once, each from a seed the generator draws (see ``noise_fill``); each frame
    takes one bank at a random (dy, dx) offset, both drawn from the same generator. A bank stores the noise as int8
    (std at most NOISE_STD_MAX, so the +-127 levels it holds cut off nothing but 4-sigma tails), and a frame is one
    saturating int8 pass over the signed-form image (see SIGNED_OFFSET). A pixel's noise in two frames comes from
    different bank entries unless bank and offset coincide (probability 1 / (banks * (pad + 1)^2)), so per pixel it
    is a fresh draw each frame with the configured std (what the paper's per-pixel thresholds see). Two frames from
    the same bank are shifted copies of each other, i.e. correlated at one spatial displacement; one bank is redrawn
    every ``refill_interval`` frames so the sequence never cycles. All randomness comes from the generator: same
    seed, same frames.
    """

    def __init__(self, width: int, height: int, config: DigitConfig, rng: np.random.Generator):
        self.width = int(width)
        self.height = int(height)
        self.std = float(config.noise_std)
        self.n_banks = int(config.noise_banks)
        self.pad = int(config.noise_pad_px)
        self.refill_interval = int(config.noise_refill_interval)
        self._banks = np.zeros((self.n_banks, self.height + self.pad, self.width + self.pad, 3), np.int8)
        self._choices = self.n_banks * (self.pad + 1) ** 2  # (bank, dy, dx) combinations, drawn as one integer
        self.reseed(rng)

    def reseed(self, rng: np.random.Generator) -> None:
        """Use ``rng`` from now on; every bank is redrawn from it when a frame first picks it.

        Drawing a bank on first use instead of here keeps a sensor's construction (every env reset makes two) to a
        fraction of a millisecond; the frames are the same distribution, and the same seed gives the same frames.
        """
        self.rng = rng
        self._frames = 0
        self._next_refill = 0
        self._stale = [self.std > 0.0] * self.n_banks

    def _fill(self, b: int) -> None:
        seed = self.rng.integers(0, 2**64, dtype=np.uint64)
        fill_levels(self._banks[b].reshape(-1), seed, *level_tables(self.std))
        self._stale[b] = False

    def apply(self, signed_image: np.ndarray) -> np.ndarray:
        """A new uint8 image: the signed-form image (see SIGNED_OFFSET) plus this frame's noise, saturated."""
        window = self.draw()
        if window is None:
            return to_unsigned(signed_image.copy())
        return add_noise(signed_image, *window)

    def draw(self) -> tuple[np.ndarray, int, int] | None:
        """This frame's noise: (bank, dy, dx), the window ``bank[dy:dy + H, dx:dx + W]``; None without noise."""
        if self.std <= 0.0:
            return None
        self._frames += 1
        if self.refill_interval and self._frames % self.refill_interval == 0:
            self._fill(self._next_refill)
            self._next_refill = (self._next_refill + 1) % self.n_banks
        # One uniform draw picks bank and offsets (Generator.random costs a fraction of Generator.integers)
        b, rest = divmod(min(int(self.rng.random() * self._choices), self._choices - 1), (self.pad + 1) ** 2)
        dy, dx = divmod(rest, self.pad + 1)
        if self._stale[b]:
            self._fill(b)
        return self._banks[b], dy, dx
