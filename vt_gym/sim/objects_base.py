"""The contract every manipulated object (rigid or FEM soft body) fulfils.

The env owns one object per task. The scene spawns it at the first reset; at a later one it restores the settled
world and ``rearm``s a ``restorable`` object, or ``despawn``s the old object and spawns a new one (vt_gym.sim.scene).
It calls ``on_physics_step`` after every physics substep (where events such as "unplugged", "detached" or "burst"
are decided from what PyBullet reports), and reads ``status`` at the end of each control step. Objects never read
the policy or the tactile images: data flows one way, scene -> env -> observation.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar, Protocol

import numpy as np

from vt_gym.sim.client import BulletClient

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class PadTouch:
    """One gel pad at a physics substep: its link frame in the world and its contacts with the grasped body.

    position_m: the pad link's origin (m). rotation: the pad-to-world rotation matrix's 9 entries, row-major (as
    PyBullet's getMatrixFromQuaternion gives them). points: (position on the body (m), contact normal) per contact.
    A pad with no points may carry no frame (``NO_PAD_TOUCH``).
    """

    position_m: Vec3
    rotation: tuple[float, ...]
    points: tuple[tuple[Vec3, Vec3], ...]


# A pad touching nothing: its frame is not read (nothing on it to hold).
NO_PAD_TOUCH = PadTouch((0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0), ())


@dataclass
class GripState:
    """What the gripper does to the object during one physics substep, measured by the robot.

    normal_forces_n: contact normal force of each finger's gel on the object [left, right], newtons.
    closing_axis: unit vector in the world frame from the left gel towards the right gel.
    finger_positions: world positions of the two gel-frame origins, shape (2, 3), metres.
    pad_touches: each gel pad's frame and contacts at this substep, for an object that holds its contact nodes
        (``uses_pad_touches``; vt_gym.sim.fruits.stiction); None otherwise.
    """

    normal_forces_n: np.ndarray
    closing_axis: np.ndarray
    finger_positions: np.ndarray
    pad_touches: tuple[PadTouch, PadTouch] | None = None


@dataclass
class ObjectStatus:
    """The object's physical events, which the task's success and failure tests read.

    unplugged: the plug has left its socket (pulled out by more than its insertion depth).
    lifted: the object is held between the gels and has risen by its ``lift_height_m``.
    carried: the fruit has come off its stem and is held ``success_distance_m`` from where it hung, or the plug is
        out of its socket and held ``carry_distance_m`` beyond.
    ``damage_cause`` is a short human text, '' if intact.
    """

    unplugged: bool = False
    lifted: bool = False
    carried: bool = False
    damaged: bool = False
    damage_cause: str = ""
    dropped: bool = False
    unstable: bool = False
    squeeze_force_n: float = 0.0
    peak_squeeze_force_n: float = 0.0
    compression_strain: float = 0.0
    extra: dict[str, float] = field(default_factory=dict)


class SceneObject(Protocol):
    """One manipulated object; see the module docstring for the call order.

    ``restorable``: the spawn draws nothing from the rng and an episode changes nothing restoreState does not put
    back but what ``rearm`` undoes (rigid objects); otherwise (soft bodies, rng-drawn layouts) every reset respawns.
    ``uses_pad_touches``: the object wants ``GripState.pad_touches`` (an extra PyBullet call per substep).
    """

    restorable: bool
    uses_pad_touches: bool
    PARAMETER_NAMES: ClassVar[tuple[str, ...]]  # its keyword parameters (gym.make overrides of the object group)
    unstable_cause: str  # why the object went unstable ('' if it did not, or if it gives no reason)

    def parameter_value(self, name: str) -> Any:
        """The value the object uses for its keyword parameter ``name`` (defaults resolved), None if it has none."""

    def grasped_body(self) -> int:
        """The PyBullet body the fingers act on: its contacts are the grip, its motion the task's progress."""

    def spawn(self, client: BulletClient, rng: np.random.Generator) -> None:
        """Create the object (and its socket, branch, ...) in the client's world."""

    def mark_rest(self) -> None:
        """Take the current (settled) pose as the rest pose that success, drop and damage are measured from."""

    def rearm(self) -> None:
        """(restorable) Undo what an episode changed beyond the bodies' states (a removed constraint, ...)."""

    def despawn(self) -> None:
        """(not restorable) Remove every body, anchor and constraint the spawn created from the world."""

    def grasp_point(self) -> np.ndarray:
        """World position (m) the gripper's gel centres should close on at the pre-grasp pose."""

    def on_physics_step(self, grip: GripState, dt: float) -> None:
        """Update events after one physics substep of ``dt`` seconds."""

    def status(self) -> ObjectStatus:
        """The object's current events."""

    # The slip ground truth (vt_gym.sim.contact_truth) follows the grasped body's material through one of these two,
    # from the state the object read at its last physics substep (no extra PyBullet call).
    def material_pose(self) -> tuple[tuple[float, float, float], tuple[float, float, float, float]] | None:
        """World pose (centre of mass in m, orientation x, y, z, w) of the grasped rigid body; None for an FEM body
        or without a grasped body."""

    def material_nodes_m(self) -> np.ndarray | None:
        """The grasped FEM body's simulation-mesh nodes (N, 3), world, m, at the last substep (read-only); None for
        a rigid body or without a grasped body."""

