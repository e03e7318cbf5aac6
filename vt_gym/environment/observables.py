"""Observations as declared observables (dm_control composer's model): each has its spaces, its reading, its reset.

The env's observation is the union of its observables' keys, in their order (:class:`Observables`). Each control
step the DIGITs render once (their frames consume the sensors' noise generators, whether an observable shows them
or not) and every observable reads what it needs from one :class:`Reading`:

* :class:`TactileImages`: ``tactile_left``/``tactile_right``, uint8 HxWx3 (``observation="images"``, the default,
  or ``"both"``);
* :class:`TactileFeatureObservable`: the paper's detector signals per sensor (``observation="features"`` or
  ``"both"``; vt_gym.environment.tactile_features), calibrated at its reset;
* :func:`proprioception`: ``gripper_width`` (measured gel-to-gel distance, m), ``gripper_width_target`` (m),
  ``ee_position`` (m, world), ``ee_force`` (N, the external force the hand's Cartesian impedance holds against,
  clipped to +-1000 N);
* :class:`MotionDirection`, opt-in (``observe_motion=True``): ``motion_direction``, the task's motion direction
  (vt_gym.specs.task_motion), what the paper's controller is told.

The default observation (images and proprioception) is what it always was: same keys, order, dtypes and values.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from gymnasium import spaces

from vt_gym.environment.tactile_features import TactileFeatures, feature_spaces
from vt_gym.sim.robot import MAX_WIDTH_M
from vt_gym.specs.task_motion import MOTION_DIRECTION_KEY

if TYPE_CHECKING:
    from vt_gym.environment.task import Task
    from vt_gym.sim.scene import Scene
    from vt_gym.specs.task_spec import ObservationSpec

__all__ = ["MotionDirection", "Observable", "Observables", "Reading", "SceneValue", "TactileFeatureObservable",
           "TactileImages", "make_observables", "proprioception"]

EE_FORCE_LIMIT_N = 1000.0  # the ee_force Box: far beyond the Panda's 70 N grasps and its impedance's pulls
SIDES = ("left", "right")


@dataclass(frozen=True)
class Reading:
    """What every observable reads at one control step: the scene, this step's DIGIT frames (left, right; rendered
    once and shared; empty without DIGITs) and the task."""

    scene: Scene
    frames: Sequence[np.ndarray]
    task: Task


class Observable:
    """One part of the observation: its keys with their spaces, its reading each step, its reset per episode."""

    def spaces(self) -> dict[str, spaces.Space]:
        raise NotImplementedError

    def reset(self, sensors: Sequence[Any]) -> None:
        """A new episode, its DIGITs ready (at the pre-grasp pose, gripper open), before its first reading."""

    def read(self, reading: Reading) -> dict[str, np.ndarray]:
        raise NotImplementedError


class TactileImages(Observable):
    """The two DIGIT frames, uint8 HxWx3, as rendered."""

    def __init__(self, width: int, height: int) -> None:
        self.width, self.height = int(width), int(height)

    def spaces(self) -> dict[str, spaces.Space]:
        return {f"tactile_{side}": spaces.Box(0, 255, shape=(self.height, self.width, 3), dtype=np.uint8)
                for side in SIDES}

    def read(self, reading: Reading) -> dict[str, np.ndarray]:
        return {f"tactile_{side}": frame for side, frame in zip(SIDES, reading.frames)}


class TactileFeatureObservable(Observable):
    """The paper's detector signals (vt_gym.environment.tactile_features.TactileFeatures); its reset calibrates them
    on no-contact frames rendered there, the first frame after it is the holding reference."""

    def __init__(self, tau_d: float, reference_frames: int, noise_frames: int) -> None:
        self.features = TactileFeatures(tau_d, reference_frames, noise_frames)
        self._width_target_m: float | None = None

    def spaces(self) -> dict[str, spaces.Space]:
        return dict(feature_spaces(2))

    def reset(self, sensors: Sequence[Any]) -> None:
        # the gripper is open and still at the pre-grasp pose: the no-contact frames of the detector's calibration
        n = self.features.calibration_frames
        self.features.calibrate([[sensor.render().rgb for _ in range(n)] for sensor in sensors])
        self._width_target_m = None  # None: the first frame is the holding reference

    def read(self, reading: Reading) -> dict[str, np.ndarray]:
        target = reading.scene.robot.width_target_m
        out = self.features.update(reading.frames, target != self._width_target_m)
        self._width_target_m = target
        return out


class SceneValue(Observable):
    """One key read from the scene (a proprioceptive value), as composer's Generic observable."""

    def __init__(self, key: str, space: spaces.Box, read: Callable[[Scene], np.ndarray]) -> None:
        self.key, self.space, self._read = key, space, read

    def spaces(self) -> dict[str, spaces.Space]:
        return {self.key: self.space}

    def read(self, reading: Reading) -> dict[str, np.ndarray]:
        return {self.key: self._read(reading.scene)}


