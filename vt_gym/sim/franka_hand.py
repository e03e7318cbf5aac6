"""The Franka Hand's finger drive: libfranka's ``move`` (position) and ``grasp`` (force), as one force per finger.

The hand has one motor for both fingers. libfranka drives it with two commands (franka::Gripper):

* ``move(width, speed)``: position control. Here a spring of ``stiffness_n_m`` per finger on half the width error (the
  series compliance of drive, finger and mount), with damping, up to the force limit. The width command stays within
  the stroke, [0, 80 mm]: a move narrower than an object stops at the object, with the spring's force.
* ``grasp(width, speed, force, epsilon_inner, epsilon_outer)``: the fingers close at ``speed`` until blocked, then
  hold ``force`` whatever the width, up to 70 N continuous (the hand's datasheet). The grasp succeeds while the width
  stays within [width - epsilon_inner, width + epsilon_outer] (libfranka's defaults: 5 mm each side).

The env's action is a width *command* change (vt_gym.environment.env), so both commands are reached through it, as
franka_ros's ``gripper_action`` server reaches them from one width goal (a wider goal is a ``move``, a narrower one a
``grasp``). ``GraspDrive`` does the same: closing is a ``move`` until the fingers are blocked (they push on something
and have stalled), then a ``grasp`` whose width is where they were blocked and whose force grows with the command
below it, by the drive's stiffness (a command 1 mm narrower asks for ``stiffness_n_m`` x 0.5 mm more force per
finger: ``force_from="command"``). With ``force_from="width"`` a narrower command asks instead for the force the
``move``'s spring would press with at the width the fingers have reached, never less than the grasp holds: a grasp
streamed from the measured width, so that an object that gives under the held force gets less added force per
command than a rigid one, as it does under ``move``. Nothing clamps it at a width command of 0: it asks for more
force until the force limit, and the command's floor is where it reaches it. An opening command asks for less force,
and where that reaches 0 it is a move again: the grasp is released. docs/robot.md ("Gripper") says why the paper's
"close by 0.001 m" maps onto this grasp.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["GRASP_CONTACT_FORCE_N", "GRASP_EPSILON_M", "GRASP_FORCE_SOURCES", "GRASP_STALL_SPEED_M_S",
           "GRASP_STALL_TIME_S", "GRIPPER_COMMANDS", "GraspDrive", "MoveDrive", "grasp_force_span_m"]

GRIPPER_COMMANDS = ("move", "grasp")
# What a narrower command asks a blocked grasp for (GraspDrive.force_from): "command", the drive's stiffness times the
# command's change; "width", the move's spring force at the measured width and the new command.
GRASP_FORCE_SOURCES = ("command", "width")
# libfranka's default grasp tolerance, epsilon_inner = epsilon_outer = 0.005 m (franka::Gripper::grasp).
GRASP_EPSILON_M = 0.005
# The fingers count as blocked once the drive pushes on something with this force per finger beyond what its own
# damping takes at the fingers' speed: the hand's own estimate of a contact, from its motor (a choice, set before any
# run: the Franka Hand does not document its threshold; 1 N is a twentieth of frankx's default grasp force, 20 N).
GRASP_CONTACT_FORCE_N = 1.0
# ... while the fingers have stood still (each slower than this) for GRASP_STALL_TIME_S. Fitted to a squeeze trial
# (not to any result): without it a drive starting from rest at full speed pushes harder than the threshold for a
# moment before its fingers move, and counted as blocked in free air. 1 mm/s is below the paper's 1.5 mm/s closing.
GRASP_STALL_SPEED_M_S = 0.001
# Fitted to the same squeeze trial (not to any result): two physics steps at the rigid tasks' 1/120 s.
GRASP_STALL_TIME_S = 0.01


def grasp_force_span_m(max_force_n: float, stiffness_n_m: float) -> float:
    """How far below its zero-force command a grasp's command goes before its force reaches the limit (m)."""
    return 2.0 * max_force_n / stiffness_n_m


