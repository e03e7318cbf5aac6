"""Which bodies touch the gel and what they are made of: the broadphase probe, per-body facts and the shape cache.

The touching bodies are found without registration, through the broadphase query ``getOverlappingObjects`` on
the sensing volume as left by the last ``stepSimulation``/reset. A body may carry PyBullet user data
``"young_modulus_pa"``; its imprint is then scaled by E / (E + E_gel) (series springs: a body softer than the gel
deforms itself instead of the gel). Without it the body counts as rigid.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet

from vt_gym.sim.client import BoundClient
from vt_gym.tactile.config import DigitConfig
from vt_gym.tactile.depth.frames import rotation
from vt_gym.tactile.depth.hulls import convex_hull
from vt_gym.tactile.depth.primitives import BOX, CAPSULE, CYLINDER, HULL, SPHERE, Shape

_SOFT_BODY_TYPE = 3  # getDynamicsInfo(...)[10]: 1 rigid body, 2 multibody, 3 soft body


@dataclass(frozen=True)
class ProbeBox:
    """The probed box in the gel frame (sensing area, from inside the gel to the probe margin)."""

    centre: tuple[float, float, float]
    half: tuple[float, float, float]

    @classmethod
    def of(cls, config: DigitConfig, z_from_m: float) -> ProbeBox:
        return cls((0.0, 0.0, 0.5 * (z_from_m + config.probe_margin_m)),
                   (config.sensing_width_m / 2, config.sensing_height_m / 2, 0.5 * (config.probe_margin_m - z_from_m)))

    def overlapping(self, pb: BoundClient, o: list[float], r: list[list[float]]) -> list[tuple[int, int]] | None:
        """(body, link) pairs whose broadphase AABB meets the box, the gel frame at world ``o`` with axes ``r``."""
        # World AABB of the box (plain floats: this runs every frame): centre +- |R| half sizes.
        (cx, cy, cz), half = self.centre, self.half
        lo, hi = [], []
        for k in range(3):
            c = o[k] + r[k][0] * cx + r[k][1] * cy + r[k][2] * cz
            h = abs(r[k][0]) * half[0] + abs(r[k][1]) * half[1] + abs(r[k][2]) * half[2]
            lo.append(c - h)
            hi.append(c + h)
        return pb.getOverlappingObjects(lo, hi)


@dataclass
class BodyInfo:
    key: tuple[bytes, ...]
    soft: bool
    scale: float  # E / (E + E_gel), 1 for rigid
    margin_m: float  # soft bodies only
    splat_radius_m: float  # soft bodies only; 0 until first seen with nodes
    shapes: dict[int, list[Shape] | None]  # per link: primitives, or None = needs rays
    hertz: tuple[float, float, float] | None = None  # soft: (total compliance 1/E*, gel share, radius m), lazily
    assembly: list[tuple[int, list[Shape]]] | None = None  # rigid: (link, shapes) of one height field, lazily
    rigid: bool | None = None  # all joints fixed, lazily
    ray_links: list[int] | None = None  # links whose shapes need rays, lazily with ``rigid``


class BodyCatalog:
    """Per-body facts read from PyBullet once (and again when a body id now names another body)."""

    def __init__(self, pb: BoundClient, config: DigitConfig):
        self._pb = pb
        self.config = config
        self._info: dict[int, BodyInfo] = {}

    def clear(self) -> None:
        self._info.clear()

    def info(self, body: int) -> BodyInfo:
        """Soft/rigid type and stiffness factor of a body, read once (re-read if the id now names another body)."""
        c = self._pb
        key = tuple(c.getBodyInfo(body))
        info = self._info.get(body)
        if info is not None and info.key == key:
            return info
        soft = c.getDynamicsInfo(body, -1)[10] == _SOFT_BODY_TYPE
        e_obj = user_float(c, body, "young_modulus_pa")
        scale = 1.0
        if e_obj is not None:
            if not e_obj > 0:
                raise ValueError(f"body {body}: user data young_modulus_pa must be > 0 Pa, got {e_obj}")
            scale = e_obj / (e_obj + self.config.gel_young_modulus_pa)
        margin = user_float(c, body, "collision_margin_m") if soft else None
        if margin is None:
            margin = self.config.soft_collision_margin_m
        info = BodyInfo(key=key, soft=soft, scale=scale, margin_m=float(margin), splat_radius_m=0.0, shapes={})
        self._info[body] = info
        return info

    def shapes(self, info: BodyInfo, body: int, link: int) -> list[Shape] | None:
        """The link's primitive collision shapes (cached), or None if any of them needs rays.

        A link whose only shape is a convex mesh becomes its hull (PyBullet gives its vertices in the link's
        inertial frame); concave triangle meshes (no vertices from getMeshData), compounds with meshes, planes and
        heightfields need rays.
        """
        if link in info.shapes:
            return info.shapes[link]
        shapes: list[Shape] | None = []
        data = self._pb.getCollisionShapeData(body, link)
        if len(data) == 1 and data[0][2] == pybullet.GEOM_MESH:
            n, verts = self._pb.getMeshData(body, link)
            hull = convex_hull(np.asarray(verts, dtype=float)) if n >= 4 else None
            if hull is None:
                shapes = None
            else:
                v, f = hull
                shapes = [Shape(HULL, np.zeros(3), 0.0, np.zeros(3), np.eye(3), verts=v, faces=f)]
            info.shapes[link] = shapes
            return shapes
        for entry in data:
            kind, dims, pos, orn = entry[2], entry[3], entry[5], entry[6]
            if kind == SPHERE:
                half, radius = np.full(3, dims[0]), float(dims[0])
            elif kind == BOX:
                half, radius = np.asarray(dims, dtype=float) / 2.0, 0.0
            elif kind in (CAPSULE, CYLINDER):
                half, radius = np.array([dims[1], dims[1], dims[0] / 2.0]), float(dims[1])
            else:
                shapes = None
                break
            shapes.append(Shape(kind, half, radius, np.asarray(pos, dtype=float), rotation(self._pb, orn)))
        info.shapes[link] = shapes
        return shapes

    def is_rigid(self, info: BodyInfo, body: int) -> bool:
        """All joints fixed (the body moves as one piece); also lists the links that need rays."""
        if info.rigid is None:
            c = self._pb
            n = c.getNumJoints(body)
            info.rigid = all(c.getJointInfo(body, j)[2] == pybullet.JOINT_FIXED for j in range(n))
            info.ray_links = [link for link in range(-1, n) if self.shapes(info, body, link) is None]
        return info.rigid

    def assembly(self, info: BodyInfo, body: int) -> list[tuple[int, list[Shape]]]:
        """(link, shapes) of a rigid body's links measured through one height field, or [] for the exact path.

        A body whose joints are all fixed moves as one piece, so one field in its base frame covers all its
        primitive links (a ridged connector: core plus ridge links).
        """
        if info.assembly is None:
            n = self._pb.getNumJoints(body)
            links: list[tuple[int, list[Shape]]] = []
            if self.is_rigid(info, body):
                every = [(link, self.shapes(info, body, link)) for link in range(-1, n)]
                links = [(link, shapes) for link, shapes in every if shapes]
            flat = [sh for _, shapes in links for sh in shapes]
            # One curved primitive touches the gel in a small patch, which is intersected exactly for less than a
            # field costs to build; flat faces (boxes), compounds and hulls are where the field pays.
            curved = len(flat) == 1 and flat[0].kind in (SPHERE, CAPSULE, CYLINDER)
            info.assembly = [] if curved else links
        return info.assembly


def user_float(pb: BoundClient, body: int, key: str) -> float | None:
    """A numeric PyBullet user data value of the body, or None when absent."""
    uid = pb.getUserDataId(body, key)
    if uid is None or uid < 0:
        return None
    raw = pb.getUserData(uid)
    text = raw.decode() if isinstance(raw, bytes) else str(raw)
    try:
        return float(text)
    except ValueError as exc:
        raise ValueError(f"body {body}: user data {key!r} must be a number, got {text!r}") from exc
