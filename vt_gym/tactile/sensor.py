"""The simulated DIGIT: contact geometry (PyBullet) -> optics (NumPy/OpenCV) -> frame."""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from vt_gym.sim.client import BulletClient
from vt_gym.tactile.config import DigitConfig
from vt_gym.tactile.geometry import GelGeometry
from vt_gym.tactile.optics import DigitOptics, NoiseBank
from vt_gym.tactile.repeat_check import same_values

_MIN_SIZE_PX, _MAX_SIZE_PX = 8, 2048
# Optics are pure and read-only given (size, config): shared by sensors (the env builds two per reset).
_OPTICS_CACHE: dict[tuple[int, int, DigitConfig], DigitOptics] = {}
_OPTICS_CACHE_SIZE = 8
# OpenCV's thread pool hands each 0.2-MB frame operation to a second thread, and the hand-off costs more than it
# saves (bench, smooth connector with both DIGITs: real-time factor 12-14 with OpenCV's 2 threads, 14.6-15.1 with
# one); envs in parallel processes would also oversubscribe the cores. The first sensor therefore makes OpenCV
# single-threaded for the process, unless VT_GYM_OPENCV_THREADS names another count (0 = OpenCV's default).
OPENCV_THREADS_ENV = "VT_GYM_OPENCV_THREADS"
_opencv_threads_set = False


def _set_opencv_threads() -> None:
    global _opencv_threads_set
    if _opencv_threads_set:
        return
    _opencv_threads_set = True
    text = os.environ.get(OPENCV_THREADS_ENV, "1")
    try:
        threads = int(text)
    except ValueError:
        raise ValueError(f"{OPENCV_THREADS_ENV} must be an integer number of threads (0 = OpenCV's default), "
                         f"got {text!r}") from None
    if threads > 0:
        cv2.setNumThreads(threads)


class DepthImage:
    """A frame's full-size depth image, upsampled from its smoothed samples on first use, then shared (read-only).

    An env's observations use only the RGB image: upsampling the indentation to pixels and filling the HxW float
    image every frame (two passes over 0.3 MB at 320x240) would be spent on nothing there.
    """

    __slots__ = ("_shape", "_optics", "_samples", "_i0", "_j0", "_image")

    def __init__(self, shape: tuple[int, int], optics: DigitOptics | None = None, samples: np.ndarray | None = None,
                 i0: int = 0, j0: int = 0) -> None:
        """``optics`` None: no indentation anywhere."""
        self._shape, self._optics, self._samples, self._i0, self._j0 = shape, optics, samples, i0, j0
        self._image: np.ndarray | None = None

    def image(self) -> np.ndarray:
        if self._image is None:
            image = np.zeros(self._shape, np.float32)
            if self._optics is not None:
                block, r0, c0 = self._optics.depth_pixels(self._samples, self._i0, self._j0)
                h, w = block.shape
                image[r0:r0 + h, c0:c0 + w] = block
            image.setflags(write=False)
            self._image = image
        return self._image


@dataclass(frozen=True)
class TactileFrame:
    """One DIGIT frame: ``rgb`` uint8 HxWx3, ``depth`` float32 HxW gel indentation (m, 0 without contact).

    ``depth`` is read-only: frames that repeat an indentation share it (copy it to modify it).
    """

    rgb: np.ndarray
    depth_image: DepthImage
    contact: bool
    bodies: tuple[int, ...] = ()

    @property
    def depth(self) -> np.ndarray:
        return self.depth_image.image()


