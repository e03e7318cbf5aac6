"""The simulated DIGIT: contact geometry (PyBullet) -> optics (NumPy/OpenCV) -> frame."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from pybullet_utils.bullet_client import BulletClient

from vt_gym.tactile.config import DigitConfig
from vt_gym.tactile.geometry import GelGeometry
from vt_gym.tactile.optics import DigitOptics, NoiseBank

_MIN_SIZE_PX, _MAX_SIZE_PX = 8, 2048
# Optics are pure and read-only given (size, config): shared by sensors (the env builds two per reset).
_OPTICS_CACHE: dict[tuple[int, int, DigitConfig], DigitOptics] = {}
_OPTICS_CACHE_SIZE = 8


@dataclass(frozen=True)
class TactileFrame:
    """One DIGIT frame: ``rgb`` uint8 HxWx3, ``depth`` float32 HxW gel indentation (m, 0 without contact).

    ``depth`` is read-only: frames that repeat an indentation share it (copy it to modify it).
    """

    rgb: np.ndarray
    depth: np.ndarray
    contact: bool
    bodies: tuple[int, ...] = ()


class DigitSensor:
    """A DIGIT whose gel is the frame of link ``link`` of ``body`` (-1: base frame).

    Gel frame: origin at the centre of the gel surface, +z its outward normal; image columns run along +x, rows
    along +y (the camera looks along +z from inside the sensor). ``config`` keys are the fields of
    :class:`DigitConfig`. The noise comes only from the sensor's own generator (``seed`` or :meth:`reseed`).
    """

    def __init__(
        self,
        client: BulletClient,
        body: int,
        link: int = -1,
        *,
        width: int = 320,
        height: int = 240,
        seed: int | np.random.Generator | None = None,
        **config: Any,
    ):
        for name, value in (("width", width), ("height", height)):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not (
                _MIN_SIZE_PX <= value <= _MAX_SIZE_PX
            ):
                raise ValueError(f"{name} must be an integer number of pixels in [{_MIN_SIZE_PX}, {_MAX_SIZE_PX}], "
                                 f"got {value!r}")
        self.config = DigitConfig.create(**config)
        self.client = client
        self.body = int(body)
        self.link = int(link)
        self.width = int(width)
        self.height = int(height)
        self.geometry = GelGeometry(client, self.body, self.link, self.width, self.height, self.config)
        key = (self.width, self.height, self.config)
        optics = _OPTICS_CACHE.get(key)
        if optics is None:
            optics = DigitOptics(self.geometry.grid, self.config)
            if len(_OPTICS_CACHE) >= _OPTICS_CACHE_SIZE:
                _OPTICS_CACHE.pop(next(iter(_OPTICS_CACHE)))
            _OPTICS_CACHE[key] = optics
        self.optics = optics
        self.noise = NoiseBank(self.width, self.height, self.config, _as_generator(seed))
        self.last_contact = False
        self.last_frame: TactileFrame | None = None
        # (patch origin, patch depth, noise-free image, depth image) of the last contact frame rendered
        self._last_clean: tuple | None = None
        self._no_depth = np.zeros((self.height, self.width), np.float32)
        self._no_depth.setflags(write=False)

    @property
    def background(self) -> np.ndarray:
        """The noise-free no-contact image (read-only uint8 HxWx3)."""
        return self.optics.background

    @property
    def rng(self) -> np.random.Generator:
        return self.noise.rng

    def reseed(self, seed_or_generator: int | np.random.Generator | None) -> None:
        """Draw the noise from this seed or generator from now on (e.g. the env's ``np_random``)."""
        self.noise.reseed(_as_generator(seed_or_generator))

    def pixel_of(self, x_m: float, y_m: float) -> tuple[float, float]:
        """Image (column, row) of the gel-frame point (x_m, y_m)."""
        u = (x_m / self.config.sensing_width_m + 0.5) * self.width - 0.5
        v = (y_m / self.config.sensing_height_m + 0.5) * self.height - 0.5
        return u, v

    def gel_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """World origin and rotation matrix of the gel frame now."""
        return self.geometry.pose()

    def clear_cache(self) -> None:
        """Forget cached per-body data (after resetSimulation or when body ids are reused)."""
        self.geometry.clear_cache()

    def render(self) -> TactileFrame:
        """Measure the contact now and return the frame; updates ``last_contact`` and ``last_frame``."""
        patch = self.geometry.compute()
        if patch is None:
            base, depth = self.optics.background, self._no_depth
            bodies: tuple[int, ...] = ()
            self._last_clean = None
        else:
            bodies = patch.bodies
            last = self._last_clean
            if (
                last is not None
                and last[0] == (patch.i0, patch.j0)
                and last[1].shape == patch.depth.shape
                and np.array_equal(last[1], patch.depth)
            ):
                base, depth = last[2], last[3]  # the same indentation: only the noise is new
            else:
                depth = np.zeros((self.height, self.width), np.float32)
                smooth = self.optics.smooth(patch.depth)
                base, block, r0, c0 = self.optics.render(smooth, patch.i0, patch.j0)
                depth[r0:r0 + block.shape[0], c0:c0 + block.shape[1]] = block
                depth.setflags(write=False)  # shared by the frames that repeat this indentation
                self._last_clean = ((patch.i0, patch.j0), patch.depth, base, depth)
        rgb = self.noise.apply(base)
        self.last_contact = patch is not None
        self.last_frame = TactileFrame(rgb=rgb, depth=depth, contact=self.last_contact, bodies=bodies)
        return self.last_frame


def _as_generator(seed: int | np.random.Generator | None) -> np.random.Generator:
    if isinstance(seed, np.random.Generator):
        return seed
    if seed is None or (isinstance(seed, (int, np.integer)) and not isinstance(seed, bool)):
        return np.random.default_rng(seed)
    raise TypeError(f"seed must be None, an int or a numpy.random.Generator, got {type(seed).__name__}")
