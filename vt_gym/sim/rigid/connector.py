"""A connector plug held in its socket by friction (the unplug tasks)."""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np
import pybullet

from vt_gym.sim.client import BulletClient
from vt_gym.sim.objects_base import GripState
from vt_gym.sim.rigid.base import (
    MAX_GRIPPED_M,
    SATURATION,
    RigidObject,
    friction_param,
    mass_param,
    table_position_param,
)
from vt_gym.sim.rigid.shapes import MAX_COMPOUND_SHAPES, box, compound
from vt_gym.validation.params import Params, boolean, build_dataclass, number


@dataclass
class ConnectorParams(Params):
    """A connector plug in a socket. Sizes in metres, forces in newtons; sources in the task specs."""

    width_m: float = number(0.008, 0.0, MAX_GRIPPED_M, low_open=True)  # across the grip (closing axis, world y)
    depth_m: float = number(0.016, 0.0, 0.1, low_open=True)  # along world x
    grip_height_m: float = number(0.03, 0.0, 0.2, low_open=True)  # part above the socket
    insertion_depth_m: float = number(0.01, 0.0, 0.1, low_open=True)  # pulled out past this: unplugged
    carry_distance_m: float = number(0.0, 0.0, 0.3)  # held this far beyond the unplug: carried (the task's success)
    mass_kg: float = mass_param(0.012)
    friction: float = friction_param(1.0)
    holding_force_n: float = number(12.0, 0.0, 500.0)
    ridge_pitch_m: float = number(0.002, 0.0, 0.02)  # 0 = smooth faces
    ridge_height_m: float = number(0.0005, 0.0, 0.003)
    socket_height_m: float = number(0.04, 0.0, 0.3, low_open=True)
    # The ridges as collision geometry (opt-in; see Connector): fragile in Bullet, off by default.
    ridges_collide: bool = boolean(False)
    position_m: tuple[float, float] = table_position_param()

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.ridge_height_m * 2 >= self.width_m:
            raise ValueError(f"ridge_height_m must be below width_m/2={self.width_m / 2}, got {self.ridge_height_m}")