def _check_size(width: int, height: int) -> None:
    for name, value in (("width", width), ("height", height)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not (
            _MIN_SIZE_PX <= value <= _MAX_SIZE_PX
        ):
            raise ValueError(f"{name} must be an integer number of pixels in [{_MIN_SIZE_PX}, {_MAX_SIZE_PX}], "
                             f"got {value!r}")


class DigitSensor:
    """A DIGIT whose gel is the frame of link ``link`` of ``body`` (-1: base frame).

    Gel frame: origin at the centre of the gel surface, +z its outward normal; image columns run along +x, rows
    along +y (the camera looks along +z from inside the sensor). ``config`` keys are the fields of
    :class:`DigitConfig`; :meth:`from_config` takes a DigitConfig already built (the env's, validated at make time).
    The noise comes only from the sensor's own generator (``seed`` or :meth:`reseed`). ``contact_link``: the link
    whose contact forces the gel feels, with ``gel_model="elastic_layer"`` only (see ``GelGeometry``; the env passes
    the robot's pad links).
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
        contact_link: int | None = None,
        **config: Any,
    ):
        _check_size(width, height)
        self._build(client, body, link, width, height, seed, DigitConfig.create(**config), contact_link)

    @classmethod
    def from_config(
        cls,
        client: BulletClient,
        body: int,
        link: int = -1,
        *,
        config: DigitConfig,
        width: int = 320,
        height: int = 240,
        seed: int | np.random.Generator | None = None,
        contact_link: int | None = None,
    ) -> DigitSensor:
        """The same sensor as ``DigitSensor(client, body, link, ..., **fields of config)``, from a ready DigitConfig
        (nothing converted or validated twice)."""
        if not isinstance(config, DigitConfig):
            raise TypeError(f"config must be a DigitConfig, got {type(config).__name__}")
        _check_size(width, height)
        sensor = cls.__new__(cls)
        sensor._build(client, body, link, width, height, seed, config, contact_link)
        return sensor

    def _build(self, client: BulletClient, body: int, link: int, width: int, height: int,
               seed: int | np.random.Generator | None, config: DigitConfig, contact_link: int | None) -> None:
        self.config = config
        _set_opencv_threads()
        self.client = client
        self.body = int(body)
        self.link = int(link)
        self.width = int(width)
        self.height = int(height)
        self.geometry = GelGeometry(client, self.body, self.link, self.width, self.height, self.config,
                                    contact_link=contact_link)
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
        # (patch origin, patch depth, shaded imprint (optics.Shaded), depth image) of the last contact frame
        self._last_clean: tuple | None = None
        # all zero (built once, on first use, and shared by every frame without contact)
        self._no_depth = DepthImage((self.height, self.width))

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

    def restart(self, seed: int | np.random.Generator | None, *, same_bodies: bool = False) -> None:
        """Start a new episode as a sensor built now with this seed would: noise from ``seed``, no pose cached.

        An env keeps its two sensors across resets (the robot persists) instead of building them again: validating
        the config and assembling the geometry cost about 1 ms per sensor. Height fields and last imprints are
        dropped, since they depend on the poses they were measured at and a fresh sensor's frames must be
        reproduced exactly. ``same_bodies``: the world holds the same bodies as before (a restored snapshot), so
        what was read of their shapes still holds and is kept.
        """
        self.reseed(seed)
        if same_bodies:
            self.geometry.forget_poses()
        else:
            self.clear_cache()
        self.last_contact = False
        self.last_frame = None
        self._last_clean = None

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
            depth = self._no_depth
            bodies: tuple[int, ...] = ()
            self._last_clean = None
            rgb = self.noise.apply(self.optics.background_signed)
        else:
            bodies = patch.bodies
            last = self._last_clean
            if (
                last is not None
                and last[0] == (patch.i0, patch.j0)
                and last[1].shape == patch.depth.shape
                and (same_values(last[1], patch.depth) if patch.depth.ndim == 2
                     else np.array_equal(last[1], patch.depth))
            ):
                shaded, depth = last[2], last[3]  # the same indentation: only the noise is new
            else:
                smooth = self.optics.smooth(patch.depth)
                shaded = self.optics.shade(smooth, patch.i0, patch.j0)
                # shared by the frames that repeat this indentation
                depth = DepthImage((self.height, self.width), self.optics, smooth, patch.i0, patch.j0)
                self._last_clean = ((patch.i0, patch.j0), patch.depth, shaded, depth)
            rgb = self.optics.frame(shaded, self.noise)  # the background, the imprint and the noise in one pass
        self.last_contact = patch is not None
        self.last_frame = TactileFrame(rgb=rgb, depth_image=depth, contact=self.last_contact, bodies=bodies)
        return self.last_frame


def _as_generator(seed: int | np.random.Generator | None) -> np.random.Generator:
    if isinstance(seed, np.random.Generator):
        return seed
    if seed is None or (isinstance(seed, (int, np.integer)) and not isinstance(seed, bool)):
        return np.random.default_rng(seed)
    raise TypeError(f"seed must be None, an int or a numpy.random.Generator, got {type(seed).__name__}")
