"""DIGIT optics: gel indentation (metres) -> RGB image. Pure NumPy/OpenCV, no physics.

Kept apart from the contact geometry like robosuite's Observable keeps the corrupter apart from the reading:

1. gel elasticity: Gaussian smoothing of the indentation (sigma in metres, from the config);
2. surface normals from the gradient of the pressed surface;
3. three coloured point LEDs behind the gel (red, green, blue from different sides, as on the DIGIT and in TACTO),
   Lambertian coating: the change of n.l against the flat gel colours the slopes of the imprint, plus a lumped
   brightness term that grows with the indentation;
4. added to a procedural, deterministic background (tint + the flat gel lit by the same LEDs, with vignetting);
5. per-pixel Gaussian noise from the sensor's own generator (:class:`NoiseBank`).

Only the contact region is shaded, on the geometry's sample grid; the rest of the frame is the precomputed
background.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from vt_gym.tactile.config import DigitConfig, ImageGrid

NOISE_BIAS = 128  # a noise bank stores noise + 128 in uint8, +-127 levels: over 4 sigma up to config.NOISE_STD_MAX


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
        # Background at every pixel: tint + flat gel lit by the LEDs, times vignetting.
        px, py = np.meshgrid(x, y)
        vig, lights = self._lights(px, py)
        background = np.asarray(cfg.background_tint_rgb, dtype=np.float64) + 0.0 * px[..., None]
        for i, (_, _, lz, w) in enumerate(lights):
            background += (cfg.background_light_levels * w * -lz)[..., None] * colors[i]
        background *= vig[..., None]
        self.background = np.clip(np.rint(background), 0, 255).astype(np.uint8)
        self.background.setflags(write=False)
        self._background_f32 = self.background.astype(np.float32)
        # Shading coefficients at every sample: delta_c = sum_l colour_lc * gain * w_l * vig * (n.l - n0.l).
        sx, sy = np.meshgrid(grid.xs_m, grid.ys_m)
        vig_s, lights_s = self._lights(sx, sy)
        self.vignette_s = vig_s.astype(np.float32)
        n_l = len(lights_s)
        self.lx = np.stack([q[0] for q in lights_s]).astype(np.float32)
        self.ly = np.stack([q[1] for q in lights_s]).astype(np.float32)
        self.lz = np.stack([q[2] for q in lights_s]).astype(np.float32)
        self.gain = np.stack([cfg.shading_gain * q[3] * vig_s for q in lights_s]).astype(np.float32)
        self._terms = [(c, i, float(colors[i, c])) for i in range(n_l) for c in range(3) if colors[i, c] != 0.0]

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

    def render(self, depth: np.ndarray, i0: int, j0: int) -> tuple[np.ndarray, np.ndarray, int, int]:
        """Shade the smoothed indentation samples ``[i0:, j0:]``.

        Returns the noise-free uint8 RGB frame and the pixel depth block (float32 m) with its top-left pixel.
        """
        cfg, g = self.config, self.grid
        h, w = depth.shape
        rs, cs = slice(i0, i0 + h), slice(j0, j0 + w)
        # Pressed surface z = -h: inner normal (-h_x, -h_y, -1) / N, seen by the camera and the LEDs.
        hx = cv2.Sobel(depth, cv2.CV_32F, 1, 0, ksize=3, scale=1.0 / (8.0 * self.pitch_x_m),
                       borderType=cv2.BORDER_REPLICATE)
        hy = cv2.Sobel(depth, cv2.CV_32F, 0, 1, ksize=3, scale=1.0 / (8.0 * self.pitch_y_m),
                       borderType=cv2.BORDER_REPLICATE)
        inv_n = 1.0 / np.sqrt(1.0 + hx * hx + hy * hy)
        bright = (cfg.indentation_levels * -np.expm1(-depth / cfg.indentation_scale_m)) * self.vignette_s[rs, cs]
        delta = np.repeat(bright[..., None], 3, axis=2)
        per_light: dict[int, np.ndarray] = {}
        for c, i, col in self._terms:
            if i not in per_light:
                lz = self.lz[i, rs, cs]
                ndotl = (-(hx * self.lx[i, rs, cs]) - hy * self.ly[i, rs, cs] - lz) * inv_n
                np.maximum(ndotl, 0.0, out=ndotl)
                per_light[i] = (ndotl + lz) * self.gain[i, rs, cs]
            delta[..., c] += col * per_light[i]
        su, sv = g.step_u, g.step_v
        if su > 1 or sv > 1:
            # Bilinear: exact to p^2 / (8 R) (2 um for a sphere of R = 8 mm at 0.375 mm pitch) on the smoothed
            # field, no overshoot at edges, and 6x cheaper than OpenCV's bicubic (whose ripple is larger).
            size = (w * su, h * sv)
            delta = cv2.resize(delta, size, interpolation=cv2.INTER_LINEAR)
            depth = cv2.resize(depth, size, interpolation=cv2.INTER_LINEAR)
        # Crop the pixel block (cells may stick out of the image at the borders).
        r0 = int(g.rows[i0]) - (sv - 1) // 2
        c0 = int(g.cols[j0]) - (su - 1) // 2
        a, b = max(r0, 0), min(r0 + delta.shape[0], self.height)
        e, f = max(c0, 0), min(c0 + delta.shape[1], self.width)
        # One pass: float sum, rounded and saturated to 0..255.
        rgb = cv2.add(delta[a - r0:b - r0, e - c0:f - c0], self._background_f32[a:b, e:f], dtype=cv2.CV_8U)
        if rgb.shape[:2] == (self.height, self.width):
            out = rgb
        else:
            out = self.background.copy()
            out[a:b, e:f] = rgb
        depth_px = depth[a - r0:b - r0, e - c0:f - c0]
        return out, depth_px, a, e


class NoiseBank:
    """Per-pixel temporal Gaussian noise without drawing H*W*3 normals per frame.

    ``banks`` frames of (H + pad) x (W + pad) x 3 i.i.d. N(0, std^2) noise (rounded to integer levels, so the std
    is sqrt(std^2 + 1/12)) are drawn from the generator once; each frame takes one bank at a random (dy, dx)
    offset, both drawn from the same generator. A bank stores noise + 128 as uint8 (std at most NOISE_STD_MAX, so
    the +-127 levels it holds cut off nothing but 4-sigma tails), and a frame is one saturating pass
    image + bank - 128: a third of the memory traffic of a positive and a negative pass. A pixel's noise in two
    frames comes from different bank entries unless bank and offset coincide (probability
    1 / (banks * (pad + 1)^2)), so per pixel it is a fresh draw each frame with the configured std (what the
    paper's per-pixel thresholds see). Two frames from the same bank are shifted copies of each other, i.e.
    correlated at one spatial displacement; one bank is redrawn every ``refill_interval`` frames so the sequence
    never cycles. All randomness comes from the generator: same seed,
    same frames.
    """

    def __init__(self, width: int, height: int, config: DigitConfig, rng: np.random.Generator):
        self.width = int(width)
        self.height = int(height)
        self.std = float(config.noise_std)
        self.n_banks = int(config.noise_banks)
        self.pad = int(config.noise_pad_px)
        self.refill_interval = int(config.noise_refill_interval)
        shape = (self.n_banks, self.height + self.pad, self.width + self.pad, 3)
        self._biased = np.full(shape, NOISE_BIAS, np.uint8)  # noise + NOISE_BIAS
        self._choices = self.n_banks * (self.pad + 1) ** 2  # (bank, dy, dx) combinations, drawn as one integer
        self.reseed(rng)

    def reseed(self, rng: np.random.Generator) -> None:
        """Use ``rng`` from now on and redraw every bank from it."""
        self.rng = rng
        self._frames = 0
        self._next_refill = 0
        if self.std > 0.0:
            for b in range(self.n_banks):
                self._fill(b)

    def _fill(self, b: int) -> None:
        n = self.rng.standard_normal(self._biased.shape[1:], dtype=np.float32)
        n *= self.std
        n += NOISE_BIAS
        np.rint(n, out=n)
        np.clip(n, NOISE_BIAS - 127, NOISE_BIAS + 127, out=n)
        self._biased[b] = n

    def apply(self, image: np.ndarray) -> np.ndarray:
        """A new uint8 image: ``image`` plus this frame's noise, saturated to 0..255."""
        if self.std <= 0.0:
            return image.copy()
        self._frames += 1
        if self.refill_interval and self._frames % self.refill_interval == 0:
            self._fill(self._next_refill)
            self._next_refill = (self._next_refill + 1) % self.n_banks
        # One uniform draw picks bank and offsets (Generator.random costs a fraction of Generator.integers)
        b, rest = divmod(min(int(self.rng.random() * self._choices), self._choices - 1), (self.pad + 1) ** 2)
        dy, dx = divmod(rest, self.pad + 1)
        bank = self._biased[b, dy:dy + self.height, dx:dx + self.width]
        # Exact: integer levels summed in float and saturated to 0..255
        return cv2.addWeighted(image, 1.0, bank, 1.0, -float(NOISE_BIAS))
