"""The Franka Panda with a DIGIT on each finger: a compliant hand on a kinematic arm, the gripper, measurements.

The physical robot is the hand: panda_hand as the base of a free multibody with the two DIGIT fingers of
``urdf/digit_fingers.urdf.xml`` on their prismatic joints (vt_gym.sim.panda_urdf). A Cartesian impedance
(vt_gym.sim.impedance) pulls its TCP to the commanded pose every physics step, as the Franka's Cartesian impedance
controller pulls its end-effector, saturated by the Panda's joint torque limits; the hand's weight is compensated as
the Franka compensates its payload. The arm is kinematic (vt_gym.sim.arm): joint positions from IK on the commanded
pose within the joint limits, drawn, never in the contact solve. So the hand gives way to what it touches (it
centres on an off-centre object as the real, impedance-controlled robot does) and Bullet's contact solve sees a
3-link body instead of the 9-joint arm.

The gripper is driven like the Franka hand (vt_gym.sim.franka_hand): a width command approached at a bounded speed,
pressing with a force that grows with the remaining width error (``finger_drive_stiffness_n_m``, the series
compliance of drive and sensor mount) up to ``max_finger_force_n`` (libfranka's ``move``); with
``gripper_command="grasp"``, once the fingers are blocked the hand holds a force instead, which a narrower command
raises up to the force limit, whatever the width (libfranka's ``grasp``). The gel pads give under load through their
contact stiffness, so the measured width keeps shrinking while the gripper tightens on a rigid object.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
import pybullet

from vt_gym.sim.arm import ARM_JOINTS, REST_POSE, KinematicArm
from vt_gym.sim.client import BulletClient, bound
from vt_gym.sim.contact_truth import NO_PATCH, GelPatch
from vt_gym.sim.franka_hand import (
    GRASP_EPSILON_M,
    GRASP_FORCE_SOURCES,
    GRIPPER_COMMANDS,
    GraspDrive,
    MoveDrive,
    grasp_force_span_m,
)
from vt_gym.sim.gel_law import ELASTIC_LAYER, GEL_MODELS
from vt_gym.sim.gravity import LinkForces, weighted_links
from vt_gym.sim.impedance import CartesianImpedance
from vt_gym.sim.kinematics import rotation_error
from vt_gym.sim.objects_base import NO_PAD_TOUCH, PadTouch
from vt_gym.sim.panda_urdf import FINGER_JOINTS, HAND_ROTATIONAL_INERTIA_KG_M2, TCP_OFFSET_M, assembled_urdf
from vt_gym.validation.params import Params, choice, number, vector

__all__ = ["ARM_JOINTS", "DOWNWARD_ORIENTATION", "FINGER_JOINTS", "MAX_WIDTH_M", "PandaDigit", "REST_POSE",
           "RobotParams", "RobotReading", "WORKSPACE_HIGH_M", "WORKSPACE_LOW_M",
           "width_command_low_m"]

SIDES = ("left", "right")
# Torsional friction of the gel's contact patch, (2/3) a per unit of the object's friction coefficient for a patch of
# radius a ~ 7.5 mm; PyBullet multiplies it with the object's spinning friction, which objects set to their own
# lateral friction coefficient, giving mu * 0.005 m: the grasp resists pivoting as a finite soft patch does.
GEL_SPINNING_FRICTION_M = 0.005
# Gripper pointing straight down: hand +z along world -z (rotation of pi about world x).
DOWNWARD_ORIENTATION = (1.0, 0.0, 0.0, 0.0)
MAX_WIDTH_M = 0.08  # Franka Hand stroke, 80 mm (datasheet)
FINGER_CENTRING_N_M = 200.0  # weak coupling of the two finger positions: 0.2 N per mm of asymmetry
# A commanded pose counts as reached when the arm's IK puts the TCP this close to it (a control step's differential
# IK leaves a few um, an exact Newton step 1e-8 m); farther means out of reach or past a joint limit.
REACH_TOLERANCE_M = 1e-3
REACH_TOLERANCE_RAD = 0.01
# The box (world, m) the end-effector target is clipped to: +-0.3 m around the task objects at the origin, from 5 mm
# above the table (the fingertips stay off it) to 0.5 m (a choice: every task's motion and the bunch's moves fit).
WORKSPACE_LOW_M = (-0.3, -0.3, 0.005)
WORKSPACE_HIGH_M = (0.3, 0.3, 0.5)


@dataclass(frozen=True)
class RobotParams(Params):
    """Physical parameters of the DIGIT gripper; every one can be overridden through gym.make kwargs.

    gel_contact_stiffness_n_m: stiffness of the gel per PyBullet contact point (PyBullet applies it at each point
        of a contact manifold, so the effective stiffness depends on the contact). Measured with the default 5e3:
        the gel gives 1.6 mm per side at 8 N on the flat connector and 1.8 mm at 54 N on the egg, "a millimetre or
        two" at the Franka hand's grasp forces (issue #2), the order of a DIGIT's 3 mm silicone gel.
    gel_contact_damping_n_s_m: about critical damping of a 0.1 kg finger on that stiffness (2 sqrt(k m) ~ 45).
    gel_friction: silicone elastomer on dry surfaces, about 1 (PyBullet multiplies it with the object's value,
        so an object's own friction coefficient is the effective one).
    finger_drive_stiffness_n_m: force per metre of remaining width error per finger (half the width error); 4000 N/m
        makes the paper's 1 mm tightening step add about 2 N of grip per finger, so the number of tightenings grows
        with the force a task needs. A choice, set before any Table I run and not measured on a Franka Hand (it
        stands for drive, finger and mount compliance); it sets how much grip each tightening adds, so it shapes
        every slip count.
    max_finger_force_n: 70 N, the Franka Hand's continuous grasping force (datasheet).
    max_gripper_speed_m_s: 0.05 m/s width change, the Franka Hand's maximum speed (datasheet 50 mm/s).
    max_ee_speed_m_s: Cartesian speed limit of the end-effector target; 0.1 m/s keeps IK tracking smooth.
    cartesian_stiffness_n_m: translational stiffness of the hand's Cartesian impedance, 3000 N/m, the stiffest the
        Franka's Cartesian impedance takes (libfranka ``setCartesianImpedance``: 10-3000 N/m; its examples' default
        behaviour uses 3000): the hand gives 0.33 mm per newton, 2.3 mm under the rough connector's 7 N.
    rotational_stiffness_nm_rad: rotational stiffness, 300 Nm/rad, likewise the Franka's maximum (1-300 Nm/rad).
        The damping of both is critical, D = 2 sqrt(K m) (libfranka's cartesian_impedance_control example); the
        values keep the explicit spring-damper stable at the physics step (vt_gym.sim.impedance).
    base_position_m: where the arm stands (world, m); the task objects sit around the origin.
    gel_model: which gel model the DIGIT images share with the pads (docs/gel.md). "elastic_layer" (the default):
        the DIGIT renders the indentation that the elastic-layer law (vt_gym.sim.gel_law) turns into the physics'
        pad force (vt_gym.tactile.depth.law_imprint). "per_point_spring" (the model before it, kept to reproduce
        earlier results): the DIGIT renders the geometric overlap whatever the force. In both the pads give through
        Bullet's spring of ``gel_contact_stiffness_n_m`` per contact point, and the rough connector's ridges are
        image-only unless ``ridges_collide=True`` (vt_gym.sim.rigid.connector).
    gripper_command: how the action's width change drives the hand (vt_gym.sim.franka_hand, docs/robot.md). "move"
        (the default): a position command within the stroke, [0, 80 mm], through the drive's spring; on an object
        the grip stops growing once the command reaches 0. "grasp": a move until the fingers are blocked, then
        libfranka's grasp: a held force that each narrower command raises by ``finger_drive_stiffness_n_m`` / 2 per
        metre, up to ``max_finger_force_n``, whatever the width.
    grasp_force_from: what a narrower command asks a blocked grasp for. "command" (the default): the drive's
        stiffness / 2 times the command's change, 2 N per finger per mm whatever the object gives. "width": the
        move's spring force at the width the fingers have reached, ``finger_drive_stiffness_n_m`` / 2 x (width -
        command), never less than the force held (a grasp streamed from the measured width; docs/robot.md). Only
        read under ``gripper_command="grasp"``.
    grasp_epsilon_inner_m, grasp_epsilon_outer_m: the grasp's tolerance band around the width where the fingers
        were blocked (libfranka's defaults, 5 mm each); outside it ``info["gripper_grasping"]`` is False, as
        libfranka reports a failed grasp, and the hand keeps its force.

    Ranges: stiffness, damping and friction are non-negative (a stiffness of zero grips nothing); the force and speed
    limits stop at the Franka's own (datasheet: 140 N maximum grasping force, 0.05 m/s hand, 1.7 m/s Cartesian) with
    margin for a stronger hand; the base stays within 1.5 m of the workspace centre (the arm reaches 0.855 m).
    """

    gel_contact_stiffness_n_m: float = number(5.0e3, 0.0, 1e7, low_open=True)
    gel_contact_damping_n_s_m: float = number(45.0, 0.0, 1e5)
    gel_friction: float = number(1.0, 0.0, 3.0)
    finger_drive_stiffness_n_m: float = number(4000.0, 0.0, 1e7, low_open=True)
    max_finger_force_n: float = number(70.0, 0.0, 500.0, low_open=True)
    max_gripper_speed_m_s: float = number(0.05, 0.0, 0.5, low_open=True)
    max_ee_speed_m_s: float = number(0.1, 0.0, 1.7, low_open=True)
    base_position_m: tuple[float, float, float] = vector((-0.55, 0.0, 0.0), 3, -1.5, 1.5)
    cartesian_stiffness_n_m: float = number(3000.0, 0.0, 1e4, low_open=True)
    rotational_stiffness_nm_rad: float = number(300.0, 0.0, 1e3, low_open=True)
    gel_model: str = choice(ELASTIC_LAYER, GEL_MODELS)
    gripper_command: str = choice("move", GRIPPER_COMMANDS)
    grasp_force_from: str = choice("command", GRASP_FORCE_SOURCES)
    grasp_epsilon_inner_m: float = number(GRASP_EPSILON_M, 0.0, 0.08)
    grasp_epsilon_outer_m: float = number(GRASP_EPSILON_M, 0.0, 0.08)


def width_command_low_m(params: RobotParams) -> float:
    """The narrowest width command the gripper takes: 0 for a move; for a grasp, the command at which its force
    would reach the limit from a blocked width of 0 (vt_gym.sim.franka_hand.GraspDrive.command_floor_m)."""
    if params.gripper_command == "grasp":
        return -grasp_force_span_m(params.max_finger_force_n, params.finger_drive_stiffness_n_m)
    return 0.0


@dataclass(frozen=True)
class RobotReading:
    """What the env reads of the robot once per control step (world frame, SI units)."""

    hand_velocity_m_s: tuple[float, float, float]
    finger_positions_m: tuple[float, float]
    finger_velocities_m_s: tuple[float, float]
    gel_positions_m: tuple[tuple[float, float, float], tuple[float, float, float]]  # gel frame origins, left, right
    ee_position_m: tuple[float, float, float]  # the gel centre midpoint (panda_grasptarget)
    # gel frame orientations (x, y, z, w), left, right: the slip ground truth's (vt_gym.sim.contact_truth)
    gel_orientations_xyzw: tuple[tuple[float, float, float, float], tuple[float, float, float, float]]

    @property
    def width_m(self) -> float:
        """Measured gel-to-gel distance (the finger joint positions add up to it by construction of the URDF)."""
        return self.finger_positions_m[0] + self.finger_positions_m[1]


class PandaDigit:
    """The robot in one client, loaded once per env. Call ``reset`` at each episode start (``park`` while a new object
    settles).

    ``body_id`` is the hand (the multibody the DIGITs are mounted on, ``gel_links``, ``finger_contact``); the drawn
    arm, if any, is ``arm.body_id``. ``visuals``: load the visual meshes and the drawn arm, for a world that is drawn
    (a camera, ``render``); without them the load takes a tenth of the time and the physics is the same.
    ``workspace_m``: the (low, high) box ``apply_command`` clips the end-effector target to.

    The robot owns its command: ``reset`` (a teleport), ``apply_command`` (one control step), ``set_width_target``;
    ``ee_target_m``, ``width_target_m``, ``orientation`` and ``reset_residual`` are read-only, and ``reachable``
    answers whether the arm reaches a pose.
    """

    def __init__(self, client: BulletClient, params: RobotParams, time_step_s: float, visuals: bool = True,
                 workspace_m: tuple[Sequence[float], Sequence[float]] = (WORKSPACE_LOW_M, WORKSPACE_HIGH_M)) -> None:
        self.client = client
        self.workspace_m = (tuple(float(v) for v in workspace_m[0]), tuple(float(v) for v in workspace_m[1]))
        self.params = params
        self.time_step_s = time_step_s
        self.arm = KinematicArm(client, params.base_position_m, visuals)
        self.kinematics = self.arm.kinematics
        self.body_id = client.loadURDF(
            str(assembled_urdf("hand", visuals)), basePosition=(0.0, 0.0, 2.0),
            flags=pybullet.URDF_USE_INERTIA_FROM_FILE,
        )
        self.body_ids = tuple(b for b in (self.body_id, self.arm.body_id) if b is not None)
        infos = [client.getJointInfo(self.body_id, j) for j in range(client.getNumJoints(self.body_id))]
        names = {info[1].decode(): info[0] for info in infos}
        links = {info[12].decode(): info[0] for info in infos}
        self.finger_joints = [names[n] for n in FINGER_JOINTS]
        self.ee_link = links["panda_grasptarget"]
        self.hand_link = -1  # the hand is the base
        self.gel_links = [links[f"digit_{s}_gel"] for s in SIDES]
        self.pad_links = [links[f"digit_{s}_gel_pad"] for s in SIDES]
        self.housing_links = [links[f"digit_{s}_housing"] for s in SIDES]
        masses = weighted_links(client, self.body_id)
        self.mass_kg = sum(m for _, _, m in masses)
        self.impedance = CartesianImpedance(
            client, self.body_id, self.ee_link, stiffness_n_m=params.cartesian_stiffness_n_m,
            stiffness_nm_rad=params.rotational_stiffness_nm_rad, mass_kg=self.mass_kg,
            inertia_kg_m2=HAND_ROTATIONAL_INERTIA_KG_M2,
        )
        gravity = client.getPhysicsEngineParameters()["gravityAccelerationZ"]
        # Hold up the hand's weight, as the Franka's controller compensates its payload. Without it Bullet
        # solves the contacts with the velocity one step of gravity gives the hand before the impedance corrects
        # it: the pads then rub downwards on what they hold, pushing a fruit onto its stem at full kinetic friction
        # (measured with the joint-controlled arm: -1.5 N of stem tension on a grape squeezed with 1.5 N, 0 with
        # this term). An env whose world has no gravity (vt_gym.sim.gravity) sets it to None.
        self.gravity_compensation: LinkForces | None = LinkForces(client, masses, -gravity)
        self._link_states = bound(client, "getLinkStates")
        self._reset_joints = bound(client, "resetJointStatesMultiDof")
        self._reset_base = bound(client, "resetBasePositionAndOrientation")
        self._reset_velocity = bound(client, "resetBaseVelocity")
        self._read_links = [self.ee_link, *self.gel_links, self.ee_link]
        self._link_state = bound(client, "getLinkState")
        self._joint_states = bound(client, "getJointStates")
        self._motor_array = bound(client, "setJointMotorControlArray")
        self._contact_points = bound(client, "getContactPoints")
        # base link frame -> inertial (COM) frame of the hand: resetBasePositionAndOrientation places the latter
        self._base_inertial = client.getDynamicsInfo(self.body_id, -1)[3:5]
        # 0.7 x critical damping of the finger's moving mass on the drive stiffness: settles without ringing.
        moving_mass = sum(client.getDynamicsInfo(self.body_id, j)[0] for j in self.finger_joints) / 2
        drive_damping = 1.4 * float(np.sqrt(params.finger_drive_stiffness_n_m * moving_mass))
        self.gripper: MoveDrive = (
            GraspDrive(params.finger_drive_stiffness_n_m, drive_damping, params.max_finger_force_n, MAX_WIDTH_M,
                       time_step_s=time_step_s, epsilon_inner_m=params.grasp_epsilon_inner_m,
                       epsilon_outer_m=params.grasp_epsilon_outer_m, force_from=params.grasp_force_from)
            if params.gripper_command == "grasp"
            else MoveDrive(params.finger_drive_stiffness_n_m, drive_damping, params.max_finger_force_n, MAX_WIDTH_M)
        )
        self._finger_of_link = {
            link: i for i, pair in enumerate(zip(self.pad_links, self.housing_links)) for link in pair
        }
        self.last_contacts: tuple = ()
        self._configure_collisions_and_contacts()
        # (m, rad) pose error of the last reset within the joint limits: large when the pose is out of reach
        # The command (``apply_command``, ``set_width_target``, ``reset``); others read it through the properties.
        self._reset_residual: list[float] = [0.0, 0.0]
        self.gripper.reset(MAX_WIDTH_M)
        self._ee_target_m = np.zeros(3)
        self._orientation: tuple[float, ...] = DOWNWARD_ORIENTATION
        self._commanded_target: np.ndarray | None = None
        self.park()

    def _configure_collisions_and_contacts(self) -> None:
        c, p = self.client, self.params
        # a free body: no velocity damping of its own, the impedance's damper is the only one
        c.changeDynamics(self.body_id, -1, linearDamping=0.0, angularDamping=0.0)
        for pad in self.pad_links:
            c.changeDynamics(
                self.body_id,
                pad,
                contactStiffness=p.gel_contact_stiffness_n_m,
                contactDamping=p.gel_contact_damping_n_s_m,
                lateralFriction=p.gel_friction,
                spinningFriction=GEL_SPINNING_FRICTION_M,
                rollingFriction=0.0,
                frictionAnchor=1,
            )
        for housing in self.housing_links:
            c.changeDynamics(self.body_id, housing, lateralFriction=0.5)
        for joint in self.finger_joints:
            # Free the default velocity motor so our drive law below is the only actuator.
            c.setJointMotorControl2(self.body_id, joint, pybullet.VELOCITY_CONTROL, force=0.0)
            c.changeDynamics(self.body_id, joint, jointDamping=0.0, linearDamping=0.0, angularDamping=0.0)

    # ---------------------------------------------------------------- reset and control
    @property
    def arm_joint_positions_rad(self) -> np.ndarray:
        """The kinematic arm's commanded joint positions (rad, panda_joint1-7), within the Panda's limits."""
        return self.arm.q_rad.copy()

    @property
    def ee_target_m(self) -> np.ndarray:
        """The commanded gel centre midpoint (world, m), within the workspace; a copy."""
        return self._ee_target_m.copy()

    @property
    def width_target_m(self) -> float:
        """The gripper's width target (m), within [0, MAX_WIDTH_M] when set by ``apply_command``."""
        return self.gripper.command_m

    @property
    def orientation(self) -> tuple[float, ...]:
        """The commanded hand quaternion (x, y, z, w) the IK keeps."""
        return self._orientation

    @property
    def reset_residual(self) -> tuple[float, float]:
        """(m, rad) pose error of the last reset within the joint limits: large when the pose is out of reach."""
        return (self._reset_residual[0], self._reset_residual[1])

    def park(self) -> None:
        """The arm upright above its base (every joint at zero), the hand at its flange, fingers closed, still: where
        the robot waits while a new object is spawned and settles, far from it. Always the same state, so the settle
        does not depend on where the last episode left the robot. Nothing holds the hand during a settle (its 0.25 s
        are bare physics steps): in a world with gravity it falls about 0.3 m there, touching nothing, and ``reset``
        teleports it."""
        self.arm.park()
        position, orientation = self.arm.tcp_pose()
        self._place_hand(position, orientation, 0.0)
        self.impedance.set_target(position, orientation, self.arm.jacobian())
        self._commanded_target = None

    def reset(
        self, ee_position_m: np.ndarray, width_m: float, orientation: tuple[float, float, float, float] | None = None
    ) -> None:
        """Teleport to the arm configuration with the gel centre midpoint at ``ee_position_m``, gripper open.

        ``orientation``: hand quaternion (x, y, z, w) kept by the IK from now on; None = DOWNWARD_ORIENTATION (every
        single-object task). A grasp sampler's pose (e.g. a side grasp in a grape bunch) passes its own. The hand is
        placed where the arm's joints reach (``reset_residual`` says how far that is from the pose) and held there.
        """
        self._orientation = DOWNWARD_ORIENTATION if orientation is None else tuple(float(v) for v in orientation)
        self.arm.place(np.asarray(ee_position_m, float), self._orientation)
        self._reset_residual = list(self.arm.reach_residual)
        position, quaternion = self.arm.tcp_pose()
        self._place_hand(position, quaternion, width_m / 2.0)
        self.impedance.set_target(position, quaternion, self.arm.jacobian())
        self._ee_target_m = np.asarray(ee_position_m, dtype=float).copy()
        self.gripper.reset(width_m)
        self._commanded_target = self._ee_target_m.copy()

    def apply_command(self, command: Sequence[float], ee_step_m: float, width_step_m: float,
                      orientation: Sequence[float] | None = None) -> None:
        """One control step's command: ``(dx, dy, dz, dwidth)`` in units of ``ee_step_m`` and ``width_step_m``.

        The end-effector target moves by ``(dx, dy, dz) * ee_step_m`` and is clipped to the workspace box
        (``workspace_m``, by default WORKSPACE_LOW_M/HIGH_M); the width target changes by ``dwidth * width_step_m``
        within [``gripper.command_floor_m``, MAX_WIDTH_M] (the floor is 0 for a move; a grasp's is where its force
        reaches the limit).
        The command is not clipped to [-1, 1] here (the env clips the policy's action; a task's scripted move is its
        own). ``orientation``: a new hand quaternion (x, y, z, w), e.g. a scripted turn; None keeps the current one.
        The arm follows at the next ``command_arm``. Plain floats: NumPy's per-call cost on 4 numbers would be a few
        percent of a step.
        """
        dx, dy, dz, dw = command
        low, high = self.workspace_m
        if orientation is not None:
            self._orientation = orientation  # type: ignore[assignment]
        self._ee_target_m = np.array([min(max(t + d * ee_step_m, lo), hi) for t, d, lo, hi in zip(
            self._ee_target_m.tolist(), (dx, dy, dz), low, high)])
        self.gripper.change(dw * width_step_m)

    def set_width_target(self, width_m: float) -> None:
        """Set the gripper's width target at once (the drive approaches it at its bounded speed), as libfranka's
        ``move(width)``; e.g. the bunch's transit opening the gripper to a grasp's opening."""
        self.gripper.set(width_m)

    def reachable(self, position_m: np.ndarray, orientation: Sequence[float], tolerance_m: float,
                  tolerance_rad: float) -> bool:
        """Whether the arm reaches the pose within its joint limits: the IK of a ``reset`` there (which solves inside
        the limits, vt_gym.sim.kinematics clips every step, so a pose outside them shows as a position or orientation
        error), the hand placed where the joints reach, at the current width target.

        The probe teleports the robot: a caller probing between control steps puts it back with ``reset`` (the
        bunch's plan does, at its park pose), which places it wherever it was placed before, whatever was probed.
        """
        position = np.asarray(position_m)
        self.reset(position, self.gripper.command_m, orientation=tuple(orientation))  # type: ignore[arg-type]
        error = float(np.linalg.norm(self.ee_position_m() - position))
        return error < tolerance_m and self._reset_residual[1] < tolerance_rad

    def _place_hand(self, tcp_position_m: Sequence[float], tcp_orientation: Sequence[float], finger_m: float) -> None:
        """Teleport the hand, at rest, with its TCP at the pose and both fingers at ``finger_m``."""
        c = self.client
        base_position, _ = c.multiplyTransforms(tcp_position_m, tcp_orientation, (0.0, 0.0, -TCP_OFFSET_M),
                                                (0.0, 0.0, 0.0, 1.0))
        com_position, com_orientation = c.multiplyTransforms(base_position, tcp_orientation, *self._base_inertial)
        self._reset_base(self.body_id, com_position, com_orientation)
        self._reset_velocity(self.body_id, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        self._set_joints(self.finger_joints, [finger_m] * 2)
        self.impedance.rest()

    def _set_joints(self, joints: list[int], positions: Sequence[float] | None) -> None:
        """Teleport ``joints`` to ``positions`` (None: zeros) at rest, in one command (one forward kinematics pass;
        the same state as a resetJointState per joint, which cost most of a reset)."""
        values = [[0.0]] * len(joints) if positions is None else [[float(q)] for q in positions]
        self._reset_joints(self.body_id, joints, targetValues=values, targetVelocities=[[0.0]] * len(joints))

    def command_arm(self) -> None:
        """The impedance's equilibrium for the Cartesian target; called once per control step.

        The arm's joints follow the target by differential IK (vt_gym.sim.arm), as the Franka's Cartesian motion
        generator integrates its command, and the hand is pulled to the TCP pose they reach. A target they do not
        reach within REACH_TOLERANCE_M / _RAD (out of reach, or past a joint limit) is refused: ``ee_target_m`` goes
        back to the last reachable one and the arm and hand stay there. While the target stays where it was
        (holding, closing, tightening) the equilibrium stands as it is.
        """
        if self._commanded_target is not None and np.array_equal(self._commanded_target, self._ee_target_m):
            return
        target = np.array(self._ee_target_m, dtype=float)
        last_q = self.arm.q_rad
        position, orientation, reachable = self._track(target, self._orientation)
        if not reachable and self._commanded_target is not None:
            # out of reach or past a joint limit: the command is held at the last reachable pose
            self.arm.hold(last_q)
            self._ee_target_m = self._commanded_target.copy()
            return
        self._commanded_target = target
        self.impedance.set_target(position, orientation, self.arm.jacobian())

    def _track(self, target_m: np.ndarray,
               orientation: tuple[float, ...]) -> tuple[np.ndarray, tuple[float, ...] | np.ndarray, bool]:
        """The arm's joints follow a moved command (differential IK): the TCP pose they reach, and whether that is
        the command (within REACH_TOLERANCE_M / _RAD).

        After an exact Newton step, where it put the TCP says whether the command is reachable. Otherwise the last
        inverse followed a move of under 2 mm since an exact step, within the joint limits: the joints reach the
        target to a few um (vt_gym.sim.kinematics), no forward kinematics needed.
        """
        if not self.arm.track(target_m, orientation):
            return target_m, orientation, True
        position, reached = self.arm.tcp_pose()
        reachable = not (np.linalg.norm(position - target_m) > REACH_TOLERANCE_M
                         or np.linalg.norm(rotation_error(orientation, reached.tolist())) > REACH_TOLERANCE_RAD)
        return position, reached, reachable

    def follows(self, poses: Iterable[tuple[np.ndarray, tuple[float, ...]]]) -> bool:
        """Whether the arm's differential IK follows these commanded poses (one per control step, as ``command_arm``
        would) from its present joints without refusing one: a move checked before it is made. Only the kinematic
        twin moves; the joints are put back and the differential IK starts afresh, as after a ``reset``."""
        start_q = self.arm.q_rad
        self.arm.hold(start_q)
        try:
            return all(self._track(np.asarray(position, dtype=float), orientation)[2]
                       for position, orientation in poses)
        finally:
            self.arm.hold(start_q)

    def actuate(self) -> None:
        """Everything the robot applies before a physics step: the finger drive, the impedance's wrench on the hand,
        and the hand's weight compensation (in a world with gravity)."""
        self.drive_gripper()
        self.impedance.apply()
        if self.gravity_compensation is not None:
            self.gravity_compensation.apply()

    def drive_gripper(self) -> None:
        """The finger drive law, applied every physics substep (see the module docstring).

        One drive for both fingers, as the Franka hand's single motor: both push with the same force (``move``:
        F = k (w_target - w) / 2 - c v, clipped to the force limit; ``grasp``: vt_gym.sim.franka_hand), applied as
        a joint force so the contact
        solver balances exactly that force (a velocity motor's force is only what the iterative solver reaches,
        well below its cap in a stiff grasp). The fingers are coupled through the drive, not a rigid gear: a weak
        centring term FINGER_CENTRING_N_M (q_right - q_left) keeps them symmetric in free motion, while in contact
        both press with the same force, as a single motor through a differential would. (A stiff gear constraint
        made the leading finger shove light objects aside before the other arrived.)
        """
        states = self._joint_states(self.body_id, self.finger_joints)
        width = states[0][0] + states[1][0]
        force = self.gripper.finger_force_n(width, 0.5 * (states[0][1] + states[1][1]))
        centring = FINGER_CENTRING_N_M * (states[1][0] - states[0][0])
        self._motor_array(
            self.body_id, self.finger_joints, pybullet.TORQUE_CONTROL, forces=[force + centring, force - centring]
        )

    # ---------------------------------------------------------------- measurements
    def ee_position_m(self) -> np.ndarray:
        return np.array(self._link_state(self.body_id, self.ee_link, computeForwardKinematics=True)[4])

    def gel_poses(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """World (position, quaternion xyzw) of the two gel frames."""
        out = []
        for link in self.gel_links:
            s = self._link_state(self.body_id, link, computeForwardKinematics=True)
            out.append((np.array(s[4]), np.array(s[5])))
        return out

    def read(self) -> RobotReading:
        """The control step's measurements in two PyBullet calls (one forward-kinematics pass)."""
        links = self._link_states(self.body_id, self._read_links, computeLinkVelocity=1, computeForwardKinematics=1)
        (q_left, v_left, *_), (q_right, v_right, *_) = self._joint_states(self.body_id, self.finger_joints)
        left, right = links[1], links[2]
        return RobotReading(
            hand_velocity_m_s=links[0][6],
            finger_positions_m=(q_left, q_right),
            finger_velocities_m_s=(v_left, v_right),
            gel_positions_m=(left[4], right[4]),
            ee_position_m=links[3][4],
            gel_orientations_xyzw=(left[5], right[5]),
        )

    def finger_contact(self, other_body: int) -> tuple[np.ndarray, np.ndarray]:
        """Per-finger normal force (N) on ``other_body`` and the total contact force vector (N) the fingers feel.

        The contact points stay in ``last_contacts`` (the slip ground truth reads the last substep's once per step).
        """
        normal = [0.0, 0.0]
        tx = ty = tz = 0.0
        finger_of_link = self._finger_of_link
        self.last_contacts = contacts = self._contact_points(bodyA=self.body_id, bodyB=other_body)
        for cp in contacts:
            side = finger_of_link.get(cp[3])
            if side is None:
                continue
            fn, n, f1, d1, f2, d2 = cp[9], cp[7], cp[10], cp[11], cp[12], cp[13]
            normal[side] += fn
            tx += fn * n[0] + f1 * d1[0] + f2 * d2[0]
            ty += fn * n[1] + f1 * d1[1] + f2 * d2[1]
            tz += fn * n[2] + f1 * d1[2] + f2 * d2[2]
        return np.array(normal), np.array([tx, ty, tz])

    def close(self) -> None:
        self.arm.close()

    def pad_touches(self, body: int) -> tuple[PadTouch, PadTouch]:
        """Each gel pad's link frame now and its contacts with ``body`` at the last ``finger_contact`` (what an FEM
        body needs to keep its nodes where they stuck on the pads, vt_gym.sim.fruits.stiction)."""
        points = [tuple((cp[6], cp[7]) for cp in self.last_contacts if cp[3] == pad and cp[2] == body and cp[9] > 0.0)
                  for pad in self.pad_links]
        if not points[0] and not points[1]:  # nothing to hold: no frame needed (most steps of an approach)
            return NO_PAD_TOUCH, NO_PAD_TOUCH
        states = self._link_states(self.body_id, self.pad_links, computeForwardKinematics=1)
        left, right = (PadTouch(state[4], pybullet.getMatrixFromQuaternion(state[5]), pad_points)
                       for state, pad_points in zip(states, points))
        return left, right

    def gel_contact_patches(self, body: int) -> tuple[GelPatch, GelPatch]:
        """What each gel pad touches of ``body`` at the last ``finger_contact`` (contact points with a normal force
        only; the housings are not the sensor). Unrolled per pad: it runs every control step."""
        if body < 0:  # getContactPoints' bodyB=-1 means every body: no grasped body, no patch
            return NO_PATCH, NO_PATCH
        left_pad, right_pad = self.pad_links
        lf = lx = ly = lz = rf = rx = ry = rz = 0.0
        left: list = []
        right: list = []
        for cp in self.last_contacts:
            fn = cp[9]
            if not fn > 0.0 or cp[2] != body:
                continue
            link, p = cp[3], cp[6]
            if link == left_pad:
                lf += fn
                lx += fn * p[0]
                ly += fn * p[1]
                lz += fn * p[2]
                left.append((fn, p))
            elif link == right_pad:
                rf += fn
                rx += fn * p[0]
                ry += fn * p[1]
                rz += fn * p[2]
                right.append((fn, p))
        return (GelPatch(lf, (lx / lf, ly / lf, lz / lf), left) if left else NO_PATCH,
                GelPatch(rf, (rx / rf, ry / rf, rz / rf), right) if right else NO_PATCH)