def proprioception(width_target_low_m: float = 0.0) -> list[Observable]:
    """The gripper's measured and commanded width, the end-effector position and force.

    ``width_target_low_m``: the narrowest width command (0 for a move; a grasp's command goes below, to where its
    force reaches the limit: vt_gym.sim.franka_hand).
    """
    def width(low: float = 0.0) -> spaces.Box:
        return spaces.Box(low, MAX_WIDTH_M, shape=(1,), dtype=np.float32)

    return [
        SceneValue("gripper_width", width(), lambda scene: np.array([scene.width_m], dtype=np.float32)),
        SceneValue("gripper_width_target", width(width_target_low_m),
                   lambda scene: np.array([scene.robot.width_target_m], dtype=np.float32)),
        SceneValue("ee_position", spaces.Box(-2.0, 2.0, shape=(3,), dtype=np.float32),
                   lambda scene: np.array(scene.ee_position_m, dtype=np.float32)),
        SceneValue("ee_force", spaces.Box(-EE_FORCE_LIMIT_N, EE_FORCE_LIMIT_N, shape=(3,), dtype=np.float32),
                   lambda scene: np.minimum(np.maximum(scene.ee_force_n, -EE_FORCE_LIMIT_N),
                                            EE_FORCE_LIMIT_N).astype(np.float32)),
    ]


class MotionDirection(Observable):
    """The task's motion direction (unit, world): the current subtask's (``Task.motion``; the bunch: the berry's
    pull), as the paper's controller is told it."""

    def spaces(self) -> dict[str, spaces.Space]:
        return {MOTION_DIRECTION_KEY: spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)}

    def read(self, reading: Reading) -> dict[str, np.ndarray]:
        return {MOTION_DIRECTION_KEY: np.array(reading.task.motion.direction, dtype=np.float32)}


class Observables:
    """The env's observation: its observables' keys in their order; renders the DIGITs once per reading."""

    def __init__(self, observables: Sequence[Observable]) -> None:
        self.observables = list(observables)
        keys = [key for o in self.observables for key in o.spaces()]
        if len(set(keys)) != len(keys):
            raise ValueError(f"two observables declare the same key: {keys}")

    def spaces(self) -> dict[str, spaces.Space]:
        out: dict[str, spaces.Space] = {}
        for observable in self.observables:
            out.update(observable.spaces())
        return out

    def reset(self, sensors: Sequence[Any]) -> None:
        for observable in self.observables:
            observable.reset(sensors)

    def read(self, scene: Scene, sensors: Sequence[Any], task: Task) -> dict[str, np.ndarray]:
        reading = Reading(scene, [sensor.render().rgb for sensor in sensors], task)
        obs: dict[str, np.ndarray] = {}
        for observable in self.observables:
            obs.update(observable.read(reading))
        return obs


def make_observables(spec: ObservationSpec, tactile_enabled: bool, width: int, height: int,
                     width_target_low_m: float = 0.0) -> Observables:
    """The observables a task spec's ``[observation]`` (and gym.make's ``observation``, ``observe_motion``) asks for;
    ``width_target_low_m``: the gripper's narrowest width command (``proprioception``)."""
    parts: list[Observable] = []
    if tactile_enabled and spec.mode != "features":
        parts.append(TactileImages(width, height))
    if spec.mode != "images":
        parts.append(TactileFeatureObservable(spec.tau_d, spec.reference_frames, spec.noise_frames))
    parts.extend(proprioception(width_target_low_m))
    if spec.motion:
        parts.append(MotionDirection())
    return Observables(parts)
