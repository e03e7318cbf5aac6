"""Every optical and geometric parameter of the simulated DIGIT, with its default and where it comes from.

One frozen dataclass is the single source of truth: the geometry (:mod:`vt_gym.tactile.geometry`) and the optics
(:mod:`vt_gym.tactile.optics`) read their numbers from it and nowhere else. ``DigitConfig.create(**kwargs)`` is the
entry point for user overrides: unknown keys raise ``TypeError`` listing the allowed keys and every value is checked
against a documented range (``ValueError`` naming the parameter and the range).

Units are SI and carry their unit in the name (``_m``, ``_pa``); image intensities are on the 0..255 scale.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from vt_gym.params import check_range

# Largest per-pixel noise std (grey levels): a noise bank holds +-127 levels in int8
# (optics.NoiseBank), which is 4.2 sigma at 30, over four times the DIGIT's std 7.
NOISE_STD_MAX = 30.0
# (low, high) inclusive bounds of every scalar field; tuples are checked element-wise.
_RANGES: dict[str, tuple[float, float]] = {
    "sensing_width_m": (1e-3, 0.2),
    "sensing_height_m": (1e-3, 0.2),
    "gel_thickness_m": (1e-4, 0.02),
    "gel_young_modulus_pa": (1e3, 1e9),
    "gel_smoothing_sigma_m": (0.0, 5e-3),
    "ray_spacing_m": (1e-5, 5e-3),
    "coarse_factor": (1, 9),
    "supersample": (1, 15),
    "supersample_threshold_m": (0.0, 0.01),
    "probe_margin_m": (0.0, 0.01),
    "soft_collision_margin_m": (0.0, 0.01),
    "soft_splat_radius_m": (0.0, 0.02),
    "light_radius_m": (1e-3, 0.2),
    "light_depth_m": (1e-3, 0.2),
    "light_angles_deg": (-360.0, 360.0),
    "light_intensities": (0.0, 10.0),
    "light_colors_rgb": (0.0, 1.0),
    "shading_gain": (0.0, 2000.0),
    "indentation_levels": (-255.0, 255.0),
    "indentation_scale_m": (1e-5, 0.05),
    "background_tint_rgb": (0.0, 255.0),
    "background_light_levels": (0.0, 255.0),
    "vignetting": (0.0, 0.95),
    "noise_std": (0.0, NOISE_STD_MAX),
    "noise_banks": (1, 16),
    "noise_pad_px": (1, 256),
    "noise_refill_interval": (0, 100000),
}

_INT_FIELDS = {"coarse_factor", "supersample", "noise_banks", "noise_pad_px", "noise_refill_interval"}


@dataclass(frozen=True)
class DigitConfig:
    """DIGIT parameters. Gel frame: origin at the centre of the gel surface, +z its outward normal."""

    # --- geometry -------------------------------------------------------------------------------------------
    # Sensing area, x (image columns) by y (image rows). The DIGIT's gel window is about 2 x 3 cm (TACTO's
    # config_digit.yml: 0.02 x 0.03 m); the project contract fixes 24 x 18 mm so that it is 4:3 like 320x240.
    sensing_width_m: float = 0.024
    sensing_height_m: float = 0.018
    # Elastomer thickness: the DIGIT's gel is a few millimetres thick; indentation is clipped to this.
    gel_thickness_m: float = 0.003
    # Young's modulus of the DIGIT elastomer (a soft silicone; such gels are of order 0.1-1 MPa). 0.5 MPa sits in
    # the middle: a fruit of tens to a few hundred kPa is then clearly softer than the gel, as the paper reports
    # for grapes, and its imprint is weak (E / (E + E_gel)).
    gel_young_modulus_pa: float = 5.0e5
    # Elastic smoothing of the gel surface: an elastomer layer spreads a point load over a length of the order of a
    # fraction of its thickness; 0.3 mm (0.1 x thickness) keeps ridges of about 1 mm pitch visible.
    gel_smoothing_sigma_m: float = 3.0e-4
    # Contact sampling: one ray per ray_spacing_m (rounded to an odd number of pixels, >= 1) inside the contact
    # region, found first on a grid coarse_factor times coarser. 0.4 mm is hidden by the 0.3 mm smoothing.
    ray_spacing_m: float = 4.0e-4
    coarse_factor: int = 3
    # Primitive shapes only: samples at an edge or rim (second difference above the threshold; a sphere of
    # R > 3.5 mm has < 40 um inside its imprint at 0.375 mm pitch) become the mean of supersample^2 sub-samples
    # (a box filter), so that sharp edges land at their true position, not on the nearest sample.
    supersample: int = 5
    supersample_threshold_m: float = 4.0e-5
    # The coarse probe rays reach this far in front of the gel, so that surfaces just about to touch (and grooves
    # between ridges that straddle the coarse samples) still mark the region for the fine rays.
    probe_margin_m: float = 3.0e-4
    # FEM soft bodies: PyBullet keeps their nodes about one collision margin off a rigid surface, so a node at
    # height z counts as pressed by (margin - z). Used when the body carries no "collision_margin_m" user data
    # (PyBullet cannot report a soft body's margin); set it to the collisionMargin given to loadSoftBody.
    soft_collision_margin_m: float = 5.0e-4
    # Footprint radius of one soft-body node on the gel; 0 = automatic (0.6 x median node spacing of the mesh).
    soft_splat_radius_m: float = 0.0

    # --- optics ---------------------------------------------------------------------------------------------
    # Three point LEDs behind the gel as on the DIGIT (TACTO config_digit.yml: red, green, blue at polar angles
    # 30, 150, 270 deg, radius 0.02 m, light plane 0.017 m behind the gel, intensities 1).
    light_colors_rgb: tuple[tuple[float, float, float], ...] = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    light_angles_deg: tuple[float, ...] = (30.0, 150.0, 270.0)
    light_radius_m: float = 0.02
    light_depth_m: float = 0.017
    light_intensities: tuple[float, ...] = (1.0, 1.0, 1.0)
    # Levels (0..255) per unit change of the Lambert term n.l: sets how strongly slopes colour the imprint.
    shading_gain: float = 220.0
    # Lumped brightness change of the pressed membrane (it moves towards the LEDs and the camera, and the gel
    # thins): indentation_levels * (1 - exp(-h / indentation_scale_m)), i.e. 500 levels/mm for small h, saturating
    # at 150 levels. Calibrated, not derived: a real DIGIT shows a light touch (a few hundredths of a millimetre on a
    # stiff object) as a clear imprint, so a 0.05 mm press (23 levels) exceeds the paper's noise threshold tau_n
    # (about 19 levels for std-7 noise), 0.02 mm (10 levels) does not.
    indentation_levels: float = 150.0
    indentation_scale_m: float = 3.0e-4
    # No-contact image: tint (ambient light through the gel) plus the flat gel lit by the LEDs, times vignetting
    # 1 - vignetting * r^2 (r = distance from the image centre over the half diagonal). Real DIGIT backgrounds
    # are a bluish grey with the LED colours bleeding in from their sides and darker corners.
    background_tint_rgb: tuple[float, float, float] = (85.0, 92.0, 105.0)
    background_light_levels: float = 95.0
    vignetting: float = 0.35
    # Per-pixel Gaussian noise std on the 0..255 scale (TACTO calibrated std 7 on a real DIGIT).
    noise_std: float = 7.0
    # Noise bank: noise_banks frames of (H + pad) x (W + pad) x 3 Gaussian noise drawn from the sensor's generator;
    # each frame uses a random bank and random offsets; one bank is redrawn every noise_refill_interval frames
    # (0 = never). 600 = every 10 s at 60 fps: a redraw costs about 3 ms, and between redraws the random bank and
    # offsets already make two frames' noise coincide with probability 1 / (banks (pad + 1)^2) = 1 / 7203.
    noise_banks: int = 3
    noise_pad_px: int = 48
    noise_refill_interval: int = 600

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            lo, hi = _RANGES[f.name]
            if f.name in ("light_colors_rgb", "light_angles_deg", "light_intensities"):
                continue  # checked together below
            if f.name == "background_tint_rgb":
                _check_vector(f.name, value, 3, lo, hi)
                continue
            _check_scalar(f.name, value, lo, hi, f.name in _INT_FIELDS)
        n = len(self.light_angles_deg) if isinstance(self.light_angles_deg, (tuple, list)) else -1
        if n < 1:
            raise ValueError(
                f"light_angles_deg must be a non-empty tuple of angles in degrees, got {self.light_angles_deg!r}"
            )
        _check_vector("light_angles_deg", self.light_angles_deg, n, *_RANGES["light_angles_deg"])
        _check_vector("light_intensities", self.light_intensities, n, *_RANGES["light_intensities"])
        if not isinstance(self.light_colors_rgb, (tuple, list)) or len(self.light_colors_rgb) != n:
            raise ValueError(f"light_colors_rgb must hold one (r, g, b) per light ({n}), got {self.light_colors_rgb!r}")
        for c in self.light_colors_rgb:
            _check_vector("light_colors_rgb", c, 3, *_RANGES["light_colors_rgb"])
        if self.gel_smoothing_sigma_m > self.sensing_width_m / 4:
            raise ValueError(
                f"gel_smoothing_sigma_m must be at most sensing_width_m / 4 = {self.sensing_width_m / 4:g} m, "
                f"got {self.gel_smoothing_sigma_m:g}"
            )

    @classmethod
    def allowed_keys(cls) -> tuple[str, ...]:
        """Names of every parameter, in declaration order."""
        return tuple(f.name for f in fields(cls))

    @classmethod
    def create(cls, **overrides: Any) -> DigitConfig:
        """Defaults with ``overrides`` applied; unknown keys raise TypeError listing the allowed ones."""
        allowed = cls.allowed_keys()
        unknown = sorted(set(overrides) - set(allowed))
        if unknown:
            raise TypeError(f"unknown DIGIT config key(s) {unknown}; allowed keys: {', '.join(allowed)}")
        clean: dict[str, Any] = {}
        for key, value in overrides.items():
            if isinstance(value, list):  # JSON/YAML give lists; the dataclass is frozen and hashable with tuples
                value = tuple(tuple(v) if isinstance(v, list) else v for v in value)
            clean[key] = value
        return cls(**clean)


def _check_scalar(name: str, value: Any, lo: float, hi: float, integer: bool) -> None:
    if not isinstance(value, (int, float)):  # a numeric string is a mistake in a config, not a number
        raise ValueError(f"{name} must be {'an integer' if integer else 'a number'} in [{lo:g}, {hi:g}], "
                         f"got {value!r}")
    check_range(name, value, lo, hi, integer=integer)


def _check_vector(name: str, value: Any, n: int, lo: float, hi: float) -> None:
    if not isinstance(value, (tuple, list)) or len(value) != n:
        raise ValueError(f"{name} must be a tuple of {n} numbers in [{lo:g}, {hi:g}], got {value!r}")
    for v in value:
        _check_scalar(name, v, lo, hi, False)


@dataclass(frozen=True)
class ImageGrid:
    """How the image is sampled: pixel pitch and the fine sample grid the geometry fills and the optics shade.

    Samples sit every ``step_u`` x ``step_v`` pixels (odd, so that ``cv2.resize`` by the step maps sample j onto
    the centre pixel of its cell); the cells tile the whole image, the outer ones may stick out by < step / 2.
    """

    width: int
    height: int
    px_x_m: float
    px_y_m: float
    step_u: int
    step_v: int
    cols: np.ndarray  # pixel column of each sample column (may be < 0 or >= width at the borders)
    rows: np.ndarray
    xs_m: np.ndarray  # gel x of each sample column
    ys_m: np.ndarray

    @classmethod
    def build(cls, width: int, height: int, config: DigitConfig) -> ImageGrid:
        px_x = config.sensing_width_m / width
        px_y = config.sensing_height_m / height
        su, sv = _odd_step(config.ray_spacing_m / px_x), _odd_step(config.ray_spacing_m / px_y)
        cols, rows = _cell_centres(width, su), _cell_centres(height, sv)
        return cls(
            width=width, height=height, px_x_m=px_x, px_y_m=px_y, step_u=su, step_v=sv, cols=cols, rows=rows,
            xs_m=((cols + 0.5) / width - 0.5) * config.sensing_width_m,
            ys_m=((rows + 0.5) / height - 0.5) * config.sensing_height_m,
        )


def _odd_step(step_px: float) -> int:
    """The odd integer nearest to step_px (at least 1)."""
    s = max(1, int(round(step_px)))
    if s % 2 == 0:
        s = s + 1 if step_px > s else s - 1
    return max(1, s)


def _cell_centres(n_px: int, step: int) -> np.ndarray:
    count = -(-n_px // step)
    start = -((count * step - n_px) // 2)
    return start + (step - 1) // 2 + step * np.arange(count)
