"""The paper's manipulation algorithm (Welle, Lippi et al., Fig. 3) as an SB3-style policy.

States (:class:`ControllerState`), one tactile frame per control step:

0. CALIBRATE_NOISE - hold still, gripper open: N frames give a calibration reference,
   the next K frames give ``tau_n`` per sensor (:func:`vt_gym.detection.noise_threshold`).
   The paper calibrates "before each experiment"; we do it at the start of every episode.
1. REFERENCE - N frames give the no-contact reference ``R`` per sensor;
   ``tau_d = k_s * tau_d_ini`` with ``k_s = 1``.
2. CLOSE - close at ``closing_speed_m_s`` with touch detection. A sensor that has detected
   touch stays touched; keep closing until BOTH have. The width at touch is the observed
   ``gripper_width`` at that frame. The stop takes ``touch_stop_latency_s`` to act (the fingers
   keep closing that long; 0 by default, an instant stop).
3. REFERENCE_HOLD - hold still; N frames give the holding reference; the detectors restart
   (previous binary image cleared) with the current ``tau_d``.
4. MANIPULATE - move along the task's direction at its speed, slip detection on both sensors.
5. REVERSE - after a slip by EITHER sensor, move back to where this manipulation segment
   started (skipped when the task has ``reverse_on_slip = False``, e.g. transport).
6. TIGHTEN - the real gripper's move(): hold still for ``gripper_command_latency_s`` (the Franka Hand's command
   latency), then lower the width target by ``tighten_step_m`` at ``tighten_speed_m_s`` (within the per-step limit
   ``max_width_step_m``).
7. GAIN - ``k_s *= threshold_gain``; ``tau_d = min(k_s * tau_d_ini, tau_d_max)``; back to 3.

States 0-4 consume the frame they read and act on it; a change they decide takes effect
from the next frame. States 5-7 need no frame: when they are done (or skipped) they hand
over within the same control step. Each :attr:`PaperController.state_log` entry is the
index of the first frame the new state handles, so several entries can share an index.

One departure, bounded by a parameter: the paper's Table I reports 11 slips on the rough connector, but its doubling
``tau_d = 0.01 * 2**n`` passes 1 after 7 slips, where a change ratio (at most 1) can never reach it, so the algorithm
as written cannot detect its own 11. The threshold is therefore bounded, ``tau_d = min(k_s * tau_d_ini, tau_d_max)``,
with ``tau_d_max = 0.32`` (baselines/paper_controller.toml says why); ``tau_d_max = inf`` is the literal algorithm.
"""

from __future__ import annotations

import inspect
import math
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, fields, replace
from enum import IntEnum
from pathlib import Path
from typing import Any

import numpy as np

from vt_gym.detection import ChangeDetector, noise_threshold, reference_image
from vt_gym.validation.params import REQUIRED, Params, boolean, integer, number, vector

try:
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib

__all__ = ["ControllerState", "PaperController", "load_defaults", "task_exceptions"]

SENSOR_KEYS: tuple[str, ...] = ("tactile_left", "tactile_right")
_WIDTH_KEY, _EE_KEY = "gripper_width", "ee_position"
MAX_SETTLE_FRAMES = 60  # never wait more than 1 s (at 60 Hz) for the gripper to come to rest


class ControllerState(IntEnum):
    """States of the paper's Fig. 3 (0 is our per-episode noise calibration)."""

    CALIBRATE_NOISE = 0
    REFERENCE = 1
    CLOSE = 2
    REFERENCE_HOLD = 3
    MANIPULATE = 4
    REVERSE = 5
    TIGHTEN = 6
    GAIN = 7


TASKS_TABLE = "tasks"  # [tasks."<env id>"]: a task's exceptions to the defaults, each with its reason


def _controller_file(path: str | Path | None) -> Path:
    if path is None:
        from vt_gym.assets import asset_path

        return asset_path("baselines", "paper_controller.toml")
    return Path(path)


def _read_controller_file(path: str | Path | None) -> tuple[Path, dict[str, Any], dict[str, dict[str, Any]]]:
    """(path, the defaults, the per-task tables) of a controller file, as written (not validated)."""
    path = _controller_file(path)
    with path.open("rb") as fh:
        data = tomllib.load(fh)
    tasks = data.pop(TASKS_TABLE, {})
    return path, data, tasks


