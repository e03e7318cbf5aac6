"""The Gymnasium env of every task: action -> task command -> Cartesian/gripper targets -> scene physics -> sensors.

One env owns one Scene (its PyBullet DIRECT client) and one Task. ``reset`` readies the scene for the episode (built
once per env, then restored or re-spawned: vt_gym.sim.scene) and lets the task place the robot; ``step`` applies one
control step (one tactile frame). All randomness, the DIGIT noise included, comes from ``self.np_random``.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from vt_gym.environment.observables import make_observables
from vt_gym.environment.randomization import Randomization
from vt_gym.environment.task import Task
from vt_gym.sim.contact_truth import ContactTruth
from vt_gym.sim.objects_base import ObjectStatus
from vt_gym.sim.robot import WORKSPACE_HIGH_M, WORKSPACE_LOW_M, width_command_low_m
from vt_gym.sim.scene import Scene
from vt_gym.specs.task_motion import TaskMotion
from vt_gym.specs.task_spec import TaskSpec, load_task

WORKSPACE_LOW = np.array(WORKSPACE_LOW_M)  # the robot's (vt_gym.sim.robot), where its command is clipped
WORKSPACE_HIGH = np.array(WORKSPACE_HIGH_M)


def make_task(spec: TaskSpec, **options: Any) -> Task:
    """The Task class of a spec's kind; ``options`` are task options that are not spec parameters."""
    if spec.kind == "pick_from_bunch":
        from vt_gym.environment.bunch_task import PickFromBunchTask

        return PickFromBunchTask(spec, **options)
    if options:
        raise TypeError(f"unknown parameter(s) {sorted(options)} for {spec.id}; see task.spec.override_names()")
    return Task(spec)


