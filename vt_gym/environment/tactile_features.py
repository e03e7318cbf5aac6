"""What the paper's detector sees, as observation features for a learned policy (gym.make ``observation=...``).

A policy given the raw DIGIT frames must learn touch and slip detection from pixels; these features hand it the
paper's own signals (Sec. III-A, :class:`vt_gym.detection.ChangeDetector`, not reimplemented here), one value per
sensor [left, right]:

* ``tactile_touch_ratio``: ``mean(C_t)`` against the **no-contact reference**, the mean of ``reference_frames``
  frames rendered at reset with the gripper open and still (the controller's state 1). It rises when an object
  indents the gel: the controller's touch signal (state 2).
* ``tactile_slip_ratio``: ``mean(C_t)`` against the **holding reference**, the frame of the last control step in
  which the width target changed (and the reset frame). While the policy closes or opens it is retaken every step
  and reads 0; once the width target stays put it measures how the imprint moved since: the controller's slip
  signal (states 3-4, whose reference is likewise taken when the gripper stops closing). The first frames after a
  stop also show the gel settling as the fingers catch up with the target.
* ``tactile_touch``, ``tactile_slip``: 1.0 where ``touch_ratio >= tau_d``, and where the sensor touches and
  ``slip_ratio >= tau_d``; else 0.0.

``tau_n`` per sensor comes from ``noise_frames`` more frames at reset (:func:`vt_gym.detection.noise_threshold`);
noise-free images (``tactile_noise_std=0``) would give 0, where the paper's ``>=`` counts every pixel, so it is at
least half a grey level. The calibration renders consume the sensors' noise generators (seeded from the env's
``np_random``), so episodes stay deterministic; they are only rendered in the feature modes.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from gymnasium import spaces

from vt_gym.detection import ChangeDetector, noise_threshold, reference_image

FEATURE_KEYS = ("tactile_touch_ratio", "tactile_slip_ratio", "tactile_touch", "tactile_slip")
MIN_TAU_N = 0.5 / 255.0  # half a grey level: an unchanged pixel of a noise-free image never counts


def feature_spaces(n_sensors: int = 2) -> dict[str, spaces.Box]:
    """The features' Boxes: ratios and flags are fractions in [0, 1]."""
    return {key: spaces.Box(0.0, 1.0, shape=(n_sensors,), dtype=np.float32) for key in FEATURE_KEYS}


class TactileFeatures:
    """Two ChangeDetectors per sensor (touch: no-contact reference; slip: holding reference), one update per frame."""

    def __init__(self, tau_d: float, reference_frames: int, noise_frames: int) -> None:
        self.tau_d = float(tau_d)
        self.reference_frames = int(reference_frames)
        self.noise_frames = int(noise_frames)
        self._touch: list[ChangeDetector] = []
        self._slip: list[ChangeDetector] = []

    @property
    def calibration_frames(self) -> int:
        """Frames per sensor :meth:`calibrate` needs: the reference's, then tau_n's."""
        return self.reference_frames + self.noise_frames

    @property
    def tau_n(self) -> tuple[float, ...]:
        return tuple(d.tau_n for d in self._touch)

    def calibrate(self, frames: Sequence[Sequence[np.ndarray]]) -> None:
        """Per sensor, ``calibration_frames`` no-contact frames: the first ``reference_frames`` give R, the rest
        tau_n (separate frames, as the controller's states 0 and 1). Call once per episode, before :meth:`update`."""
        self._touch, self._slip = [], []
        for sensor_frames in frames:
            if len(sensor_frames) != self.calibration_frames:
                raise ValueError(f"expected {self.calibration_frames} calibration frames per sensor, "
                                 f"got {len(sensor_frames)}")
            reference = reference_image(sensor_frames[: self.reference_frames])
            tau_n = max(noise_threshold(sensor_frames[self.reference_frames:], reference), MIN_TAU_N)
            self._touch.append(ChangeDetector(reference, tau_n, self.tau_d))
            self._slip.append(ChangeDetector(reference, tau_n, self.tau_d))

    def update(self, frames: Sequence[np.ndarray], retake_holding_reference: bool) -> dict[str, np.ndarray]:
        """The features of this control step's frames; ``retake_holding_reference``: the width target changed this
        step (or the episode starts), so this frame becomes the slip detectors' reference."""
        if len(frames) != len(self._touch):
            raise RuntimeError("TactileFeatures.update before calibrate (or with another number of sensors)")
        touch_ratio, slip_ratio, touch_flags, slip_flags = [], [], [], []
        for frame, touch, slip in zip(frames, self._touch, self._slip):
            touched = touch.update(frame)  # the detector's own mean(C_t) >= tau_d
            if retake_holding_reference:
                slip.reset(frame)  # ratio 0 and the previous binary image cleared, as the controller's state 3
                slipped = False
            else:
                slipped = slip.update(frame)
            touch_ratio.append(touch.ratio)
            slip_ratio.append(slip.ratio)
            touch_flags.append(touched)
            slip_flags.append(touched and slipped)
        return {
            "tactile_touch_ratio": np.array(touch_ratio, np.float32),
            "tactile_slip_ratio": np.array(slip_ratio, np.float32),
            "tactile_touch": np.array(touch_flags, np.float32),
            "tactile_slip": np.array(slip_flags, np.float32),
        }