class Connector(RigidObject):
    """Plug held in its socket by friction, modelled elasto-plastically: a fixed constraint capped at
    ``holding_force_n`` holds the plug like a stiff spring (stiction); once the constraint saturates, its anchor
    slides along with the plug, keeping the force at the cap (kinetic friction) instead of springing the plug back.
    Removed once the plug is out past the insertion depth: unplugged; ``rearm`` creates it anew for the next episode.
    Carried (the unplug task's success) once held ``carry_distance_m`` above where it came out.

    The ridges are ``tactile_only_links`` (the default): seen by the DIGIT, taking no contact forces; the core's
    contact carries the grip, and on the elastic-layer gel the imprint (ridges included) carries the pad force, so
    nothing is seen before the core is pressed. ``ridges_collide=True`` (opt-in) makes them collision geometry with
    the plug's friction, one surface for imprint, force and grip; in Bullet that is fragile: the many small ridge
    boxes make the per-point pad stiff, and in a firm or slipping grip their contact can fail, the pads sinking
    millimetres into the plug (docs/gel.md).
    """

    PARAMETER_NAMES = tuple(f.name for f in fields(ConnectorParams))

    def __init__(self, **params: float) -> None:
        super().__init__()
        self.params = build_dataclass(ConnectorParams, params, "connector")
        self.tactile_only_links: list[int] = []

    def spawn(self, client: BulletClient, rng: np.random.Generator) -> None:
        p = self.params
        x, y = p.position_m
        socket_col = client.createCollisionShape(pybullet.GEOM_BOX, halfExtents=[0.015, 0.015, p.socket_height_m / 2])
        socket_vis = client.createVisualShape(
            pybullet.GEOM_BOX, halfExtents=[0.015, 0.015, p.socket_height_m / 2], rgbaColor=[0.1, 0.1, 0.1, 1]
        )
        self.support_id = client.createMultiBody(  # the socket
            0.0, socket_col, socket_vis, basePosition=[x, y, p.socket_height_m / 2])
        total_h = p.grip_height_m + p.insertion_depth_m
        core_half_w = p.width_m / 2 - (p.ridge_height_m if p.ridge_pitch_m > 0 else 0.0)
        core_col, core_vis = compound(
            client, [box((p.depth_m / 2, core_half_w, total_h / 2), (0.0, 0.0, 0.0))], (0.8, 0.6, 0.1, 1.0)
        )
        centre_z = p.socket_height_m - p.insertion_depth_m + total_h / 2
        links: dict[str, list] = {}
        if p.ridge_pitch_m > 0:
            ridges = []
            for k in range(int(p.grip_height_m // p.ridge_pitch_m)):
                z = -total_h / 2 + p.insertion_depth_m + (k + 0.5) * p.ridge_pitch_m
                for side in (-1.0, 1.0):
                    if p.ridges_collide:
                        # A colliding ridge reaches from the plug's mid-plane to its crest: a box only as thick as
                        # the 0.4 mm relief is pressed right through by a firm grip, and Bullet's box-box contact
                        # then pushes it out along the shallower vertical axis, so the pad sinks millimetres
                        # into the plug. The outer surface, all the DIGIT and the pads see, is the same.
                        half_y = (core_half_w + p.ridge_height_m) / 2
                        ridges.append(box((p.depth_m / 2, half_y, p.ridge_pitch_m / 4), (0.0, side * half_y, z)))
                        continue
                    yc = side * (core_half_w + p.ridge_height_m / 2)
                    ridges.append(box((p.depth_m / 2, p.ridge_height_m / 2, p.ridge_pitch_m / 4), (0.0, yc, z)))
            # PyBullet keeps at most 16 shapes per compound (and drops the rest silently): 16 ridges per link.
            chunks = [ridges[i : i + MAX_COMPOUND_SHAPES] for i in range(0, len(ridges), MAX_COMPOUND_SHAPES)]
            shapes = [compound(client, chunk, (0.6, 0.45, 0.05, 1.0)) for chunk in chunks]
            n = len(shapes)
            links = {
                "linkMasses": [1e-4] * n,
                "linkCollisionShapeIndices": [col for col, _ in shapes],
                "linkVisualShapeIndices": [vis for _, vis in shapes],
                "linkPositions": [[0, 0, 0]] * n,
                "linkOrientations": [[0, 0, 0, 1]] * n,
                "linkInertialFramePositions": [[0, 0, 0]] * n,
                "linkInertialFrameOrientations": [[0, 0, 0, 1]] * n,
                "linkParentIndices": [0] * n,
                "linkJointTypes": [pybullet.JOINT_FIXED] * n,
                "linkJointAxis": [[0, 0, 1]] * n,
            }
            # The ridges are the surface the gel sees (the DIGIT rays hit them) but they take no contact forces:
            # box ridges would hook into the box gel and hold the plug by interlock instead of by friction.
            self.tactile_only_links = [] if p.ridges_collide else list(range(n))
        self.body_id = client.createMultiBody(p.mass_kg, core_col, core_vis, basePosition=[x, y, centre_z], **links)
        client.changeDynamics(self.body_id, -1, lateralFriction=p.friction, spinningFriction=p.friction)
        if p.ridges_collide:
            for link in range(len(links.get("linkMasses", []))):
                client.changeDynamics(self.body_id, link, lateralFriction=p.friction, spinningFriction=p.friction)
                client.setCollisionFilterPair(self.body_id, self.support_id, link, -1, 0)
        client.setCollisionFilterPair(self.body_id, self.support_id, -1, -1, 0)
        for link in self.tactile_only_links:  # no contacts with anything (the DIGIT geometry still finds them)
            client.setCollisionFilterGroupMask(self.body_id, link, 0, 0)
        self._spawn_z = centre_z
        self._hold(client)
        self._start(client)

    def _hold(self, client: BulletClient) -> None:
        """The plug held in its socket at its spawn height by a fixed constraint capped at ``holding_force_n``."""
        p = self.params
        x, y = p.position_m
        # Parent = plug, child = world (the socket is static): the child pivot is then a world position.
        self._hold_cid = client.createConstraint(
            self.body_id,
            -1,
            -1,
            -1,
            pybullet.JOINT_FIXED,
            [0, 0, 0],
            parentFramePosition=[0, 0, 0],
            childFramePosition=[x, y, self._spawn_z],
        )
        client.changeConstraint(self._hold_cid, maxForce=p.holding_force_n)
        self._anchor_z = self._last_z = self._spawn_z

    def rearm(self) -> None:
        """The hold as spawned (restoreState restores bodies, not constraints): a new one if the plug came out."""
        if self._hold_cid is not None:
            self.client.removeConstraint(self._hold_cid)
        self._hold(self.client)

    def grasp_point(self) -> np.ndarray:
        p = self.params
        # The DIGIT fingertip reaches 15.4 mm below the gel centre: 19 mm above the socket it clears it by 3.6 mm.
        return np.array([*p.position_m, p.socket_height_m + 0.019])

    def on_physics_step(self, grip: GripState, dt: float) -> None:
        pos = self._common_step(grip, dt)
        if self._status.unstable:
            return
        lift = pos[2] - self._rest[2]
        if self._hold_cid is not None:
            if lift > self.params.insertion_depth_m:
                self.client.removeConstraint(self._hold_cid)
                self._hold_cid = None
                self._released = True
                self._status.unplugged = True
            else:
                force_z = self._constraint_state(self._hold_cid)[2]
                if abs(force_z) >= SATURATION * self.params.holding_force_n:
                    # Sliding: the anchor follows the plug, so the force stays at the cap.
                    self._anchor_z += pos[2] - self._last_z
                    x, y = self.params.position_m
                    self.client.changeConstraint(
                        self._hold_cid, jointChildPivot=[x, y, self._anchor_z], maxForce=self.params.holding_force_n
                    )
                self._status.extra["socket_force_n"] = float(abs(force_z))
        elif self._status.extra.get("held") and lift >= self.params.insertion_depth_m + self.params.carry_distance_m:
            self._status.carried = True
        self._last_z = pos[2]
        self._status.extra["unplugged_m"] = float(lift)
