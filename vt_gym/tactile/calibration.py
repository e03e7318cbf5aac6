"""Calibrate the simulated DIGIT's optics to a real one: from no-contact captures and, optionally, ball presses.

What each input gives (docs/digit.md, "Calibrating your DIGIT"):

- **no-contact captures** (one or more): the background image (their mean, turned to landscape and resized as
  :mod:`vt_gym.tactile.backgrounds` does); without presses, the LED directions (per colour channel, the direction
  from the image centre to the centroid of the channel's light above its mean: where that LED's light bleeds in);
  with two or more
  captures, the temporal noise std (per pixel the captures' variance, its mean over the frame; one capture cannot
  show it, and the noise std is then left as it is, TACTO's 7 by default);
- **presses of a ball of known radius** (optional): the shading gain. Per press the contact centre is the
  centroid of the colour change, and the press depth d is the one of 25 depths (0.2-1.8 x the depth whose contact
  radius sqrt(2 R d) equals the change's radius) whose rendered change, scaled by its least-squares gain, leaves the
  smallest residual; the gain is then the least-squares gain of all presses together (sum of <measured, model> over
  sum of <model, model>, the model rendered with shading "slopes"). With presses the LED directions come from them:
  the configured layout (120 degrees apart) turned in 10 degree steps and optionally mirrored, the one whose model
  explains most of the presses' change (the depths fitted first with the configured layout).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from vt_gym.tactile.backgrounds import fit_to_size
from vt_gym.tactile.config import DigitConfig, ImageGrid
from vt_gym.tactile.optics import DigitOptics
from vt_gym.tactile.press_fields import ball

# A channel's light centroid closer to the image centre than this fraction of the half diagonal gives no direction:
# its LED keeps the configured angle (choice).
MIN_CENTROID_OFFSET = 0.05
DEPTH_FACTORS = np.linspace(0.2, 1.8, 25)  # search range of the press depth around the contact-radius estimate


@dataclass(frozen=True)
class PressFit:
    centre_m: tuple[float, float]
    depth_m: float
    gain: float  # this press alone


@dataclass(frozen=True)
class Calibration:
    background: np.ndarray  # uint8 RGB, the image size
    light_angles_deg: tuple[float, ...]
    noise_std: float | None  # None: one capture, no temporal noise estimate
    shading_gain: float | None  # None: no presses
    presses: tuple[PressFit, ...]

    def digit_values(self) -> dict[str, object]:
        """The DigitConfig values this calibration sets (without the background file)."""
        values: dict[str, object] = {"shading": "slopes", "light_angles_deg": list(self.light_angles_deg)}
        if self.shading_gain is not None:
            values["shading_gain"] = round(self.shading_gain, 2)
        if self.noise_std is not None:
            values["noise_std"] = round(self.noise_std, 2)
        return values


def mean_background(captures: Sequence[np.ndarray], width: int, height: int) -> np.ndarray:
    """The captures (uint8 RGB) fitted to width x height and averaged, as uint8."""
    stack = np.stack([fit_to_size(c, width, height).astype(np.float64) for c in captures])
    return np.clip(np.rint(stack.mean(axis=0)), 0, 255).astype(np.uint8)


def temporal_noise_std(captures: Sequence[np.ndarray], width: int, height: int) -> float | None:
    """Root of the mean over pixels and channels of the captures' per-pixel variance (unbiased: ddof 1), None for one
    capture. Light drifting between captures counts as noise: take them in one session, a second or so apart."""
    if len(captures) < 2:
        return None
    stack = np.stack([fit_to_size(c, width, height).astype(np.float64) for c in captures])
    return float(np.sqrt(stack.var(axis=0, ddof=1).mean()))


def light_angles(background: np.ndarray, config: DigitConfig) -> tuple[float, ...]:
    """Per LED of a pure R, G or B colour, the polar angle (gel frame) of its channel's light centroid."""
    h, w = background.shape[:2]
    x = ((np.arange(w) + 0.5) / w - 0.5) * config.sensing_width_m
    y = ((np.arange(h) + 0.5) / h - 0.5) * config.sensing_height_m
    half_diagonal = math.hypot(config.sensing_width_m, config.sensing_height_m) / 2
    angles = list(config.light_angles_deg)
    for i, colour in enumerate(config.light_colors_rgb):
        channels = [c for c, v in enumerate(colour) if v > 0]
        if len(channels) != 1:
            continue  # not a pure primary: its light cannot be told apart in the image
        plane = background[..., channels[0]].astype(np.float64)
        excess = np.maximum(plane - plane.mean(), 0.0)
        total = excess.sum()
        if total <= 0:
            continue
        cx, cy = float(excess.sum(axis=0) @ x / total), float(excess.sum(axis=1) @ y / total)
        if math.hypot(cx, cy) >= MIN_CENTROID_OFFSET * half_diagonal:
            angles[i] = round(math.degrees(math.atan2(cy, cx)) % 360.0, 1)
    return tuple(angles)


def _model_change(optics: DigitOptics, grid: ImageGrid, config: DigitConfig, radius_m: float, depth_m: float,
                  centre_m: tuple[float, float]) -> np.ndarray:
    x, y = np.meshgrid(grid.xs_m, grid.ys_m)
    field = ball(x, y, radius_m, depth_m, centre_m, config.gel_thickness_m)
    return optics.shading_delta(optics.smooth(field)).astype(np.float64)


