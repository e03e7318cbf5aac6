"""The Gymnasium env shared by every task: action -> Cartesian/gripper targets -> physics substeps -> sensors.

One env owns one PyBullet DIRECT client. ``reset`` rebuilds the scene from the task spec (soft bodies cannot be
restored from a saved state), ``step`` applies one control step (one tactile frame). All randomness, the DIGIT
noise included, comes from ``self.np_random``.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from vt_gym.sim.gravity import LinkForces, object_weights
from vt_gym.sim.kinematics import ArmKinematics
from vt_gym.sim.objects_base import GripState, ObjectStatus, SceneObject
from vt_gym.sim.robot import MAX_WIDTH_M, PandaDigit
from vt_gym.sim.world import bound, build_world, make_client
from vt_gym.tasks import TaskSpec, load_task

WORKSPACE_LOW = np.array([-0.3, -0.3, 0.005])
WORKSPACE_HIGH = np.array([0.3, 0.3, 0.5])
SETTLE_S = 0.25  # physics time before each episode for the object to settle on its support
_WORKSPACE_LOW, _WORKSPACE_HIGH = WORKSPACE_LOW.tolist(), WORKSPACE_HIGH.tolist()
MAX_ROBOT_SPEED_M_S = 2.0  # a finger or the hand faster than this means the simulation blew up


class TactileManipulationEnv(gym.Env):
    """A Franka Panda with two DIGIT fingers performing one task of the paper (see envs/*.toml).

    Action ``Box(-1, 1, (4,))``: end-effector displacement (x, y, z) in units of ``max_ee_step_m`` and change of
    the gripper width target in units of ``max_width_step_m`` (negative closes), per control step.
    Observation (flat Dict): ``tactile_left``/``tactile_right`` uint8 HxWx3, ``gripper_width`` (measured gel-to-gel
    distance, m), ``gripper_width_target`` (m), ``ee_position`` (m, world), ``ee_force`` (N, contact force the
    fingers feel, the simulated counterpart of the Franka's end-effector force estimate).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 60}

    def __init__(self, task: str | TaskSpec = "lift_egg", render_mode: str | None = None, **overrides: Any) -> None:
        spec = task if isinstance(task, TaskSpec) else load_task(task)
        self.task = spec.with_overrides(**overrides)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        self.render_mode = render_mode
        self.control_dt = self.task.control_dt
        if not 1.0 / 240.0 - 1e-9 <= self.control_dt <= 0.1:
            raise ValueError(
                f"control step time_step_s * substeps = {self.control_dt} s must lie in [1/240, 0.1] s "
                "(one tactile frame; the DIGIT runs at 60 or 30 fps)"
            )
        self.metadata = {**self.metadata, "render_fps": round(1.0 / self.control_dt)}
        robot = self.task.robot
        self.max_ee_step_m = robot.max_ee_speed_m_s * self.control_dt
        self.max_width_step_m = robot.max_gripper_speed_m_s * self.control_dt
        tactile = dict(self.task.tactile)
        self._tactile_enabled = bool(tactile.pop("enabled", True))
        self.tactile_size = (int(tactile.pop("width", 320)), int(tactile.pop("height", 240)))
        self._tactile_config = tactile
        self.action_space = spaces.Box(-1.0, 1.0, shape=(4,), dtype=np.float32)
        self.observation_space = spaces.Dict(self._observation_spaces())
        self.client = make_client(self.task.physics)
        self._step_simulation = bound(self.client, "stepSimulation")
        self._base_pose = bound(self.client, "getBasePositionAndOrientation")
        self._closed = False
        self.robot: PandaDigit | None = None
        self._kinematics: ArmKinematics | None = None  # the arm's kinematic twin, kept across episodes
        self._object_weights: LinkForces | None = None
        self.object: SceneObject | None = None
        self.sensors: list = []
        self._last_obs: dict[str, np.ndarray] | None = None

    # ------------------------------------------------------------------ spaces
    def _observation_spaces(self) -> dict[str, spaces.Space]:
        w, h = self.tactile_size
        out: dict[str, spaces.Space] = {}
        if self._tactile_enabled:
            for side in ("left", "right"):
                out[f"tactile_{side}"] = spaces.Box(0, 255, shape=(h, w, 3), dtype=np.uint8)
        out["gripper_width"] = spaces.Box(0.0, MAX_WIDTH_M, shape=(1,), dtype=np.float32)
        out["gripper_width_target"] = spaces.Box(0.0, MAX_WIDTH_M, shape=(1,), dtype=np.float32)
        out["ee_position"] = spaces.Box(-2.0, 2.0, shape=(3,), dtype=np.float32)
        out["ee_force"] = spaces.Box(-1000.0, 1000.0, shape=(3,), dtype=np.float32)
        return out

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self._check_open()
        physics = self.task.physics
        build_world(self.client, physics)
        self.object = self.task.make_object()
        self.object.spawn(self.client, self.np_random)
        self._settle()
        self.robot = PandaDigit(self.client, self.task.robot, physics.time_step_s, self._kinematics)
        self._kinematics = self.robot.kinematics
        self._object_weights = self._weights_as_forces()
        self._place_robot()
        self.sensors = self._make_sensors() if self._tactile_enabled else []
        self._t = 0.0
        self._steps = 0
        self._touch_time_s: float | None = None
        self._touch_width_m: float | None = None
        self._progress_m = 0.0
        self._unstable = False
        self._unstable_cause = ""
        self._read_robot()
        self._grip = self._measure_grip()
        self._ee_force = np.zeros(3)
        obs = self._observe()
        return obs, self._info(self.object.status())

    def _place_robot(self) -> None:
        """Put the robot at the episode's pre-grasp pose: gripper down over the object's grasp point, jittered.

        Overridden by envs whose pre-grasp comes from a grasp pipeline (vt_gym.bunch_env: camera + grasp sampler).
        """
        jitter = self.task.grasp.pregrasp_jitter_m
        # Not along the closing axis (world y): the stiff arm would press one finger into the object first.
        offset = self.np_random.uniform(-jitter, jitter, size=3) * np.array([1.0, 0.0, 1.0])
        self.robot.reset(self.object.grasp_point() + offset, self.task.grasp.pregrasp_width_m)

    def _weights_as_forces(self) -> LinkForces | None:
        """In a rigid world: zero gravity, the objects' weights as forces, no compensation needed for the robot.

        The same physics as gravity plus the robot's compensation, for a fifth of a rigid task's Python time
        (vt_gym.sim.gravity). A deformable world keeps its gravity (FEM nodes take no per-node forces).
        """
        if self.task.physics.deformable:
            return None
        weights = object_weights(self.client, [self.robot.body_id], self.task.physics.gravity_m_s2)
        self.client.setGravity(0.0, 0.0, 0.0)
        self.robot.gravity_compensation = None
        return weights

    def _settle(self) -> None:
        """Let the object come to rest on its support before the robot arrives and the episode's clock starts."""
        for _ in range(int(round(SETTLE_S / self.task.physics.time_step_s))):
            self.client.stepSimulation()
        mark_rest = getattr(self.object, "mark_rest", None)
        if mark_rest is not None:
            mark_rest()

    def _make_sensors(self) -> list:
        from vt_gym.tactile import DigitSensor

        w, h = self.tactile_size
        sensors = []
        for link in self.robot.gel_links:
            seed = int(self.np_random.integers(0, 2**63 - 1))
            sensors.append(
                DigitSensor(self.client, self.robot.body_id, link, width=w, height=h, seed=seed, **self._tactile_config)
            )
        return sensors

    def step(self, action):
        self._check_open()
        if self.robot is None:
            raise RuntimeError("call reset() before step()")
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (4,):
            raise ValueError(f"action must have shape (4,) = (dx, dy, dz, dwidth) in [-1, 1], got shape {a.shape}")
        values = a.tolist()
        if not all(map(math.isfinite, values)):
            raise ValueError(f"action must be finite (no NaN or inf), got {values}")
        # Plain floats: NumPy's per-call cost on 4 numbers would be a few percent of a step.
        dx, dy, dz, dw = (min(max(v, -1.0), 1.0) for v in values)
        robot = self.robot
        step = self.max_ee_step_m
        robot.ee_target_m = np.array([min(max(t + d * step, lo), hi) for t, d, lo, hi in zip(
            robot.ee_target_m.tolist(), (dx, dy, dz), _WORKSPACE_LOW, _WORKSPACE_HIGH)])
        robot.width_target_m = min(max(robot.width_target_m + dw * self.max_width_step_m, 0.0), MAX_WIDTH_M)
        robot.command_arm()
        before = self._base_pose(self.object.body_id)[0]
        dt = self.task.physics.time_step_s
        step_simulation = self._step_simulation
        weights = self._object_weights
        for _ in range(self.task.physics.substeps):
            robot.drive_gripper()
            if weights is not None:
                weights.apply()
            step_simulation()
            self._grip = self._measure_grip()
            self.object.on_physics_step(self._grip, dt)
        self._read_robot()
        self._check_unstable()
        self._t += self.control_dt
        self._steps += 1
        status = self.object.status()
        self._track_touch()
        unstable = bool(status.unstable or self._unstable)
        after = self._base_pose(self.object.body_id)[0]
        progress = sum((b - a) * d for a, b, d in zip(before, after, self.task.motion.direction))
        self._progress_m = progress if math.isfinite(progress) and not unstable else 0.0
        terminated = bool(status.success or status.damaged or status.dropped or unstable)
        # After a blow-up the last good observation is returned rather than NaN garbage.
        obs = {k: v.copy() for k, v in self._last_obs.items()} if unstable else self._observe()
        info = self._info(status)
        return obs, self._reward(status, terminated, info), terminated, False, info

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        self._check_open()
        from vt_gym.scene_camera import render_scene

        target = self.object.grasp_point() if self.object is not None else np.zeros(3)
        return render_scene(self.client, target)

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            if self._kinematics is not None:
                self._kinematics.close()
            try:
                self.client.disconnect()
            except Exception:  # noqa: BLE001 - already gone
                pass

    # ------------------------------------------------------------------ internals
    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError("this env has been closed")

    def _measure_grip(self) -> GripState:
        """Contact forces every substep (the break tests need their peaks); finger geometry once per control step."""
        normal, total = self.robot.finger_contact(self.object.body_id)
        self._ee_force = total
        return GripState(
            normal_forces_n=normal, closing_axis=self._closing_axis, finger_positions=self._finger_positions
        )

    def _read_robot(self) -> None:
        """The robot's measurements of this control step (read by touch, instability, observation and info)."""
        self._reading = reading = self.robot.read()
        self._width_m = reading.width_m
        (lx, ly, lz), (rx, ry, rz) = p_left, p_right = reading.gel_positions_m
        ax, ay, az = rx - lx, ry - ly, rz - lz
        norm = math.sqrt(ax * ax + ay * ay + az * az)
        self._closing_axis = np.array([ax / norm, ay / norm, az / norm]) if norm > 1e-9 else np.array([0.0, 1.0, 0.0])
        self._finger_positions = np.array([p_left, p_right])

    def _check_unstable(self) -> bool:
        """NaN or runaway velocities end the episode with info['unstable'] instead of returning garbage."""
        r = self._reading
        speeds = [abs(v) for v in (*r.hand_velocity_m_s, *r.finger_velocities_m_s)]
        values = [*r.finger_positions_m, *speeds, *r.gel_positions_m[0], *r.gel_positions_m[1]]
        # max() and comparisons let NaN through; math.isfinite does not
        if not all(map(math.isfinite, values)) or max(speeds) > MAX_ROBOT_SPEED_M_S:
            self._unstable, self._unstable_cause = True, "robot state not finite or moving implausibly fast"
        elif not all(map(math.isfinite, self._grip.normal_forces_n.tolist())):
            self._unstable, self._unstable_cause = True, "contact force not finite"
        return self._unstable

    def _track_touch(self) -> None:
        width = self._width_m
        if self._touch_time_s is None and np.all(self._grip.normal_forces_n > 0.0):
            self._touch_time_s, self._touch_width_m = self._t, width

    def _observe(self) -> dict[str, np.ndarray]:
        robot = self.robot
        obs: dict[str, np.ndarray] = {}
        for side, sensor in zip(("left", "right"), self.sensors):
            obs[f"tactile_{side}"] = sensor.render().rgb
        obs["gripper_width"] = np.array([self._width_m], dtype=np.float32)
        obs["gripper_width_target"] = np.array([robot.width_target_m], dtype=np.float32)
        obs["ee_position"] = np.array(self._reading.ee_position_m, dtype=np.float32)
        obs["ee_force"] = np.minimum(np.maximum(self._ee_force, -1000.0), 1000.0).astype(np.float32)
        self._last_obs = obs
        return obs

    def compression_pct(self) -> float:
        """100 (w_touch - w_now) / w_touch, w_touch the measured width when both fingers first touched."""
        if not self._touch_width_m:
            return 0.0
        return 100.0 * (self._touch_width_m - self._width_m) / self._touch_width_m

    def _info(self, status: ObjectStatus) -> dict[str, Any]:
        robot = self.robot
        return {
            "time_s": self._t,
            "gripper_width_m": self._width_m,
            "gripper_width_target_m": robot.width_target_m,
            "finger_normal_forces_n": self._grip.normal_forces_n.copy(),
            "squeeze_force_n": status.squeeze_force_n,
            "peak_squeeze_force_n": status.peak_squeeze_force_n,
            "ee_force_norm_n": float(np.linalg.norm(self._ee_force)),
            "contact_time_s": self._touch_time_s,
            "contact_width_m": self._touch_width_m,
            "compression_pct": self.compression_pct(),
            "success": bool(status.success),
            "damaged": bool(status.damaged),
            "damage_cause": status.damage_cause,
            "dropped": bool(status.dropped),
            "unstable": bool(status.unstable or self._unstable),
            "unstable_cause": self._unstable_cause or ("object state not finite" if status.unstable else ""),
            "object": dict(status.extra),
        }

    def _reward(self, status: ObjectStatus, terminated: bool, info: dict[str, Any]) -> float:
        r = self.task.reward
        reward = r.progress_gain_per_m * self._progress_m - r.time_penalty_per_s * self.control_dt
        if terminated:
            reward += r.success_bonus * status.success
            reward -= r.damage_penalty * status.damaged + r.drop_penalty * status.dropped
            reward -= r.compression_penalty_per_pct * max(0.0, info["compression_pct"])
        return float(reward)