@dataclass
class MoveDrive:
    """``move``: the series-compliance spring to the width command within the stroke (the drive before ``grasp``)."""

    stiffness_n_m: float
    damping_n_s_m: float
    max_force_n: float
    max_width_m: float
    command_m: float = 0.0

    @property
    def command_floor_m(self) -> float:
        """The narrowest width command: the end of the stroke."""
        return 0.0

    @property
    def grasping(self) -> bool:
        return False

    @property
    def grasp_force_n(self) -> float:
        return 0.0

    def reset(self, width_m: float) -> None:
        self.command_m = float(width_m)

    def change(self, delta_m: float) -> None:
        """The action's width change: the command moves within [floor, stroke]."""
        self.command_m = min(max(self.command_m + delta_m, self.command_floor_m), self.max_width_m)

    def set(self, width_m: float) -> None:
        """A ``move(width)`` at once (the drive approaches it at its bounded force)."""
        self.command_m = float(width_m)

    def finger_force_n(self, width_m: float, velocity_m_s: float) -> float:
        """Per-finger joint force (N, positive opens) for the measured width and closing velocity."""
        force = self.stiffness_n_m * (self.command_m - width_m) / 2.0 - self.damping_n_s_m * velocity_m_s
        return min(self.max_force_n, max(-self.max_force_n, force))


@dataclass
class GraspDrive(MoveDrive):
    """``move`` until blocked, then ``grasp``: a force held whatever the width (see the module docstring)."""

    time_step_s: float = 1.0 / 480.0  # the physics step the drive is applied at (the stall time counts in it)
    epsilon_inner_m: float = GRASP_EPSILON_M
    epsilon_outer_m: float = GRASP_EPSILON_M
    force_from: str = "command"  # one of GRASP_FORCE_SOURCES (the module docstring)
    stalled_s: float = 0.0
    # The grasp, once the fingers are blocked (None while moving): its width (where they were blocked; the epsilon
    # band's centre) and the command at which its force would be 0 (the force grows below it by the stiffness).
    grasp_width_m: float | None = None
    zero_force_command_m: float = 0.0
    last_width_m: float = 0.0

    @property
    def command_floor_m(self) -> float:
        """Narrower than this the grasp could not ask for more force; while moving, the end of the stroke."""
        if self.grasp_width_m is None:
            return 0.0
        return self.zero_force_command_m - grasp_force_span_m(self.max_force_n, self.stiffness_n_m)

    @property
    def grasping(self) -> bool:
        """Whether a grasp holds and succeeds by libfranka's rule: the width within the epsilon band of its width."""
        g = self.grasp_width_m
        return g is not None and g - self.epsilon_inner_m <= self.last_width_m <= g + self.epsilon_outer_m

    @property
    def grasp_force_n(self) -> float:
        """The force per finger the grasp holds (N); 0 while moving."""
        if self.grasp_width_m is None:
            return 0.0
        force = self.stiffness_n_m * (self.zero_force_command_m - self.command_m) / 2.0
        return min(self.max_force_n, max(0.0, force))

    def reset(self, width_m: float) -> None:
        super().reset(width_m)
        self.grasp_width_m, self.last_width_m, self.stalled_s = None, float(width_m), 0.0

    def change(self, delta_m: float) -> None:
        """Closing asks a grasp for more force; opening asks for less, and past zero force it is a move again."""
        before_m = self.command_m
        super().change(delta_m)
        closed_m = self.command_m - before_m
        if self.grasp_width_m is not None and closed_m < 0.0 and self.force_from == "width":
            # The spring's force at the measured width, k/2 (width - command), with the zero-force command at that
            # width: at most what "command" asks (the zero stays), at least the force held (the zero moves with
            # the command).
            self.zero_force_command_m = max(min(self.last_width_m, self.zero_force_command_m),
                                            self.zero_force_command_m + closed_m)
        if self.grasp_width_m is not None and self.command_m >= self.zero_force_command_m:
            self.grasp_width_m, self.stalled_s = None, 0.0

    def set(self, width_m: float) -> None:
        self.grasp_width_m, self.stalled_s = None, 0.0
        super().set(width_m)

    def finger_force_n(self, width_m: float, velocity_m_s: float) -> float:
        self.last_width_m = width_m
        if self.grasp_width_m is None:
            force = super().finger_force_n(width_m, velocity_m_s)
            # -force is what the drive pushes with beyond its own damping: on an object, once the fingers stall
            pushing = self.command_m < width_m and -force > GRASP_CONTACT_FORCE_N
            stalled = pushing and abs(velocity_m_s) < GRASP_STALL_SPEED_M_S
            self.stalled_s = self.stalled_s + self.time_step_s if stalled else 0.0
            if self.stalled_s < GRASP_STALL_TIME_S - 1e-12:
                return force
            self.grasp_width_m = width_m
            self.zero_force_command_m = self.command_m - 2.0 * force / self.stiffness_n_m
        # the held force and the drive's damping (which may add to it while the fingers open)
        return -self.grasp_force_n - self.damping_n_s_m * velocity_m_s