class TactileManipulationEnv(gym.Env):
    """A Franka Panda with two DIGIT fingers performing one task of the paper (see envs/*.toml).

    Action ``Box(-1, 1, (4,))``: end-effector displacement (x, y, z) in units of ``max_ee_step_m`` and change of
    the gripper width target in units of ``max_width_step_m`` (negative closes), per control step. With
    ``gripper_command="grasp"`` a narrower target on a blocked grasp asks for more force (vt_gym.sim.franka_hand);
    ``info["gripper_grasping"]`` and ``info["gripper_grasp_force_n"]`` say whether a grasp holds and with what force.
    Observation (flat Dict, declared observables: vt_gym.environment.observables): ``tactile_left``/``tactile_right``
    uint8 HxWx3 (``observation="images"``, the default, or ``"both"``), the detector's per-sensor features
    (``observation="features"`` or ``"both"``: vt_gym.environment.tactile_features), ``gripper_width`` (measured
    gel-to-gel distance, m), ``gripper_width_target`` (m), ``ee_position`` (m, world), ``ee_force`` (N, the external
    force the hand's Cartesian impedance holds against, the simulated counterpart of the Franka's end-effector force
    estimate), and with ``observe_motion=True`` the task's ``motion_direction``.
    ``task_motion``: the current subtask's motion (vt_gym.specs.task_motion), the declared way a policy learns
    what the task asks (the paper's controller is built from it).
    ``grasp_sampler`` (PickGrapeFromBunch-v0 only): any :class:`vt_gym.grasping.GraspSampler` instead of the spec's.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 60}

    def __init__(self, task: str | TaskSpec = "lift_egg", render_mode: str | None = None,
                 grasp_sampler: Any = None, **overrides: Any) -> None:
        spec = task if isinstance(task, TaskSpec) else load_task(task)
        randomize = overrides.pop("randomize", None)
        spec = spec.with_overrides(**overrides)
        # A value set by name is the value: the spec's own [randomize] no longer draws it (randomize= still can).
        spec = dataclasses.replace(spec, randomize={k: v for k, v in spec.randomize.items() if k not in overrides})
        self.randomization = Randomization.create(spec, randomize)
        self.task = make_task(spec, **({} if grasp_sampler is None else {"grasp_sampler": grasp_sampler}))
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        self.render_mode = render_mode
        self.control_dt = spec.control_dt
        if not 1.0 / 240.0 - 1e-9 <= self.control_dt <= 0.1:
            raise ValueError(
                f"control step time_step_s * substeps = {self.control_dt} s must lie in [1/240, 0.1] s "
                "(one tactile frame; the DIGIT runs at 60 or 30 fps)"
            )
        self.metadata = {**self.metadata, "render_fps": round(1.0 / self.control_dt)}
        self.max_ee_step_m = self.task.max_ee_step_m
        self.max_width_step_m = self.task.max_width_step_m
        tactile = spec.tactile_spec  # validated at make time, whether the DIGITs are on or not
        self._tactile_enabled = tactile.enabled
        self.tactile_size = (tactile.width, tactile.height)
        # One gel: the DIGITs follow the robot's gel model; a tactile_gel_model of its own would split them again.
        if "tactile_gel_model" in overrides and tactile.digit.gel_model != spec.robot.gel_model:
            raise ValueError(f"tactile_gel_model follows gel_model (the DIGITs render the robot's gel model): pass "
                             f"gel_model={tactile.digit.gel_model!r} instead, got tactile_gel_model="
                             f"{tactile.digit.gel_model!r} with gel_model={spec.robot.gel_model!r}")
        self._digit_config = dataclasses.replace(tactile.digit, gel_model=spec.robot.gel_model)
        self.observation_mode = spec.observation.mode
        self.observables = make_observables(spec.observation, tactile.enabled, tactile.width, tactile.height,
                                            width_command_low_m(spec.robot))
        self.action_space = spaces.Box(-1.0, 1.0, shape=(4,), dtype=np.float32)
        self.observation_space = spaces.Dict(self._observation_spaces())
        # The arm's visual meshes are most of the robot's load time: only a world that is drawn loads them (render, or
        # the bunch's camera, where the parked arm is out of view but kept so its images stay as they were).
        self.scene = Scene(spec.physics, spec.robot, robot_visuals=render_mode is not None or spec.pipeline is not None)
        self._closed = False
        self._loaded = False
        self.sensors: list = []
        self._last_obs: dict[str, np.ndarray] | None = None

    # ------------------------------------------------------------------ spaces
    def _observation_spaces(self) -> dict[str, spaces.Space]:
        return self.observables.spaces()

    @property
    def task_motion(self) -> TaskMotion:
        """The manipulation motion the task asks for in its current subtask (vt_gym.specs.task_motion)."""
        return self.task.motion

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self._check_open()
        scene = self.scene
        self._randomized = self._load_world()
        self._t = 0.0
        events = self.task.initialize_episode(scene, self.np_random)
        self.sensors = self._make_sensors() if self._tactile_enabled else []
        self._loaded = True
        self.observables.reset(self.sensors)
        obs = self._observe()
        status = scene.object_status()
        unstable_cause = scene.instability(status)
        self._contact_truth = ContactTruth(self.task.spec.contact_truth, self.control_dt)
        self._contact_truth.update(scene, self._t, bool(unstable_cause))
        return obs, self._info(status, unstable_cause, events, overridden=False)

    def _load_world(self) -> dict[str, float]:
        """The episode's world; with domain randomisation, its object's drawn parameter values (else empty)."""
        scene = self.scene
        if self.randomization is None or not self.randomization.ranges:  # no object draw (optics only or nothing)
            scene.load(self.task.make_object, self.np_random)
            return {}
        values = self.randomization.draw(self.np_random)
        if scene.robot is None:
            # The world first as every env builds it, with a throwaway rng: every randomised episode then spawns its
            # object into the same world, whatever came before (the same episode from a fresh or a reused env).
            scene.load(self.task.make_object, np.random.default_rng(0), same_object=False)
        spec = self.task.spec.with_overrides(**values)
        scene.load(spec.make_object, self.np_random, same_object=False)
        return values

    def _make_sensors(self) -> list:
        """The episode's two DIGITs, each with a new noise seed: the last episode's restarted while the robot they
        are mounted on persists (vt_gym.sim.scene), built otherwise."""
        w, h = self.tactile_size
        seeds = [int(self.np_random.integers(0, 2**63 - 1)) for _ in self.scene.gel_links()]
        config = self._digit_config
        if self.randomization is not None:  # the episode's optics (vt_gym.environment.randomization)
            config, drawn = self.randomization.draw_optics(self.np_random, config)
            self._randomized.update(drawn)
        robot = self.scene.robot.body_id
        if self.sensors and all(s.client is self.scene.client and s.body == robot and s.config == config
                                for s in self.sensors):
            for sensor, seed in zip(self.sensors, seeds):
                sensor.restart(seed, same_bodies=self.scene.restored)
            return self.sensors
        from vt_gym.tactile import DigitSensor  # the DIGIT code only where the DIGITs are on

        # each gel feels the contact forces of its pad link (used by tactile_gel_model="elastic_layer" only)
        return [DigitSensor.from_config(self.scene.client, robot, link, config=config, width=w, height=h,
                                        seed=seed, contact_link=pad)
                for link, pad, seed in zip(self.scene.gel_links(), self.scene.pad_links(), seeds)]

    def step(self, action):
        self._check_open()
        if not self._loaded:
            raise RuntimeError("call reset() before step()")
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (4,):
            raise ValueError(f"action must have shape (4,) = (dx, dy, dz, dwidth) in [-1, 1], got shape {a.shape}")
        values = a.tolist()
        if not all(map(math.isfinite, values)):
            raise ValueError(f"action must be finite (no NaN or inf), got {values}")
        # Plain floats: NumPy's per-call cost on 4 numbers would be a few percent of a step.
        scene, task = self.scene, self.task
        command = task.command(scene, tuple(min(max(v, -1.0), 1.0) for v in values))
        overridden = command.overridden
        scene.robot.apply_command(command.action, self.max_ee_step_m, self.max_width_step_m, command.orientation)
        before = scene.object_position_m()
        scene.step()
        self._t += self.control_dt
        status = scene.object_status()
        unstable_cause = scene.instability(status)
        unstable = bool(unstable_cause)
        # the slip ground truth of this step's physics, before the task may teleport the robot (the bunch)
        self._contact_truth.update(scene, self._t, unstable)
        after = scene.object_position_m()
        progress = sum((b - a) * d for a, b, d in zip(before, after, task.motion_direction))
        progress_m = progress if math.isfinite(progress) and not unstable else 0.0
        # The observation is the state at the end of the step's physics (before a task's teleport, e.g. the bunch's
        # next pre-approach pose). After a blow-up the last good observation is returned rather than NaN garbage.
        obs = {k: v.copy() for k, v in self._last_obs.items()} if unstable else self._observe()
        result = task.after_step(scene, self._t, status, unstable, progress_m, self._gels_touched())
        if any(event["name"] == "subtask_start" for event in result.events):
            self._contact_truth.start_subtask(self._t)
        info = self._info(status, unstable_cause, result.events, overridden)
        return obs, result.reward, result.terminated, False, info

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        self._check_open()
        target = self.scene.grasp_point_m() if self._loaded else np.zeros(3)
        return self.scene.render(target)

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self.scene.close()

    # ------------------------------------------------------------------ internals
    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError("this env has been closed")

    def _observe(self) -> dict[str, np.ndarray]:
        obs = self.observables.read(self.scene, self.sensors, self.task)
        self._last_obs = obs
        return obs

    def _gels_touched(self) -> tuple[bool, ...] | None:
        """Per finger, whether its gel is indented by the grasped object this frame (None without DIGITs)."""
        if not self.sensors:
            return None
        body = self.scene.object.grasped_body()
        return tuple(body in sensor.last_frame.bodies for sensor in self.sensors)

    def _info(self, status: ObjectStatus, unstable_cause: str, events: list[dict[str, Any]],
              overridden: bool) -> dict[str, Any]:
        scene = self.scene
        info = {
            "time_s": self._t,
            "gripper_width_m": scene.width_m,
            "gripper_width_target_m": scene.robot.width_target_m,
            "gripper_grasping": scene.robot.gripper.grasping,
            "gripper_grasp_force_n": scene.robot.gripper.grasp_force_n,
            "finger_normal_forces_n": scene.grip.normal_forces_n.copy(),
            "squeeze_force_n": status.squeeze_force_n,
            "peak_squeeze_force_n": status.peak_squeeze_force_n,
            "ee_force_norm_n": float(np.linalg.norm(scene.ee_force_n)),
            "arm_joint_positions_rad": scene.robot.arm_joint_positions_rad,
            "damaged": bool(status.damaged),
            "damage_cause": status.damage_cause,
            "dropped": bool(status.dropped),
            "unstable": bool(unstable_cause),
            "unstable_cause": unstable_cause,
            "object": dict(status.extra),
            "events": events,
            "action_overridden": overridden,
            "contact_truth": self._contact_truth.info(),
            "randomized": dict(self._randomized),
        }
        info.update(self.task.info(scene, status))
        return info