def _press_centre_and_radius(change: np.ndarray, config: DigitConfig) -> tuple[tuple[float, float], float]:
    """Centroid (gel metres) and radius (m) of the region where the colour change stands out of the noise."""
    h, w = change.shape[:2]
    magnitude = cv2.GaussianBlur(np.abs(change).sum(axis=2).astype(np.float32), (0, 0), 2.0)
    floor = float(np.median(magnitude))
    spread = float(np.median(np.abs(magnitude - floor))) + 1e-6
    mask = magnitude > max(floor + 8.0 * spread, floor + 0.2 * (float(magnitude.max()) - floor))
    if mask.sum() < 20:
        raise ValueError("no ball imprint found in a press image: the press and the background look the same")
    rows, cols = np.nonzero(mask)
    px_x, px_y = config.sensing_width_m / w, config.sensing_height_m / h
    cx = ((cols.mean() + 0.5) / w - 0.5) * config.sensing_width_m
    cy = ((rows.mean() + 0.5) / h - 0.5) * config.sensing_height_m
    radius = math.sqrt(mask.sum() * px_x * px_y / math.pi)
    return (cx, cy), radius


def fit_layout(presses: Sequence[np.ndarray], background: np.ndarray, radius_m: float,
               config: DigitConfig) -> tuple[float, ...]:
    """The LED angles, from ball presses: the configured layout turned by 0-350 degrees (10 degree steps) and
    optionally mirrored, whichever explains most of the presses' colour change at their fitted depths."""
    _, fits = fit_presses(presses, background, radius_m, config)
    h, w = background.shape[:2]
    changes = [fit_to_size(image, w, h).astype(np.float64) - background for image in presses]
    best = None
    for sign in (1.0, -1.0):
        for turn in range(0, 360, 10):
            angles = tuple(round((sign * a + turn) % 360.0, 1) for a in config.light_angles_deg)
            unit = dataclasses.replace(config, shading="slopes", shading_gain=100.0, light_angles_deg=angles)
            grid = ImageGrid.build(w, h, unit)
            optics = DigitOptics(grid, unit)
            explained = 0.0
            for fit, change in zip(fits, changes):
                model = _model_change(optics, grid, unit, radius_m, fit.depth_m, fit.centre_m)
                explained += float((model * change).sum()) ** 2 / max(float((model * model).sum()), 1e-12)
            if best is None or explained > best[0]:
                best = (explained, angles)
    return best[1]


def fit_presses(presses: Sequence[np.ndarray], background: np.ndarray, radius_m: float,
                config: DigitConfig) -> tuple[float, tuple[PressFit, ...]]:
    """The shading gain fitted to ball presses (see the module doc), and each press's fit."""
    h, w = background.shape[:2]
    unit = dataclasses.replace(config, shading="slopes", shading_gain=100.0)  # model change per 100 gain units
    grid = ImageGrid.build(w, h, unit)
    optics = DigitOptics(grid, unit)
    num = den = 0.0
    fits = []
    for image in presses:
        change = fit_to_size(image, w, h).astype(np.float64) - background
        centre, contact_radius = _press_centre_and_radius(change, config)
        guess = radius_m - math.sqrt(max(radius_m**2 - min(contact_radius, 0.95 * radius_m) ** 2, 0.0))
        best = None
        for depth in DEPTH_FACTORS * guess:
            model = _model_change(optics, grid, unit, radius_m, float(depth), centre)
            mm = float((model * model).sum())
            if mm <= 0:
                continue
            mc = float((model * change).sum())
            residual = float((change * change).sum()) - mc * mc / mm
            if best is None or residual < best[0]:
                best = (residual, float(depth), mc, mm)
        if best is None:
            raise ValueError("no ball press depth reproduces a press image")
        _, depth, mc, mm = best
        num, den = num + mc, den + mm
        fits.append(PressFit(centre_m=(round(centre[0], 6), round(centre[1], 6)), depth_m=round(depth, 6),
                             gain=round(100.0 * mc / mm, 2)))
    return 100.0 * num / den, tuple(fits)


def calibrate(captures: Sequence[np.ndarray], presses: Sequence[np.ndarray] = (), ball_radius_m: float | None = None,
              *, reference: np.ndarray | None = None, width: int = 320, height: int = 240,
              config: DigitConfig | None = None) -> Calibration:
    """Fit the optics to a DIGIT's no-contact captures and optional ball presses (uint8 RGB images).

    ``reference``: the no-contact frame the presses are compared with, when it is not the background (a renderer's
    own no-contact frame, as for the shipped ``tacto_digit``); default the background.
    """
    if not captures:
        raise ValueError("at least one no-contact capture (--background) is needed")
    if presses and (ball_radius_m is None or not 0.0005 <= ball_radius_m <= 0.05):
        raise ValueError(f"ball presses need the ball's radius in metres in [0.0005, 0.05], got {ball_radius_m!r}")
    config = config or DigitConfig()
    background = mean_background(captures, width, height)
    gain, fits = (None, ())
    if presses:
        base = (background if reference is None else fit_to_size(reference, width, height)).astype(np.float64)
        angles = fit_layout(presses, base, float(ball_radius_m), config)
        config = dataclasses.replace(config, light_angles_deg=angles)
        gain, fits = fit_presses(presses, base, float(ball_radius_m), config)
    else:
        angles = light_angles(background, config)
    return Calibration(background=background, light_angles_deg=angles,
                       noise_std=temporal_noise_std(captures, width, height), shading_gain=gain, presses=fits)
