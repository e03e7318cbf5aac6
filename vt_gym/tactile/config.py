"""Every optical and geometric parameter of the simulated DIGIT, with its default and where it comes from.

One frozen dataclass is the single source of truth: the geometry (:mod:`vt_gym.tactile.geometry`) and the optics
(:mod:`vt_gym.tactile.optics`) read their numbers from it and nowhere else. ``DigitConfig.create(**kwargs)`` is the
entry point for user overrides: unknown keys raise ``TypeError`` listing the allowed keys and every value is checked
against a documented range (``ValueError`` naming the parameter and the range).

Units are SI and carry their unit in the name (``_m``, ``_pa``); image intensities are on the 0..255 scale.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from vt_gym.sim.gel_law import ELASTIC_LAYER, GEL_MODELS
from vt_gym.validation.params import Params, boolean, choice, integer, number, text, vector, vectors

# Largest per-pixel noise std (grey levels): a noise bank holds +-127 levels in int8
# (optics.NoiseBank), which is 4.2 sigma at 30, over four times the DIGIT's std 7.
NOISE_STD_MAX = 30
SHADING_MODELS = ("lambert_brightness", "slopes")
BACKGROUND_NAMES = ("procedural", "digit_capture")


@dataclass(frozen=True)
class DigitConfig(Params, prefix="tactile_"):
    """DIGIT parameters. Gel frame: origin at the centre of the gel surface, +z its outward normal.

    Each field declares its allowed range (vt_gym.validation.params); errors name it as the env's kwarg,
    ``tactile_<field>``.
    """

    # --- geometry -------------------------------------------------------------------------------------------
    # Sensing area, x (image columns) by y (image rows). The DIGIT's gel window is about 2 x 3 cm (TACTO's
    # config_digit.yml: 0.02 x 0.03 m); the project contract fixes 24 x 18 mm so that it is 4:3 like 320x240.
    sensing_width_m: float = number(0.024, 1e-3, 0.2)
    sensing_height_m: float = number(0.018, 1e-3, 0.2)
    # Elastomer thickness: the DIGIT's gel is a few millimetres thick; indentation is clipped to this.
    gel_thickness_m: float = number(0.003, 1e-4, 0.02)
    # Young's modulus of the DIGIT elastomer (a soft silicone; such gels are of order 0.1-1 MPa). 0.5 MPa sits in
    # the middle: a fruit of tens to a few hundred kPa is then clearly softer than the gel, as the paper reports
    # for grapes, and its imprint is weak (E / (E + E_gel)).
    gel_young_modulus_pa: float = number(5.0e5, 1e3, 1e9)
    # Elastic smoothing of the gel surface: an elastomer layer spreads a point load over a length of the order of a
    # fraction of its thickness; 0.3 mm (0.1 x thickness) keeps ridges of about 1 mm pitch visible.
    gel_smoothing_sigma_m: float = number(3.0e-4, 0.0, 5e-3)
    # Contact sampling: one ray per ray_spacing_m (rounded to an odd number of pixels, >= 1) inside the contact
    # region, found first on a grid coarse_factor times coarser. 0.4 mm is hidden by the 0.3 mm smoothing.
    ray_spacing_m: float = number(4.0e-4, 1e-5, 5e-3)
    coarse_factor: int = integer(3, 1, 9)
    # Primitive shapes only: samples at an edge or rim (second difference above the threshold; a sphere of
    # R > 3.5 mm has < 40 um inside its imprint at 0.375 mm pitch) become the mean of supersample^2 sub-samples
    # (a box filter), so that sharp edges land at their true position, not on the nearest sample.
    supersample: int = integer(5, 1, 15)
    supersample_threshold_m: float = number(4.0e-5, 0.0, 0.01)
    # The coarse probe rays reach this far in front of the gel, so that surfaces just about to touch (and grooves
    # between ridges that straddle the coarse samples) still mark the region for the fine rays.
    probe_margin_m: float = number(3.0e-4, 0.0, 0.01)
    # FEM soft bodies: PyBullet keeps their nodes about one collision margin off a rigid surface, so a node at
    # height z counts as pressed by (margin - z). Used when the body carries no "collision_margin_m" user data
    # (PyBullet cannot report a soft body's margin); set it to the collisionMargin given to loadSoftBody.
    soft_collision_margin_m: float = number(5.0e-4, 0.0, 0.01)
    # Footprint radius of one soft-body node on the gel; 0 = automatic (0.6 x median node spacing of the mesh).
    soft_splat_radius_m: float = number(0.0, 0.0, 0.02)
    # Which gel model the image follows (docs/gel.md): "elastic_layer" (the default), the elastic-layer law
    # (vt_gym.sim.gel_law) under the physics' force on this gel's pad: a rigid body's overlap lowered until it
    # integrates to that force (vt_gym.tactile.depth.law_imprint), a FEM body a sphere of its radius under its force
    # (vt_gym.tactile.depth.soft_contact); "per_point_spring" (the earlier model), the geometric overlap of rigid
    # bodies whatever the force and a Hertz patch per FEM contact. The env sets it from its robot's gel_model.
    gel_model: str = choice(ELASTIC_LAYER, GEL_MODELS)
    # The DIGIT's gel is domed: TACTO models it as a curved surface of radius 0.1 m (TACTO config_digit.yml,
    # "curvature: True, R: 0.1"). Used by gel_model="elastic_layer": the gel surface recedes r^2 / (2 R) behind its
    # apex at the centre, so a flat face first touches a small patch that grows with the force; 0 = a flat gel.
    # The per-point path keeps the flat gel it was calibrated with.
    gel_dome_radius_m: float = number(0.1, 0.0, 10.0)

    # --- optics ---------------------------------------------------------------------------------------------
    # Three point LEDs behind the gel as on the DIGIT (TACTO config_digit.yml: red, green, blue at polar angles
    # 30, 150, 270 deg, radius 0.02 m, light plane 0.017 m behind the gel, intensities 1).
    light_colors_rgb: tuple[tuple[float, float, float], ...] = vectors(
        ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)), 3, 0.0, 1.0)
    light_angles_deg: tuple[float, ...] = vector((30.0, 150.0, 270.0), None, -360.0, 360.0)
    light_radius_m: float = number(0.02, 1e-3, 0.2)
    light_depth_m: float = number(0.017, 1e-3, 0.2)
    light_intensities: tuple[float, ...] = vector((1.0, 1.0, 1.0), None, 0.0, 10.0)
    # Levels (0..255) per unit change of the Lambert term n.l: sets how strongly slopes colour the imprint.
    shading_gain: float = number(220.0, 0.0, 2000.0)
    # Lumped brightness change of the pressed membrane (it moves towards the LEDs and the camera, and the gel
    # thins): indentation_levels * (1 - exp(-h / indentation_scale_m)), i.e. 500 levels/mm for small h, saturating
    # at 150 levels. Calibrated, not derived: a real DIGIT shows a light touch (a few hundredths of a millimetre on a
    # stiff object) as a clear imprint, so a 0.05 mm press (23 levels) exceeds the paper's noise threshold tau_n
    # (about 19 levels for std-7 noise), 0.02 mm (10 levels) does not.
    indentation_levels: float = number(150.0, -255.0, 255.0)
    indentation_scale_m: float = number(3.0e-4, 1e-5, 0.05)
    # No-contact image: tint (ambient light through the gel) plus the flat gel lit by the LEDs, times vignetting
    # 1 - vignetting * r^2 (r = distance from the image centre over the half diagonal). Real DIGIT backgrounds
    # are a bluish grey with the LED colours bleeding in from their sides and darker corners.
    background_tint_rgb: tuple[float, float, float] = vector((85.0, 92.0, 105.0), 3, 0.0, 255.0)
    background_light_levels: float = number(95.0, 0.0, 255.0)
    vignetting: float = number(0.35, 0.0, 0.95)
    # Per-pixel Gaussian noise std on the 0..255 scale (TACTO calibrated std 7 on a real DIGIT).
    noise_std: float = number(7.0, 0, NOISE_STD_MAX)
    # Noise bank: noise_banks frames of (H + pad) x (W + pad) x 3 Gaussian noise drawn from the sensor's generator;
    # each frame uses a random bank and random offsets; one bank is redrawn every noise_refill_interval frames
    # (0 = never). 600 = every 10 s at 60 fps: a redraw costs about 3 ms, and between redraws the random bank and
    # offsets already make two frames' noise coincide with probability 1 / (banks (pad + 1)^2) = 1 / 7203.
    noise_banks: int = integer(3, 1, 16)
    noise_pad_px: int = integer(48, 1, 256)
    noise_refill_interval: int = integer(600, 0, 100000)
    # Opt-in optics calibrated against a real DIGIT (docs/digit.md); the defaults keep the frames above bit for bit.
    # Shading model: "lambert_brightness" = the LEDs' Lambert change on the slopes plus the indentation brightness
    # above; "slopes" = the Lambert change on the slopes only (indentation_levels unused), so that a flat press
    # keeps its interior at the background hue and the slopes carry the colour, as in a real DIGIT and in TACTO.
    shading: str = choice("lambert_brightness", SHADING_MODELS)
    # No-contact image: "procedural" (tint + LEDs + vignetting above), "digit_capture" (a real DIGIT's no-contact
    # frame shipped from TACTO's repository under the MIT licence: vt_gym/tactile/data/, see backgrounds.py) or the
    # path of a user's capture (any image OpenCV reads; portrait captures are turned to landscape, then resized).
    background: str = text("procedural", path=True)
    # Brightness factor and per-channel gains on the no-contact image (1 = as captured or built): what the optics
    # randomisation draws to vary the sensor's brightness and tint per episode (choice: identity by default).
    background_brightness: float = number(1.0, 0.0, 4.0)
    background_color_gains_rgb: tuple[float, float, float] = vector((1.0, 1.0, 1.0), 3, 0.0, 4.0)
    # A calibrated sensor by name (a profile written by `vt-gym calibrate-digit`, vt_gym.tactile.profiles): its
    # values are the defaults of every other field; fields given explicitly win. None: no profile.
    profile: str | None = text(None)

    def __post_init__(self) -> None:
        super().__post_init__()
        n = len(self.light_angles_deg)
        for name in ("light_intensities", "light_colors_rgb"):
            if len(getattr(self, name)) != n:
                raise ValueError(f"{self.flat_name(name)} must hold one entry per light ({n} in "
                                 f"{self.flat_name('light_angles_deg')}), "
                                 f"got {getattr(self, name)!r}")
        self._check_background()
        if self.profile is not None:
            from vt_gym.tactile.profiles import find_profile

            find_profile(self.profile, self.flat_name("profile"))  # an unknown name fails here, at make time
        if self.gel_smoothing_sigma_m > self.sensing_width_m / 4:
            raise ValueError(
                f"{self.flat_name('gel_smoothing_sigma_m')} must be at most sensing_width_m / 4 = "
                f"{self.sensing_width_m / 4:g} m, got {self.gel_smoothing_sigma_m:g}"
            )

    def _check_background(self) -> None:
        """``background`` is one of BACKGROUND_NAMES or the path of an existing file (stored as a string)."""
        value = os.fspath(self.background)
        object.__setattr__(self, "background", value)
        if value not in BACKGROUND_NAMES and not os.path.isfile(value):
            raise ValueError(f"{self.flat_name('background')} must be one of {list(BACKGROUND_NAMES)} or the path of "
                             f"an image file, got {value!r} (no such file)")

    @classmethod
    def allowed_keys(cls) -> tuple[str, ...]:
        """Names of every parameter, in declaration order."""
        return tuple(f.name for f in fields(cls))

    @classmethod
    def create(cls, **overrides: Any) -> DigitConfig:
        """Defaults with ``overrides`` applied (lists from JSON/YAML become tuples); unknown keys raise TypeError
        listing the allowed ones. With ``profile``, the profile's values replace the defaults first."""
        allowed = cls.allowed_keys()
        unknown = sorted(set(overrides) - set(allowed))
        if unknown:
            raise TypeError(f"unknown DIGIT config key(s) {unknown}; allowed keys: {', '.join(allowed)}")
        if isinstance(overrides.get("profile"), str):  # anything else: the field's own error below
            from vt_gym.tactile.profiles import load_profile

            overrides = {**load_profile(overrides["profile"], cls.flat_name("profile")), **overrides}
        return cls(**overrides)


