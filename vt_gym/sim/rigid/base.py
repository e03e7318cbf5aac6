"""What the rigid task objects share: the event bookkeeping (rest pose, squeeze, break, hold, drop, lost) and the
ranges of their parameters.

Each rigid object is a SceneObject (vt_gym.sim.objects_base). Values and where they come from are in the task specs
(envs/*.toml); the objects' defaults are those of the rough connector, egg and glass specs so the classes are usable
alone.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np

from vt_gym.sim.client import BulletClient, bound
from vt_gym.sim.objects_base import GripState, ObjectStatus
from vt_gym.validation.params import number, vector

HELD_FORCE_N = 0.05  # a finger "holds" when its normal force exceeds this; well below any grip the tasks need
SATURATION = 0.98  # a holding constraint at 98 % of its force cap is sliding
LOST_GRASP_S = 1.0  # held before, touched by neither finger for this long: the object is lost (a failure)
DROP_DISTANCE_M = 0.02  # fallen this far below its highest point while not held: dropped
HULL_MARGIN_M = 1e-4  # collision margin of convex-hull objects (PyBullet's default 1 mm lies outside the hull)
MAX_OBJECT_SPEED_M_S = 20.0  # nothing in these tasks moves faster than a dropped object (~1.5 m/s): blow-up


class RigidObject:
    """Shared bookkeeping: rest pose, squeeze force, break test, drop test.

    ``restorable``: the spawn draws nothing from the rng and an episode changes only body states (which PyBullet's
    restoreState puts back) and what ``rearm`` undoes, so the scene spawns and settles the object once per env and
    restores that settled world at every later reset (vt_gym.sim.scene).
    """

    break_force_n: float = math.inf
    damage_word: str = "broken"
    restorable: bool = True
    uses_pad_touches: bool = False  # a rigid body has no nodes to hold
    unstable_cause: str = ""  # a rigid object says no more than ``status().unstable``
    PARAMETER_NAMES: ClassVar[tuple[str, ...]] = ()
    params: Any  # the object's validated parameter dataclass

    def __init__(self) -> None:
        self.body_id = -1
        self.client: BulletClient | None = None  # set at spawn
        self.support_id = -1  # the static body it stands in (socket, egg cup), if any
        self._hold_cid: int | None = None  # a constraint holding it (the connector's socket), if any
        self._status = ObjectStatus()
        self._rest = (0.0, 0.0, 0.0)  # rest position, plain floats for the per-substep bookkeeping
        self._peak_z = 0.0
        self._released = False  # unplugged or lifted off its support: from now on a drop is possible
        self._was_held = False
        self._unheld_s = 0.0
        self._last_pose: tuple | None = None  # getBasePositionAndOrientation at the last physics substep

    def _start(self, client: BulletClient) -> None:
        self.client = client
        self._base_pose = bound(client, "getBasePositionAndOrientation")
        self._base_velocity = bound(client, "getBaseVelocity")
        self._constraint_state = bound(client, "getConstraintState")
        self.mark_rest()

    def rearm(self) -> None:
        """Undo what an episode changed beyond the bodies' states, after the scene restored the settled world."""

    def despawn(self) -> None:
        """Remove the object, its support and its constraint (a randomised episode spawns another object)."""
        client = self.client
        if client is None:
            return
        hold = self._hold_cid
        if hold is not None:
            client.removeConstraint(hold)
            self._hold_cid = None
        for body in (self.body_id, self.support_id):
            if body >= 0:
                client.removeBody(body)
        self.body_id = -1

    def mark_rest(self) -> None:
        """Take the current pose as the rest pose events are measured from (called after settling)."""
        self._last_pose = None  # the pose of the last substep, once there is one
        self._rest = self._base_pose(self.body_id)[0]
        self._peak_z = self._rest[2]
        self._was_held = False
        self._unheld_s = 0.0
        self._status = ObjectStatus()
        self._released = False

    def parameter_value(self, name: str) -> Any:
        value = getattr(self.params, name, None)
        return value if value is not None else getattr(self, name, None)

    def grasped_body(self) -> int:
        return self.body_id

    def position(self) -> np.ndarray:
        return np.array(self._base_pose(self.body_id)[0])

    def displacement_m(self) -> np.ndarray:
        return self.position() - self._rest

    def status(self) -> ObjectStatus:
        return self._status

    def material_pose(self) -> tuple[tuple[float, float, float], tuple[float, float, float, float]]:
        """Pose of the body (base centre of mass and orientation; the compound's links are fixed to it) at the last
        physics substep, as read there for the object's own events."""
        return self._last_pose or self._base_pose(self.body_id)

    def material_nodes_m(self) -> None:
        return None

    def _common_step(self, grip: GripState, dt: float) -> tuple[float, float, float]:
        """Damage, hold and drop bookkeeping after a physics substep; returns the object's position.

        Plain floats and tuples: this runs after every physics substep.
        """
        s = self._status
        self._last_pose = pose = self._base_pose(self.body_id)
        pos = pose[0]
        vx, vy, vz = self._base_velocity(self.body_id)[0]
        speed = math.sqrt(vx * vx + vy * vy + vz * vz)
        offset = math.dist(pos, self._rest)
        if not offset <= 2.0 or not speed < MAX_OBJECT_SPEED_M_S:  # also catches NaN
            s.unstable = True
            return pos
        left, right = grip.normal_forces_n.tolist()
        squeeze = 0.5 * (left + right)
        s.squeeze_force_n = squeeze
        s.peak_squeeze_force_n = max(s.peak_squeeze_force_n, squeeze)
        if squeeze > self.break_force_n and not s.damaged:
            s.damaged = True
            s.damage_cause = f"{self.damage_word}: squeeze force {squeeze:.1f} N > limit {self.break_force_n:.1f} N"
        held = left > HELD_FORCE_N and right > HELD_FORCE_N
        self._peak_z = max(self._peak_z, pos[2])
        if self._released and not held and pos[2] < self._peak_z - DROP_DISTANCE_M:
            s.dropped = True
        # Lost: held once, then out of the fingers for a while (slid off a plug that stays in its socket).
        self._was_held |= held
        self._unheld_s = 0.0 if held else self._unheld_s + dt
        if self._was_held and self._unheld_s > LOST_GRASP_S:
            s.dropped = True
        s.extra["held"] = float(held)
        s.extra["displacement_m"] = offset
        return pos


# Ranges shared by the rigid objects: sizes within the Franka Hand's 80 mm stroke (datasheet) where they are gripped
# across, masses up to the Panda's 3 kg payload (datasheet), friction coefficients 0-3 (rubber on rubber ~1-2), break
# forces up to 1 kN (well beyond the hand's 140 N), lifts and table positions inside the env's workspace (+-0.3 m).
MAX_GRIPPED_M = 0.08
MAX_PAYLOAD_KG = 3.0
MAX_BREAK_FORCE_N = 1000.0


def friction_param(default: float) -> Any:
    return number(default, 0.0, 3.0)


def mass_param(default: float) -> Any:
    return number(default, 0.0, MAX_PAYLOAD_KG, low_open=True)


def lift_height_param() -> Any:
    return number(0.05, 0.0, 0.3, low_open=True)


def table_position_param() -> Any:
    """(x, y) on the table in metres, inside the workspace."""
    return vector((0.0, 0.0), 2, -0.3, 0.3)

