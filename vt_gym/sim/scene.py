"""The physical world of one env: its PyBullet client, the robot, the task's object, and the physics substep loop.

Everything above the scene (the env, the tasks, the policies, the evaluation) reads the world through it: named
readings (gripper width, finger forces, object position) instead of raw body ids and PyBullet calls. The scene's parts
(robot, objects, gravity) and the DIGIT's geometry layer are the only other code that talks to PyBullet.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from vt_gym.sim.camera import DepthCamera
from vt_gym.sim.client import PhysicsConfig, bound, build_world, make_client
from vt_gym.sim.contact_truth import GelPatch
from vt_gym.sim.gravity import LinkForces, object_weights
from vt_gym.sim.objects_base import GripState, ObjectStatus, SceneObject
from vt_gym.sim.robot import PandaDigit, RobotParams, RobotReading

SETTLE_S = 0.25  # physics time before each episode for the object to settle on its support
MAX_ROBOT_SPEED_M_S = 2.0  # a finger or the hand faster than this means the simulation blew up

SubstepHook = Callable[[GripState, float], None]


class Scene:
    """One PyBullet DIRECT client (never the global module state) with a Panda + DIGIT hand and one task object.

    ``load`` readies the world for an episode; ``step`` runs one control step of physics substeps. Per substep, in
    this order: the robot's actuation, the objects' weights (rigid worlds), one physics step, the grip measurement, the
    object's events, then every hook added with ``add_substep_hook`` (called with the grip and the substep's dt).
    Before the substeps, the arm's IK follows the commanded pose (``robot.command_arm``); each substep
    ``robot.actuate`` applies the gripper drive, the hand's Cartesian impedance and its weight compensation.
    """

    def __init__(self, physics: PhysicsConfig, robot_params: RobotParams, *, robot_visuals: bool = True) -> None:
        """``robot_visuals``: whether anything will draw the world (``render``, a camera); see ``PandaDigit``."""
        self.physics = physics
        self.robot_params = robot_params
        self.robot_visuals = robot_visuals
        self.client = make_client(physics)
        self._step_simulation = bound(self.client, "stepSimulation")
        self._base_pose = bound(self.client, "getBasePositionAndOrientation")
        self._weights: LinkForces | None = None
        self._save_state = bound(self.client, "saveState")
        self._restore_state = bound(self.client, "restoreState")
        self._settled_state: int | None = None  # saveState of the settled world, for an object that is restorable
        self._flush_contacts = False
        self.restored = False
        self._hooks: list[SubstepHook] = []
        self.robot: PandaDigit | None = None
        self.object: SceneObject | None = None
        self.unstable_cause = ""
        self._closed = False

    # ------------------------------------------------------------------ building
    def load(self, make_object: Callable[[], SceneObject], rng: np.random.Generator, *,
             same_object: bool = True) -> None:
        """The world of a new episode: the task's object spawned and settled beside the robot, which the task places
        afterwards. Whatever the env's earlier episodes did, the world is the one a fresh env starts from.

        The first episode builds the world as it always was (``_build``). Later episodes keep the robot and the plane
        and either restore the saved settled world (``_restore``: a ``restorable`` object, the rigid ones) or spawn
        and settle a new object beside the parked robot (``_respawn``: soft bodies, which restoreState cannot
        restore, and rng-drawn layouts). Either way the episode is bit-identical to a fresh env's
        (tests/test_determinism.py, tests/test_resets.py). ``same_object=False`` (an object whose parameters differ
        from the last episode's: domain randomisation) never restores: the object is always spawned anew.
        """
        self._hooks = []
        self.unstable_cause = ""
        if not same_object and self._settled_state is not None:
            self.client.removeState(self._settled_state)
            self._settled_state = None
        # Whether this episode's world is the last one's restored: the same bodies under the same ids.
        self.restored = self._settled_state is not None
        if self.restored:
            self._restore()
        elif self.robot is None:
            self._build(make_object(), rng, snapshot=same_object)
        else:
            self._respawn(make_object(), rng)

    def _build(self, obj: SceneObject, rng: np.random.Generator, snapshot: bool = True) -> None:
        """Plane, object, 0.25 s of settling, then the robot (a URDF load of 25-75 ms, without or with its visual
        meshes); the settled world saved if the object is restorable."""
        build_world(self.client, self.physics)
        self._spawn(obj, rng)
        self.robot = PandaDigit(self.client, self.robot_params, self.physics.time_step_s, visuals=self.robot_visuals)
        self._weights = self._weights_as_forces()
        if obj.restorable and snapshot:
            self._settled_state = self._save_state()
            self._flush_contacts = not self.client.getContactPoints()

    def _restore(self) -> None:
        """The saved settled world: every body's state and the contact caches (about 0.01 ms), then the object's
        constraints and bookkeeping as they were after the settle."""
        self._restore_state(self._settled_state)
        if self._flush_contacts:
            # restoreState syncs the contact caches only if the saved world had contacts; without, the last
            # episode's (e.g. the fingers on the plug) would survive: a collision pass at the restored poses drops
            # them (the robot is far from everything).
            self.client.performCollisionDetection()
        self.object.rearm()
        self.object.mark_rest()

    def _respawn(self, obj: SceneObject, rng: np.random.Generator) -> None:
        """The last object out of the world, a new one spawned and settled while the robot waits parked, far away:
        the settle is the same as in a world without the robot (the soft body touches nothing of it)."""
        self.object.despawn()
        self.robot.park()
        if not self.physics.deformable:  # a rigid world's gravity is zero during episodes (_weights_as_forces)
            self.client.setGravity(0.0, 0.0, self.physics.gravity_m_s2)
        self._spawn(obj, rng)
        self._weights = self._weights_as_forces()

    def _spawn(self, obj: SceneObject, rng: np.random.Generator) -> None:
        self.object = obj
        obj.spawn(self.client, rng)
        self._settle()

    def _settle(self) -> None:
        """Let the object come to rest on its support before the robot is placed and the episode's clock starts."""
        for _ in range(int(round(SETTLE_S / self.physics.time_step_s))):
            self._step_simulation()
        self.object.mark_rest()

    def _weights_as_forces(self) -> LinkForces | None:
        """In a rigid world: zero gravity, the objects' weights as forces, no compensation needed for the robot.

        The same physics as gravity plus the robot's compensation, for a fifth of a rigid task's Python time
        (vt_gym.sim.gravity). A deformable world keeps its gravity (FEM nodes take no per-node forces).
        """
        if self.physics.deformable:
            return None
        weights = object_weights(self.client, self.robot.body_ids, self.physics.gravity_m_s2)
        self.client.setGravity(0.0, 0.0, 0.0)
        self.robot.gravity_compensation = None
        return weights

    def add_substep_hook(self, hook: SubstepHook) -> None:
        """Call ``hook(grip, dt)`` after every physics substep of this episode (cleared by the next ``load``)."""
        self._hooks.append(hook)

    def start_episode(self) -> None:
        """Take the first readings once the task has placed the robot (observation and info of ``reset``)."""
        self._read_robot()
        self.grip = self._measure_grip()
        self.ee_force_n = np.array(self.robot.impedance.reaction_n)

    # ------------------------------------------------------------------ stepping
    def step(self) -> None:
        """One control step: ``physics.substeps`` physics steps with the gripper drive and the object's events."""
        robot, obj, weights, hooks = self.robot, self.object, self._weights, self._hooks
        robot.command_arm()
        dt = self.physics.time_step_s
        step_simulation = self._step_simulation
        for _ in range(self.physics.substeps):
            robot.actuate()
            if weights is not None:
                weights.apply()
            step_simulation()
            self.grip = grip = self._measure_grip()
            obj.on_physics_step(grip, dt)
            for hook in hooks:
                hook(grip, dt)
        # the impedance's reaction at the last physics step: the counterpart of the Franka's end-effector force
        # estimate (at rest it equals the contact forces on the hand; moving, it includes the hand's inertia)
        self.ee_force_n = np.array(robot.impedance.reaction_n)
        self._read_robot()
        self._check_unstable()

    def _measure_grip(self) -> GripState:
        """Contact forces every substep (the break tests need their peaks); finger geometry once per control step."""
        body = self.object.grasped_body()
        normal, self.contact_force_n = self.robot.finger_contact(body)
        touches = self.robot.pad_touches(body) if self.object.uses_pad_touches and body >= 0 else None
        return GripState(normal, self._closing_axis, self._finger_positions, touches)

    def _read_robot(self) -> None:
        """The robot's measurements of this control step (read by the task, the observation and the info)."""
        self.reading = reading = self.robot.read()
        self.width_m = reading.width_m
        (lx, ly, lz), (rx, ry, rz) = p_left, p_right = reading.gel_positions_m
        ax, ay, az = rx - lx, ry - ly, rz - lz
        norm = math.sqrt(ax * ax + ay * ay + az * az)
        self._closing_axis = np.array([ax / norm, ay / norm, az / norm]) if norm > 1e-9 else np.array([0.0, 1.0, 0.0])
        self._finger_positions = np.array([p_left, p_right])

    def _check_unstable(self) -> None:
        """NaN or runaway velocities of the robot mark the scene unstable instead of returning garbage."""
        r: RobotReading = self.reading
        speeds = [abs(v) for v in (*r.hand_velocity_m_s, *r.finger_velocities_m_s)]
        values = [*r.finger_positions_m, *speeds, *r.gel_positions_m[0], *r.gel_positions_m[1]]
        # max() and comparisons let NaN through; math.isfinite does not
        if not all(map(math.isfinite, values)) or max(speeds) > MAX_ROBOT_SPEED_M_S:
            self.unstable_cause = self.unstable_cause or "robot state not finite or moving implausibly fast"
        elif not all(map(math.isfinite, self.grip.normal_forces_n.tolist())):
            self.unstable_cause = self.unstable_cause or "contact force not finite"

    # ------------------------------------------------------------------ readings
    def instability(self, status: ObjectStatus) -> str:
        """Why the world is unstable this step ('' if it is not): the robot's state first, then the object's."""
        if self.unstable_cause or not status.unstable:
            return self.unstable_cause
        return self.object.unstable_cause or "object state not finite"

    def object_status(self) -> ObjectStatus:
        return self.object.status()

    def object_position_m(self) -> tuple[float, float, float]:
        """World position of the manipulated body's base (plain floats: read twice per control step)."""
        return self._base_pose(self.object.grasped_body())[0]

    def grasp_point_m(self) -> np.ndarray:
        return self.object.grasp_point()

    def gel_contact_patches(self) -> tuple[GelPatch, GelPatch]:
        """What each gel pad [left, right] touches of the grasped body at the last substep (the slip ground truth)."""
        return self.robot.gel_contact_patches(self.object.grasped_body())

    @property
    def ee_position_m(self) -> tuple[float, float, float]:
        return self.reading.ee_position_m

    def gel_links(self) -> Sequence[int]:
        return self.robot.gel_links

    def pad_links(self) -> Sequence[int]:
        """The links behind the gels [left, right] that take their contact forces."""
        return self.robot.pad_links

    def depth_camera(self, eye_m: Sequence[float], look_at_m: Sequence[float], **intrinsics: float) -> DepthCamera:
        """An RGB-D camera in this world (the grasp pipeline's; ``intrinsics`` as ``DepthCamera``'s keywords)."""
        return DepthCamera(self.client, tuple(eye_m), tuple(look_at_m), **intrinsics)

    def render(self, target_m: np.ndarray) -> np.ndarray:
        """An RGB view of the workspace (TinyRenderer) looking at ``target_m``."""
        from vt_gym.sim.scene_view import render_scene

        return render_scene(self.client, target_m)

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        if self.robot is not None:
            self.robot.close()
        try:
            self.client.disconnect()
        except Exception:  # noqa: BLE001 - already gone
            pass