def _check_names(table: dict[str, Any], where: str) -> None:
    allowed = PaperController.parameter_names()
    unknown = sorted(set(table) - set(allowed))
    if unknown:
        raise ValueError(f"{where}: unknown key(s) {unknown}; allowed: {allowed}")


def _load_controller_file(path: str | Path | None) -> tuple[dict[str, Any], dict[str, dict[str, Any]]]:
    """(the defaults, the per-task tables) of a controller file, read once, every table's names checked."""
    path, data, tasks = _read_controller_file(path)
    _check_names(data, str(path))
    for task_id, table in tasks.items():
        _check_names(table, f'{path} [{TASKS_TABLE}."{task_id}"]')
    return data, tasks


def load_defaults(path: str | Path | None = None) -> dict[str, Any]:
    """Read controller defaults; baselines/paper_controller.toml unless ``path`` is given.

    Keeping them in one TOML file (not in code) makes the paper's numbers one source of truth: the constructor's
    defaults are read from it too. Its per-task tables are checked here as well (their values where they are used).
    """
    return _load_controller_file(path)[0]


def task_exceptions(task_id: str | None, path: str | Path | None = None) -> dict[str, Any]:
    """A task's exceptions to the defaults, the ``[tasks."<env id>"]`` table of the controller file ({} if none)."""
    tasks = _load_controller_file(path)[1]  # the whole file's names checked, whichever task asks
    return dict(tasks.get(task_id, {})) if task_id is not None else {}


# The constructor's defaults: the TOML's values, the one place they are written.
_DEFAULTS: dict[str, Any] = _read_controller_file(None)[1]


@dataclass(frozen=True)
class ControllerParams(Params):
    """PaperController's parameters with their allowed values (vt_gym.validation.params); no defaults here: the
    constructor's are baselines/paper_controller.toml's. The frame counts refuse even a whole float such as 10.0, as
    they always did.

    Ranges: per-step limits of at least 1 um (the commands are fractions of them) and at most a Franka Hand stroke
    (80 mm, datasheet); speeds up to the Panda's 1.7 m/s Cartesian limit (datasheet), of which a request beyond the
    per-step limit is scaled down; the tightening step within the stroke; tolerances up to 10 cm (reverse) and 1 cm
    (settle), generous beside the paper's 1 mm steps.
    """

    control_dt: float = number(REQUIRED, 1e-4, 1.0)
    max_ee_step_m: float = number(REQUIRED, 1e-6, 0.08)
    max_width_step_m: float = number(REQUIRED, 1e-6, 0.08)
    motion_direction: tuple[float, float, float] = vector(REQUIRED, 3, unit=True)  # the speed alone sets the pace
    motion_speed_m_s: float = number(REQUIRED, 0.0, 1.7, low_open=True)
    reverse_on_slip: bool = boolean(REQUIRED)
    tau_d_ini: float = number(REQUIRED, 0.0, 1.0, low_open=True)  # a fraction of changed pixels
    noise_frames: int = integer(REQUIRED, 1, whole_floats=False)
    reference_frames: int = integer(REQUIRED, 1, whole_floats=False)
    closing_speed_m_s: float = number(REQUIRED, 0.0, 1.7, low_open=True)
    tighten_step_m: float = number(REQUIRED, 0.0, 0.08)
    threshold_gain: float = number(REQUIRED, 0.0, 100.0, low_open=True)  # the paper's 2 doubles tau_d per slip
    tau_d_max: float = number(REQUIRED, 0.0, low_open=True, allow_inf=True)  # inf: the paper's doubling unbounded
    reverse_tolerance_m: float = number(REQUIRED, 0.0, 0.1, low_open=True)
    settle_frames: int = integer(REQUIRED, 0, whole_floats=False)
    settle_tolerance_m: float = number(REQUIRED, 0.0, 0.01, low_open=True)
    tighten_speed_m_s: float = number(REQUIRED, 1e-6, 1.7)  # at least 1 um/s, as the per-step limits
    gripper_command_latency_s: float = number(REQUIRED, 0.0, 10.0)  # 0: the move starts at once
    touch_stop_latency_s: float = number(REQUIRED, 0.0, 10.0)  # 0: the fingers stop at the touch's frame