# Image size of a simulated DIGIT: the real one streams 320x240 (QVGA, 60 fps) or 640x480 (VGA, 30 fps); 8 px is
# the least the fine sample grid needs, 2048 px a generous cap (vt_gym.tactile.sensor checks the same limits).
IMAGE_SIZE_MIN_PX, IMAGE_SIZE_MAX_PX = 8, 2048


@dataclass(frozen=True)
class TactileSpec(Params, prefix="tactile_"):
    """The env's two DIGITs: image size, on or off, and the sensor config, validated whether the sensors are on or
    not (so a bad ``tactile_width`` fails at gym.make, not at the first reset with tactile on)."""

    width: int = integer(320, IMAGE_SIZE_MIN_PX, IMAGE_SIZE_MAX_PX)
    height: int = integer(240, IMAGE_SIZE_MIN_PX, IMAGE_SIZE_MAX_PX)
    enabled: bool = boolean(True)
    digit: DigitConfig = field(default_factory=DigitConfig)

    @classmethod
    def create(cls, **values: Any) -> TactileSpec:
        """From the flat ``[tactile]`` table: ``width``, ``height``, ``enabled`` and any DigitConfig field."""
        own = {name: values.pop(name) for name in ("width", "height", "enabled") if name in values}
        return cls(**own, digit=DigitConfig.create(**values))

    def value(self, name: str) -> Any:
        """The validated value of a ``[tactile]`` key (own field or DigitConfig field)."""
        return getattr(self, name) if name in ("width", "height", "enabled") else getattr(self.digit, name)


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
