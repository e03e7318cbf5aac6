"""The Task layer (dm_control composer's Task): initialisation, phases, success, termination, reward and metric events.

The env owns a Scene (the physics) and a Task. Each control step the task may replace the policy's command (a
scripted phase such as the bunch's approach), then reads the scene after the physics and decides: which metric
events happened (``vt_gym.environment.grasp_events``), whether the episode terminates and why, and the reward.
Everything the evaluation reports comes from the task's ``info``, never from a policy's internals.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from vt_gym.environment.grasp_events import GraspEventTracker, SubtaskRecord
from vt_gym.sim.objects_base import ObjectStatus, SceneObject
from vt_gym.sim.scene import Scene
from vt_gym.specs.task_motion import TaskMotion
from vt_gym.specs.task_spec import TaskSpec

# Which of the object's events (ObjectStatus) completes a task of each kind. The bunch has none: its task ends after
# its last berry is carried (vt_gym.environment.bunch_task).
GOAL_EVENTS = {"unplug": "carried", "lift": "lifted", "detach": "carried"}

Command = tuple[float, float, float, float]  # (dx, dy, dz, dwidth) in [-1, 1], as the action


class TaskCommand(NamedTuple):
    """What the robot executes this control step (vt_gym.sim.robot.PandaDigit.apply_command).

    ``action``: ``(dx, dy, dz, dwidth)`` in units of the per-step maxima, as the action; ``overridden``: the task
    replaced the policy's (``info["action_overridden"]``); ``orientation``: the hand's new quaternion (x, y, z, w)
    for a scripted turn (the bunch's transit), None keeps it.
    """

    action: Command
    overridden: bool = False
    orientation: tuple[float, float, float, float] | None = None


@dataclass
class StepResult:
    """What the task decided about one control step."""

    terminated: bool
    reward: float
    events: list[dict[str, Any]] = field(default_factory=list)


class Task:
    """One manipulation task of the paper on one object: a single subtask from the pre-grasp pose to success.

    Subclasses with several subtasks (the grape bunch) override ``initialize_episode``, ``command`` and
    ``after_step`` and keep the same events and info.
    """

    phase_names: tuple[str, ...] = ("manipulate",)

    def __init__(self, spec: TaskSpec) -> None:
        self.spec = spec
        # The object's event that completes the task (a field of ObjectStatus); '' if the task decides by phases.
        self.goal_event = GOAL_EVENTS.get(spec.kind, "")
        self.control_dt = spec.control_dt
        # What one unit of the action moves per control step (the env's action scaling and a scripted phase's).
        self.max_ee_step_m = spec.robot.max_ee_speed_m_s * self.control_dt
        self.max_width_step_m = spec.robot.max_gripper_speed_m_s * self.control_dt

    @property
    def motion(self) -> TaskMotion:
        """The manipulation motion of the current subtask (the paper's state 4): the spec's ``[motion]``; what the env
        declares to policies as ``task_motion`` (vt_gym.specs.task_motion)."""
        m = self.spec.motion
        return TaskMotion(m.direction, m.speed_m_s, m.reverse_on_slip)

    # The spec's motion (the reward's progress is measured along its direction).
    @property
    def motion_direction(self) -> tuple[float, float, float]:
        return self.spec.motion.direction

    @property
    def motion_speed_m_s(self) -> float:
        return self.spec.motion.speed_m_s

    @property
    def reverse_on_slip(self) -> bool:
        return self.spec.motion.reverse_on_slip

    def make_object(self) -> SceneObject:
        return self.spec.make_object()

    # ------------------------------------------------------------------ episode
    def initialize_episode(self, scene: Scene, rng: np.random.Generator) -> list[dict[str, Any]]:
        """Place the robot at the pre-grasp pose (jittered) and start the one subtask; returns the reset's events."""
        jitter = self.spec.grasp.pregrasp_jitter_m
        # Not along the closing axis (world y): the stiff arm would press one finger into the object first.
        offset = rng.uniform(-jitter, jitter, size=3) * np.array([1.0, 0.0, 1.0])
        scene.robot.reset(scene.grasp_point_m() + offset, self.spec.grasp.pregrasp_width_m)
        scene.start_episode()
        self.phase = "manipulate"
        self.subtasks = [SubtaskRecord(0, self.spec.id.split("/")[-1])]
        self._begin_episode_state()
        return [self._start_subtask(scene, 0, 0.0)]

    def _begin_episode_state(self) -> None:
        self.current: SubtaskRecord | None = None  # the running subtask, None between subtasks
        self.focus: SubtaskRecord = self.subtasks[0]  # the running or the last started subtask (info, compression)
        self._tracker: GraspEventTracker | None = None
        self._last_compression_pct = 0.0
        self.termination_cause = ""

    def _start_subtask(self, scene: Scene, index: int, time_s: float) -> dict[str, Any]:
        record = self.subtasks[index]
        record.start_time_s, record.outcome = time_s, "running"
        self.current = self.focus = record
        self._tracker = GraspEventTracker(record, scene.robot.width_target_m)
        return _event("subtask_start", record, time_s)

    def _end_subtask(self, outcome: str, time_s: float) -> dict[str, Any]:
        record = self.current
        assert record is not None
        record.end_time_s, record.outcome = time_s, outcome
        record.extra.update(self._subtask_extras())
        self.current, self._tracker = None, None
        return _event("subtask_end", record, time_s, outcome=outcome)

    def _subtask_extras(self) -> dict[str, Any]:
        """What a task adds to the record of the subtask that is ending (the bunch: the berry and its grasp)."""
        return {}

    def command(self, scene: Scene, command: Command) -> TaskCommand:
        """The command the robot executes this step (the policy's, clipped to [-1, 1], unless the task replaces it)."""
        return TaskCommand(command)

    def after_step(self, scene: Scene, time_s: float, status: ObjectStatus, unstable: bool, progress_m: float,
                   gels_touched: Sequence[bool] | None = None) -> StepResult:
        """Events, termination and reward of a control step, after its physics.

        ``gels_touched``: per finger, whether the object indents its DIGIT gel this frame (None without DIGITs).
        """
        events = self._grasp_events(scene, time_s, gels_touched)
        self._last_compression_pct = self.compression_pct(scene.width_m)
        outcome = self._advance(scene, time_s, _outcome(status, unstable, self.goal_event), events)
        if outcome and self.current is not None:  # (a caller may step on after the end: nothing more happens)
            events.append(self._end_subtask(outcome, time_s))
        if outcome:
            self.termination_cause = self.termination_cause or outcome
        terminated = bool(outcome)
        return StepResult(terminated, self.reward(progress_m, terminated, status, events), events)

    def _advance(self, scene: Scene, time_s: float, outcome: str, events: list[dict[str, Any]]) -> str:
        """A multi-subtask task's phase changes this step (appending their events); returns why the episode ends
        ('' if it goes on). ``outcome``: the object's and the scene's verdict (damage, drop, instability, success)."""
        return outcome

    def _grasp_events(self, scene: Scene, time_s: float, gels_touched: Sequence[bool] | None) -> list[dict[str, Any]]:
        if self._tracker is None:
            return []
        # A finger touches when Bullet reports a contact force or the object indents its gel: with
        # gel_model="per_point_spring" the gel can show the object a little before the pad contact carries a force
        # (on the elastic layer an imprint needs a force, so the two agree).
        forces = scene.grip.normal_forces_n.tolist()
        touched = gels_touched or (False,) * len(forces)
        in_contact = all(f > 0.0 or gel for f, gel in zip(forces, touched))
        names = self._tracker.update(time_s, scene.width_m, scene.robot.width_target_m, in_contact)
        return [_event(name, self._tracker.record, time_s) for name in names]

    # ------------------------------------------------------------------ reward and info
    def compression_pct(self, width_m: float) -> float:
        """% compression of the focused subtask at ``width_m`` (0 before its contact)."""
        value = self.focus.compression_pct(width_m)
        return 0.0 if value is None else value

    def reward(self, progress_m: float, terminated: bool, status: ObjectStatus,
               events: Sequence[dict[str, Any]] = ()) -> float:
        """``RewardSpec`` (vt_gym.specs.task_spec): progress along the motion, a time cost, the episode-end terms,
        and the opt-in bonuses of this step's ``contact`` and ``grip`` events."""
        r = self.spec.reward
        reward = r.progress_gain_per_m * progress_m - r.time_penalty_per_s * self.control_dt
        for event in events:
            reward += r.contact_bonus * (event["name"] == "contact") + r.grip_bonus * (event["name"] == "grip")
        if terminated:
            reward += r.success_bonus * (self.termination_cause == "success")
            reward -= r.damage_penalty * status.damaged + r.drop_penalty * status.dropped
            reward -= r.compression_penalty_per_pct * max(0.0, self._last_compression_pct)
        return float(reward)

    def info(self, scene: Scene, status: ObjectStatus) -> dict[str, Any]:
        """The task's part of ``info``: phase, current subtask and its grasp events, every subtask so far."""
        record = self.focus
        return {
            "phase": self.phase,
            "subtask_index": record.index,
            "contact_time_s": record.contact_time_s,
            "contact_width_m": record.contact_width_m,
            "grip_time_s": record.grip_time_s,
            "grip_width_m": record.grip_width_m,
            "tightenings": record.tightenings,
            "compression_pct": self._last_compression_pct,
            "success": self.termination_cause == "success",
            "subtasks": [s.as_dict() for s in self.subtasks],
        }


def _outcome(status: ObjectStatus, unstable: bool, goal_event: str) -> str:
    """Why the episode ends after this step ('' if it goes on); damage wins over a simultaneous success."""
    if unstable:
        return "unstable"
    if status.damaged:
        return "damaged"
    if status.dropped:
        return "dropped"
    if goal_event and getattr(status, goal_event):
        return "success"
    return ""


def _event(name: str, record: SubtaskRecord, time_s: float, **extra: Any) -> dict[str, Any]:
    return {"name": name, "subtask": record.index, "time_s": time_s, **extra}