def _scale_to_limit(action: np.ndarray) -> np.ndarray:
    """Scale a command down to the [-1, 1] box keeping its direction."""
    peak = float(np.max(np.abs(action)))
    return action / peak if peak > 1.0 else action


class PaperController:
    """Rule-based touch/slip-reactive controller following SB3's ``predict`` protocol.

    Action ``Box(-1, 1, (4,))``: end-effector displacement (x, y, z) in units of
    ``max_ee_step_m`` and gripper width-target change in units of ``max_width_step_m``.
    Reads the observation keys ``tactile_left``, ``tactile_right`` (uint8 HxWx3),
    ``gripper_width`` (m) and ``ee_position`` (m, world). Call :meth:`reset`, or pass
    ``episode_start=True`` to :meth:`predict`, at the start of every episode.
    """

    def __init__(
        self,
        *,
        control_dt: float,
        max_ee_step_m: float,
        max_width_step_m: float,
        motion_direction: Sequence[float],
        motion_speed_m_s: float,
        reverse_on_slip: bool = True,
        tau_d_ini: float = _DEFAULTS["tau_d_ini"],
        noise_frames: int = _DEFAULTS["noise_frames"],
        reference_frames: int = _DEFAULTS["reference_frames"],
        closing_speed_m_s: float = _DEFAULTS["closing_speed_m_s"],
        tighten_step_m: float = _DEFAULTS["tighten_step_m"],
        threshold_gain: float = _DEFAULTS["threshold_gain"],
        tau_d_max: float = _DEFAULTS["tau_d_max"],
        reverse_tolerance_m: float = _DEFAULTS["reverse_tolerance_m"],
        settle_frames: int = _DEFAULTS["settle_frames"],
        settle_tolerance_m: float = _DEFAULTS["settle_tolerance_m"],
        tighten_speed_m_s: float = _DEFAULTS["tighten_speed_m_s"],
        gripper_command_latency_s: float = _DEFAULTS["gripper_command_latency_s"],
        touch_stop_latency_s: float = _DEFAULTS["touch_stop_latency_s"],
        sensor_keys: Sequence[str] = SENSOR_KEYS,
    ) -> None:
        self.params = ControllerParams(
            control_dt=control_dt, max_ee_step_m=max_ee_step_m, max_width_step_m=max_width_step_m,
            motion_direction=motion_direction, motion_speed_m_s=motion_speed_m_s, reverse_on_slip=reverse_on_slip,
            tau_d_ini=tau_d_ini, noise_frames=noise_frames, reference_frames=reference_frames,
            closing_speed_m_s=closing_speed_m_s, tighten_step_m=tighten_step_m, threshold_gain=threshold_gain,
            tau_d_max=tau_d_max, reverse_tolerance_m=reverse_tolerance_m, settle_frames=settle_frames,
            settle_tolerance_m=settle_tolerance_m, tighten_speed_m_s=tighten_speed_m_s,
            gripper_command_latency_s=gripper_command_latency_s, touch_stop_latency_s=touch_stop_latency_s,
        )
        for f in fields(self.params):
            setattr(self, f.name, getattr(self.params, f.name))
        self.motion_direction = np.asarray(self.params.motion_direction)
        self.sensor_keys = tuple(sensor_keys)
        if not self.sensor_keys or not all(
            isinstance(k, str) for k in self.sensor_keys
        ):
            raise ValueError(
                f"sensor_keys must be non-empty strings, got {sensor_keys!r}"
            )

        # Per-step commands, computed once. A request beyond the per-step limit is scaled
        # to the limit (direction kept), with one warning here rather than one per step.
        step_m = self.motion_speed_m_s * self.control_dt
        self._motion_action = self._limited(
            self.motion_direction * step_m / self.max_ee_step_m,
            "motion_speed_m_s * control_dt exceeds max_ee_step_m",
        )
        self._close_action = -float(
            self._limited(
                np.array(
                    [self.closing_speed_m_s * self.control_dt / self.max_width_step_m]
                ),
                "closing_speed_m_s * control_dt exceeds max_width_step_m",
            )[0]
        )
        # Tightening (state 6) as the real gripper's move(): first the command latency (frames of holding still),
        # then the step at tighten_speed_m_s, which the per-step limit may slow further.
        self._latency_steps = round(self.gripper_command_latency_s / self.control_dt)
        # After both touches the fingers keep closing this many frames, until the stop acts.
        self._stop_steps = round(self.touch_stop_latency_s / self.control_dt)
        tighten_step_per_frame_m = min(self.tighten_speed_m_s * self.control_dt, self.max_width_step_m)
        self._tighten_steps = math.ceil(self.tighten_step_m / tighten_step_per_frame_m - 1e-9)
        self._tighten_action = (
            -self.tighten_step_m / self._tighten_steps / self.max_width_step_m
            if self._tighten_steps
            else 0.0
        )
        self._handlers: dict[
            ControllerState, Callable[[Mapping[str, Any]], np.ndarray | None]
        ] = {
            ControllerState.CALIBRATE_NOISE: self._calibrate_noise,
            ControllerState.REFERENCE: self._reference,
            ControllerState.CLOSE: self._close,
            ControllerState.REFERENCE_HOLD: self._reference_hold,
            ControllerState.MANIPULATE: self._manipulate,
            ControllerState.REVERSE: self._reverse,
            ControllerState.TIGHTEN: self._tighten,
            ControllerState.GAIN: self._gain,
        }
        self.reset()

    # -- construction helpers -------------------------------------------------------------
    @classmethod
    def parameter_names(cls) -> list[str]:
        """Constructor keywords: the keys allowed in the TOML and as from_env overrides."""
        return [p for p in inspect.signature(cls.__init__).parameters if p != "self"]

    @classmethod
    def from_env(cls, env: Any, **overrides: Any) -> PaperController:
        """Build for ``env``: step limits from ``env.unwrapped``, the motion from its declared ``task_motion``
        (vt_gym.specs.task_motion), the paper's parameters from baselines/paper_controller.toml, the task's
        exceptions (its ``[tasks."<env id>"]`` table there, each with its reason), then ``overrides``."""
        allowed = cls.parameter_names()
        unknown = sorted(set(overrides) - set(allowed))
        if unknown:
            raise TypeError(
                f"unknown PaperController parameter(s) {unknown}; allowed: {allowed}"
            )
        base = env.unwrapped
        try:
            task, motion = base.task, base.task_motion
            from_env = {
                "control_dt": float(base.control_dt),
                "max_ee_step_m": float(base.max_ee_step_m),
                "max_width_step_m": float(base.max_width_step_m),
                "motion_direction": tuple(float(x) for x in motion.direction),
                "motion_speed_m_s": float(motion.speed_m_s),
                "reverse_on_slip": bool(motion.reverse_on_slip),
            }
        except AttributeError as exc:
            raise AttributeError(
                "PaperController.from_env needs env.unwrapped.control_dt, max_ee_step_m, "
                f"max_width_step_m and task_motion (vt_gym.specs.task_motion.TaskMotion): {exc}"
            ) from exc
        defaults, tasks = _load_controller_file(None)
        task_id = getattr(getattr(task, "spec", None), "id", None)
        params = {**defaults, **tasks.get(task_id, {}), **from_env, **overrides}
        return cls(**params)

    @staticmethod
    def _limited(action: np.ndarray, what: str) -> np.ndarray:
        if float(np.max(np.abs(action))) > 1.0:
            warnings.warn(f"{what}: limited to the per-step maximum", stacklevel=3)
        return _scale_to_limit(action)

    # -- public state ---------------------------------------------------------------------
    def reset(self) -> None:
        """Forget the last episode, tau_n included (it is recalibrated every episode)."""
        n = len(self.sensor_keys)
        self._state = ControllerState.CALIBRATE_NOISE
        self.step_index = 0
        self.state_log: list[tuple[int, float, ControllerState]] = [
            (0, 0.0, self._state)
        ]
        self.slip_count = 0
        self.touch_width_m: float | None = None
        self.touch_time_s: float | None = None
        # Read-only records for scoring the detector (vt_gym.evaluation.detection_report); they change nothing here.
        self.touch_steps: list[int | None] = [None] * n  # per sensor: the frame index at which it detected touch
        self.slip_log: list[tuple[int, tuple[bool, ...]]] = []  # per slip: its frame index and which sensors fired
        self.k_s = 1.0
        self._tau_n: tuple[float, ...] | None = None
        self._calib_ref: list[np.ndarray] | None = None
        self._noise_sums = [0.0] * n
        self._noise_count = 0
        self._buffers: list[list[np.ndarray]] = [[] for _ in range(n)]
        self._detectors: list[ChangeDetector] = []
        self._touched = [False] * n
        self._segment_start: np.ndarray | None = None
        self._settle_waited, self._still_frames, self._last_width = 0, 0, None
        self._latency_left = 0
        self._tighten_left = 0
        self._stop_left = 0
        self._subtasks_started = 0

    def restart(self, motion_direction: Sequence[float] | None = None) -> None:
        """A subtask starts (the env's ``subtask_start`` event; :func:`vt_gym.policies.notify_subtask_start`).

        The first subtask of an episode starts the algorithm afresh, noise calibration included, at the pre-grasp
        pose (frames seen before it, e.g. during the bunch's scripted approach, are forgotten). A later one (the next
        berry of PickGrapeFromBunch-v0) keeps the sensors' ``tau_n`` (same sensors, calibrated once per episode) and
        starts again at state 1 with ``k_s = 1``; ``slip_count`` and ``state_log`` count over the whole episode.
        ``motion_direction``: the subtask's pull (``info["motion_direction"]``), if it has its own.
        """
        first = self._subtasks_started == 0
        if first:
            self.reset()
        self._subtasks_started += 1
        if motion_direction is not None:
            self._set_motion(motion_direction)
        if first:
            return
        self.touch_width_m = None
        self.touch_time_s = None
        self.touch_steps = [None] * len(self.sensor_keys)
        self.k_s = 1.0
        self._detectors = []
        self._touched = [False] * len(self.sensor_keys)
        self._segment_start = None
        self._goto(ControllerState.REFERENCE, this_frame=True)

    def _set_motion(self, motion_direction: Sequence[float]) -> None:
        self.params = replace(self.params, motion_direction=motion_direction)
        self.motion_direction = np.asarray(self.params.motion_direction)
        self._motion_action = _scale_to_limit(self.motion_direction * self.motion_speed_m_s * self.control_dt
                                              / self.max_ee_step_m)

    @property
    def state(self) -> ControllerState:
        """The state that will handle the next frame."""
        return self._state

    @property
    def tau_n(self) -> tuple[float, ...] | None:
        """Noise threshold per sensor (None until state 0 has finished)."""
        return self._tau_n

    @property
    def tau_d(self) -> float:
        """Current detection threshold ``min(k_s * tau_d_ini, tau_d_max)``."""
        return min(self.k_s * self.tau_d_ini, self.tau_d_max)

    @property
    def ratios(self) -> tuple[float, ...]:
        """Fraction of changed pixels per sensor at its last detector update (0.0 before)."""
        if not self._detectors:
            return (0.0,) * len(self.sensor_keys)
        return tuple(d.ratio for d in self._detectors)

    @property
    def references(self) -> tuple[np.ndarray, ...]:
        """The detectors' current reference images per sensor (read-only views; empty before state 1 has finished).

        The no-contact references from the end of state 1, the holding references from the end of each state 3: a
        detector run alongside the controller on the same frames (vt_gym.evaluation.detector_plugins) takes them at
        the same moments.
        """
        return tuple(d.reference for d in self._detectors)

    @property
    def segment_start(self) -> np.ndarray | None:
        """End-effector position where the current manipulation segment (state 4) began."""
        return None if self._segment_start is None else self._segment_start.copy()

    # -- SB3 protocol ---------------------------------------------------------------------
    def predict(
        self,
        observation: Mapping[str, Any],
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """One control step for an unbatched obs or a batch of one (as from a VecEnv).

        Returns ``(action, state)``: action (4,) or (1, 4) float32; ``state`` is passed
        through (the controller keeps its own memory and is deterministic).
        """
        del deterministic
        if episode_start is not None and bool(np.asarray(episode_start).reshape(-1)[0]):
            self.reset()
        obs, batched = self._unbatch(observation)
        action = self.act(obs)
        return (action[None, :] if batched else action), state

    def act(self, obs: Mapping[str, Any]) -> np.ndarray:
        """Consume one unbatched observation; return the (4,) float32 action."""
        for _ in range(len(self._handlers) + 1):  # frame-free states chain in one step
            action = self._handlers[self._state](obs)
            if action is not None:
                break
        else:  # pragma: no cover - would be a bug in the state table
            raise RuntimeError("state machine did not produce an action")
        self.step_index += 1
        return np.clip(action, -1.0, 1.0).astype(np.float32)

    def _unbatch(self, observation: Mapping[str, Any]) -> tuple[dict[str, Any], bool]:
        needed = (*self.sensor_keys, _WIDTH_KEY, _EE_KEY)
        missing = [k for k in needed if k not in observation]
        if missing:
            raise KeyError(
                f"observation lacks {missing}; PaperController needs {list(needed)}"
            )
        first = np.asarray(observation[self.sensor_keys[0]])
        batched = first.ndim == 4
        if batched and first.shape[0] != 1:
            raise ValueError(
                f"PaperController drives one env; got a batch of {first.shape[0]}"
            )
        obs = {
            k: np.asarray(observation[k])[0] if batched else np.asarray(observation[k])
            for k in needed
        }
        return obs, batched

    # -- helpers --------------------------------------------------------------------------
    def _goto(self, new: ControllerState, *, this_frame: bool) -> None:
        """Enter ``new``; ``this_frame`` if it handles the current frame (else the next)."""
        first = self.step_index if this_frame else self.step_index + 1
        self._state = new
        self.state_log.append((first, first * self.control_dt, new))
        if new in (ControllerState.REFERENCE, ControllerState.REFERENCE_HOLD):
            self._buffers = [[] for _ in self.sensor_keys]
        if new is ControllerState.REFERENCE_HOLD:
            self._settle_waited, self._still_frames, self._last_width = 0, 0, None
        elif new is ControllerState.TIGHTEN:
            self._latency_left = self._latency_steps
            self._tighten_left = self._tighten_steps

    def _frames(self, obs: Mapping[str, Any]) -> list[np.ndarray]:
        return [obs[k] for k in self.sensor_keys]

    def _ee(self, obs: Mapping[str, Any]) -> np.ndarray:
        return np.asarray(obs[_EE_KEY], dtype=np.float64).reshape(3)

    def _collect_reference(self, obs: Mapping[str, Any]) -> list[np.ndarray] | None:
        """Buffer this frame per sensor; after N frames return the references (Eq. ref)."""
        for buf, frame in zip(self._buffers, self._frames(obs)):
            buf.append(np.array(frame, copy=True))
        if len(self._buffers[0]) < self.reference_frames:
            return None
        refs = [reference_image(buf) for buf in self._buffers]
        self._buffers = [[] for _ in self.sensor_keys]
        return refs

    @staticmethod
    def _hold() -> np.ndarray:
        return np.zeros(4)

    @staticmethod
    def _move(ee_action: np.ndarray) -> np.ndarray:
        return np.concatenate([ee_action, [0.0]])

    @staticmethod
    def _grip(width_action: float) -> np.ndarray:
        return np.array([0.0, 0.0, 0.0, width_action])

    # -- one method per state -------------------------------------------------------------
    def _calibrate_noise(self, obs: Mapping[str, Any]) -> np.ndarray:
        if self._calib_ref is None:
            self._calib_ref = self._collect_reference(obs)
            return self._hold()
        # Averaging per-frame maxima one frame at a time equals noise_threshold over all K
        # frames, without keeping K images per sensor in memory.
        for i, frame in enumerate(self._frames(obs)):
            self._noise_sums[i] += noise_threshold([frame], self._calib_ref[i])
        self._noise_count += 1
        if self._noise_count == self.noise_frames:
            self._tau_n = tuple(s / self.noise_frames for s in self._noise_sums)
            if min(self._tau_n) == 0.0:
                warnings.warn(
                    "tau_n = 0 (noise-free tactile images): with the paper's '>=' every "
                    "pixel counts as changed and touch fires at once",
                    stacklevel=4,
                )
            self._goto(ControllerState.REFERENCE, this_frame=False)
        return self._hold()

    def _reference(self, obs: Mapping[str, Any]) -> np.ndarray:
        refs = self._collect_reference(obs)
        if refs is not None:
            assert self._tau_n is not None
            self.k_s = 1.0
            self._detectors = [
                ChangeDetector(r, tn, self.tau_d) for r, tn in zip(refs, self._tau_n)
            ]
            self._touched = [False] * len(self.sensor_keys)
            self._goto(ControllerState.CLOSE, this_frame=False)
        return self._hold()

    def _close(self, obs: Mapping[str, Any]) -> np.ndarray:
        for i, (det, frame) in enumerate(zip(self._detectors, self._frames(obs))):
            if not self._touched[i]:
                self._touched[i] = det.update(frame)
                if self._touched[i]:
                    self.touch_steps[i] = self.step_index
        if not all(self._touched):
            return self._grip(self._close_action)
        if self.touch_width_m is None:  # both have touched in this frame
            self.touch_width_m = float(np.asarray(obs[_WIDTH_KEY]).reshape(-1)[0])
            self.touch_time_s = self.step_index * self.control_dt
            self._stop_left = self._stop_steps
        if self._stop_left > 0:  # the stop has not acted yet: the fingers keep closing
            self._stop_left -= 1
            return self._grip(self._close_action)
        self._goto(ControllerState.REFERENCE_HOLD, this_frame=False)
        # Stop: the gripper's motor stays where it is (the Franka Hand's spindle drive is not backdrivable), so
        # the fingers keep the squeeze they had at touch. Pulling the target back to the measured width would
        # throw it away: on a firm fruit, whose contact PyBullet solves against a rigid pad, nothing was left.
        return self._grip(0.0)

    def _still(self, obs: Mapping[str, Any]) -> bool:
        """True once the measured width has changed by at most settle_tolerance_m over settle_frames frames.

        The Franka gripper's move() blocks until the fingers stop; a simulated gripper still pressing into the
        gel would change the holding reference while it is taken (at most MAX_SETTLE_FRAMES frames of waiting).
        """
        if self.settle_frames == 0 or self._settle_waited >= MAX_SETTLE_FRAMES:
            return True
        width = float(np.asarray(obs[_WIDTH_KEY]).reshape(-1)[0])
        moved = self._last_width is None or abs(width - self._last_width) > self.settle_tolerance_m
        self._still_frames = 0 if moved else self._still_frames + 1
        self._last_width = width
        self._settle_waited += 1
        return self._still_frames >= self.settle_frames

    def _reference_hold(self, obs: Mapping[str, Any]) -> np.ndarray:
        if not self._still(obs):
            return self._hold()
        refs = self._collect_reference(obs)
        if refs is not None:
            for det, ref in zip(self._detectors, refs):
                det.reset(ref)
                det.tau_d = self.tau_d
            self._segment_start = self._ee(obs).copy()
            self._goto(ControllerState.MANIPULATE, this_frame=False)
        return self._hold()

    def _manipulate(self, obs: Mapping[str, Any]) -> np.ndarray | None:
        # Update every detector (no short-circuit): each keeps its own binary history.
        slipped = [det.update(f) for det, f in zip(self._detectors, self._frames(obs))]
        if any(slipped):
            self.slip_count += 1
            self.slip_log.append((self.step_index, tuple(slipped)))
            self._goto(ControllerState.REVERSE, this_frame=True)
            return None
        return self._move(self._motion_action)

    def _reverse(self, obs: Mapping[str, Any]) -> np.ndarray | None:
        if self.reverse_on_slip and self._segment_start is not None:
            delta = self._segment_start - self._ee(obs)
            dist = float(np.linalg.norm(delta))
            if dist > self.reverse_tolerance_m:
                step_m = min(dist, self.motion_speed_m_s * self.control_dt)
                return self._move(
                    _scale_to_limit(delta / dist * step_m / self.max_ee_step_m)
                )
        self._goto(ControllerState.TIGHTEN, this_frame=True)
        return None

    def _tighten(self, obs: Mapping[str, Any]) -> np.ndarray | None:
        if self._latency_left > 0 and self._tighten_steps > 0:
            self._latency_left -= 1
            return self._hold()
        if self._tighten_left > 0:
            self._tighten_left -= 1
            return self._grip(self._tighten_action)
        self._goto(ControllerState.GAIN, this_frame=True)
        return None

    def _gain(self, obs: Mapping[str, Any]) -> None:
        self.k_s *= self.threshold_gain
        for det in self._detectors:
            det.tau_d = self.tau_d
        self._goto(ControllerState.REFERENCE_HOLD, this_frame=True)
