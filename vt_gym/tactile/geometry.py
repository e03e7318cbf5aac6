"""Contact geometry: which bodies press into the gel, and how deep (metres), on the fine sample grid.

This is the only tactile module that talks to PyBullet. It finds the touching bodies by itself (broadphase query
``getOverlappingObjects`` on the sensing volume, no per-object registration) and measures the indentation along
the gel normal: an object surface point at gel height z < 0 indents the gel by -z, clipped to the gel thickness.
The gel pad behind z = 0 is a rigid box with soft contact, so rigid objects really interpenetrate it by 0.1-2 mm.

* Rigid links whose collision shapes are all primitives (sphere, box, capsule, cylinder, and compounds of them,
  e.g. a connector made of ridges): exact ray/primitive intersection in NumPy, on every fine sample of the
  region where the shape is below the gel plane; samples on edges and rims are supersampled (box filter) so that
  an edge lands where it is, not on the nearest sample. Exact and much cheaper than ``rayTestBatch``, whose
  convex-cast intersection with a sphere is up to ~60 um off at 1 mm depth and reports a hit at the ray start
  when that start is within about a millimetre of a surface.
* Links whose only shape is a convex mesh (PyBullet collides with its hull, e.g. the egg): the hull is computed
  once from ``getMeshData`` and its faces that face the gel and reach below z = 0 are rasterised in NumPy (exact
  for the hull; Bullet's rays on a hull are both slow and wrong near the start, see above).
* Everything else (concave triangle meshes, compounds with meshes, planes, heightfields): ``rayTestBatch`` along
  +z from inside the gel (z = -thickness), first on a coarse grid over the link's AABB, then on the fine grid
  only around the coarse hits (point samples: an edge is placed to within half a sample pitch). Hits on the
  sensor's own body are skipped by restarting the ray past them; a restart behind the gel surface (pad,
  housing) is remembered per sample.
* FEM soft bodies (rays do not hit them in PyBullet): every soft contact PyBullet reports on the gel is a Hertz
  contact under its own normal force (footprint and depth from the force and both materials, see ``_soft_depth``);
  nodes pressed past the collision margin add ``collision_margin - z`` (PyBullet keeps soft nodes about one
  collision margin off a rigid surface, so their geometric penetration is near zero).

A body may carry PyBullet user data ``"young_modulus_pa"``; its imprint is then scaled by E / (E + E_gel) (series
springs: a body softer than the gel deforms itself instead of the gel). Without it the body counts as rigid.
The sensor reads the broadphase as left by the last ``stepSimulation``/reset; the optics then smooth the patch
(gel elasticity) and upsample it to image pixels.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pybullet
from pybullet_utils.bullet_client import BulletClient

from vt_gym.bullet import BoundClient
from vt_gym.tactile.config import DigitConfig, ImageGrid
from vt_gym.tactile.height_field import (
    FIELD_BORDER_M,
    FIELD_MARGIN_M,
    RAY_FIELD_BORDER_M,
    FineGrid,
    HeightField,
)

_SOFT_BODY_TYPE = 3  # getDynamicsInfo(...)[10]: 1 rigid body, 2 multibody, 3 soft body
_MAX_RAYS_PER_BATCH = 16000  # PyBullet caps one rayTestBatch at 16384 rays
# How far past an own-body hit a ray restarts, per retry. Bullet's ray/convex test reports a hit at the ray start
# when the ray starts inside a box less than about a millimetre from its back face (the gel pad may be thin).
_RECAST_STEPS_M = (1e-4, 3e-4, 1e-3, 3e-3)
_SPHERE, _BOX = pybullet.GEOM_SPHERE, pybullet.GEOM_BOX
_CAPSULE, _CYLINDER = pybullet.GEOM_CAPSULE, pybullet.GEOM_CYLINDER
_MESH = pybullet.GEOM_MESH
_LINK_KEY = 1 << 20  # (body, link) -> body * _LINK_KEY + link + 1
_HULL = -1  # our own kind: a convex mesh's hull
_ASSEMBLY = -2  # cache key "link" of a body's one height field (GelGeometry._assembly_links)
_RAY_ASSEMBLY = -3  # cache key "link" of a rigid body's height field of rays (GelGeometry._ray_field_depth)
_EPS = 1e-12
# 12 edges of a box whose 8 corners are numbered by their sign bits (x: 4, y: 2, z: 1)
_BOX_EDGES = np.array([(a, a | bit) for bit in (1, 2, 4) for a in range(8) if not a & bit])
_SIGNS = np.array([[1 if a & 4 else -1, 1 if a & 2 else -1, 1 if a & 1 else -1] for a in range(8)], dtype=float)

Part = tuple[int, int, np.ndarray]  # (i0, j0, depth grid) on the fine sample grid


# A link whose pose relative to the gel changed by less than this since the last frame reuses its indentation:
# 1 um changes the imprint by at most 0.5 grey level at the renderer's 500 levels/mm, far below the std-7 noise;
# the error is bounded (the comparison is with the pose the cached result was computed at).
REUSE_TOLERANCE_M = 1e-6
# Soft contact (see GelGeometry._soft_depth): contacts within GEL_CONTACT_Z_M of the gel plane press on this gel;
# the DIGIT gel is nearly incompressible.
GEL_CONTACT_Z_M = 3e-3
GEL_POISSON = 0.5
DEFAULT_SOFT_POISSON = 0.4  # fruit tissue, when a soft body does not publish poisson_ratio
RIGID_MODULUS_PA = 1e9
REUSE_TOLERANCE_RAD = 8e-5  # 1 um at the 12 mm half-width of the gel, as the position tolerance

@dataclass(frozen=True)
class ContactPatch:
    """Raw (unsmoothed) indentation (m) on fine samples ``[i0:i0+h, j0:j0+w]`` of the grid, zero-padded for blur."""

    depth: np.ndarray
    i0: int
    j0: int
    bodies: tuple[int, ...]


@dataclass(frozen=True)
class _Shape:
    """A primitive collision shape (or a convex mesh's hull) in its link's inertial (centre-of-mass) frame."""

    kind: int
    half: np.ndarray  # box: half extents; capsule/cylinder: (radius, radius, half length); sphere: (r, r, r)
    radius: float
    pos: np.ndarray
    rot: np.ndarray
    verts: np.ndarray | None = None  # convex hull: vertices (V, 3) and outward triangles (F, 3)
    faces: np.ndarray | None = None


@dataclass
class _BodyInfo:
    key: tuple[bytes, ...]
    soft: bool
    scale: float  # E / (E + E_gel), 1 for rigid
    margin_m: float  # soft bodies only
    splat_radius_m: float  # soft bodies only; 0 until first seen with nodes
    shapes: dict[int, list[_Shape] | None]  # per link: primitives, or None = needs rays
    hertz: tuple[float, float, float] | None = None  # soft: (total compliance 1/E*, gel share, radius m), lazily
    assembly: list[int] | None = None  # rigid: links measured through one height field ([]: none), lazily
    rigid: bool | None = None  # all joints fixed, lazily
    ray_links: list[int] | None = None  # links whose shapes need rays, lazily with ``rigid``


class GelGeometry:
    """Indentation of the gel of link ``link`` of ``body`` (gel frame = that link's frame, see the module doc)."""

    def __init__(self, client: BulletClient, body: int, link: int, width: int, height: int, config: DigitConfig):
        self.client = client
        self._pb = BoundClient(client)  # the hot loop's PyBullet calls, bound once
        self.body = int(body)
        self.link = int(link)
        self.width = int(width)
        self.height = int(height)
        self.config = cfg = config
        self.grid = grid = ImageGrid.build(self.width, self.height, cfg)
        self.k = int(cfg.coarse_factor)
        self.xs = grid.xs_m
        self.ys = grid.ys_m
        self.z_from = -1.02 * cfg.gel_thickness_m
        sigma_samples = cfg.gel_smoothing_sigma_m / min(grid.step_u * grid.px_x_m, grid.step_v * grid.px_y_m)
        self.pad = math.ceil(3.0 * sigma_samples) + 1
        self.pitch_x_m = grid.step_u * grid.px_x_m  # fine sample pitch
        self.pitch_y_m = grid.step_v * grid.px_y_m
        self._bin_m = min(self.pitch_x_m, self.pitch_y_m)
        hx, hy = cfg.sensing_width_m / 2, cfg.sensing_height_m / 2
        # The probed box in the gel frame (sensing area, from inside the gel to the probe margin): centre, half sizes.
        self._probe_centre = (0.0, 0.0, 0.5 * (self.z_from + cfg.probe_margin_m))
        self._probe_half = (hx, hy, 0.5 * (cfg.probe_margin_m - self.z_from))
        self._info: dict[int, _BodyInfo] = {}
        self._part_cache: dict[tuple[int, int], tuple] = {}
        self._fields: dict[tuple[int, int], HeightField] = {}  # many-primitive and hull links, see height_field.py
        self._fine = FineGrid.of(self.xs, self.ys, max(1, int(cfg.supersample)))
        self._sample_grid = FineGrid.of(self.xs, self.ys, 1)  # ray fields: one ray per sample
        self._start_z = np.full((len(self.ys), len(self.xs)), self.z_from)  # ray start per fine sample, learned
        self._max_start_z = -0.5 * cfg.gel_thickness_m  # a learned start never leaves less than half the gel
        self.rays_last_frame = 0

    # ------------------------------------------------------------------------------------------------ frames
    def pose(self) -> tuple[np.ndarray, np.ndarray]:
        """World origin (3,) and rotation (3, 3) of the gel frame (columns = gel x, y, z axes)."""
        c = self._pb
        if self.link < 0:
            pos, orn = c.getBasePositionAndOrientation(self.body)
        else:
            state = c.getLinkState(self.body, self.link, computeForwardKinematics=True)
            pos, orn = state[4], state[5]
        return np.asarray(pos, dtype=float), _rotation(c, orn)

    def clear_cache(self) -> None:
        """Forget per-body data (call after resetSimulation if body ids are reused)."""
        self._info.clear()
        self._part_cache.clear()
        self._fields.clear()

    # ------------------------------------------------------------------------------------------------ main
    def compute(self) -> ContactPatch | None:
        """Indentation patch of everything touching the gel now, or None when nothing indents it."""
        self.rays_last_frame = 0
        origin, rot = self.pose()
        o, r = origin.tolist(), rot.tolist()
        if not all(map(math.isfinite, [*o, *r[0], *r[1], *r[2]])):
            return None  # an exploded simulation: no contact rather than garbage (the env flags instability)
        # World AABB of the probed box (plain floats: this runs every frame): centre +- |R| half sizes.
        (cx, cy, cz), half = self._probe_centre, self._probe_half
        lo, hi = [], []
        for k in range(3):
            c = o[k] + r[k][0] * cx + r[k][1] * cy + r[k][2] * cz
            h = abs(r[k][0]) * half[0] + abs(r[k][1]) * half[1] + abs(r[k][2]) * half[2]
            lo.append(c - h)
            hi.append(c + h)
        hits = self._pb.getOverlappingObjects(lo, hi)
        if not hits:
            return None
        ray_links: dict[int, list[int]] = {}
        analytic: list[tuple[int, int]] = []  # (body, link) measured exactly: rays must not count them again
        soft: list[int] = []
        assemblies: list[int] = []  # rigid bodies measured through one height field (see _assembly_links)
        parts: list[Part] = []
        bodies: list[int] = []
        for body, link in hits:
            if body == self.body:
                continue
            info = self._body_info(body)
            if info.soft:
                if body not in soft:
                    soft.append(body)
                continue
            shapes = self._shapes(info, body, link)
            if shapes is None:
                ray_links.setdefault(body, []).append(link)
                continue
            analytic.append((body, link))
            if self._assembly_links(info, body):
                if body not in assemblies:
                    assemblies.append(body)
                continue
            part = self._primitive_depth(origin, rot, body, link, shapes, info.scale)
            if part is not None:
                parts.append(part)
                if body not in bodies:
                    bodies.append(body)
        for body in assemblies:
            part = self._assembly_depth(origin, rot, body, self._info[body])
            if part is not None:
                parts.append(part)
                if body not in bodies:
                    bodies.append(body)
        if ray_links:
            ignore = (np.array([b * _LINK_KEY + link + 1 for b, link in analytic], dtype=np.int64),
                      np.array(soft, dtype=np.int64))
            for body in [b for b in ray_links if self._is_rigid(self._info[b], b)]:
                del ray_links[body]
                part = self._ray_field_depth(origin, rot, body, self._info[body].ray_links, ignore)
                if part is not None:
                    parts.append(part)
                    if body not in bodies:
                        bodies.append(body)
        if ray_links:
            got = self._ray_depth(origin, rot, ray_links, ignore)
            if got is not None:
                parts.append(got[0])
                bodies.extend(b for b in got[1] if b not in bodies)
        for body in soft:
            part_s = self._soft_depth(origin, rot, body)
            if part_s is not None:
                parts.append(part_s)
                bodies.append(body)
        if not parts:
            return None
        return self._merge(parts, tuple(bodies))

    # ------------------------------------------------------------------------------------------------ primitives
    def _primitive_depth(
        self, origin: np.ndarray, rot: np.ndarray, body: int, link: int, shapes: list[_Shape], scale: float
    ) -> Part | None:
        """Exact indentation of one link made of one primitive, on the fine samples where it is below z = 0."""
        com_pos, com_rot = self._link_pose(body, link)
        rel_pos, rel_rot = rot.T @ (com_pos - origin), rot.T @ com_rot
        key = (body, link)
        reused = self._reused(key, rel_pos, rel_rot, scale)
        if reused is not None:
            return reused[0]
        part = self._primitive_depth_now(origin, rot, com_pos, com_rot, shapes, scale)
        self._part_cache[key] = (rel_pos, rel_rot, part, scale)
        return part

    def _link_pose(self, body: int, link: int) -> tuple[np.ndarray, np.ndarray]:
        """World position and rotation of a link's inertial frame (the frame its collision shapes are given in)."""
        c = self._pb
        if link < 0:
            pos, orn = c.getBasePositionAndOrientation(body)
        else:
            pos, orn = c.getLinkState(body, link, computeForwardKinematics=True)[:2]
        return np.asarray(pos, dtype=float), _rotation(c, orn)

    def _reused(self, key: tuple[int, int], rel_pos: np.ndarray, rel_rot: np.ndarray,
                scale: float) -> tuple[Part | None] | None:
        """The last result of ``key`` while it has not moved relative to the gel (a held object, most frames)."""
        cached = self._part_cache.get(key)
        if cached is None or cached[3] != scale:
            return None
        # Plain-float maxima: two NumPy calls instead of six on a path every frame of a held object takes.
        if (max(map(abs, (cached[0] - rel_pos).tolist())) <= REUSE_TOLERANCE_M
                and max(map(abs, (cached[1] - rel_rot).ravel().tolist())) <= REUSE_TOLERANCE_RAD):
            return (cached[2],)
        return None

    def _assembly_links(self, info: _BodyInfo, body: int) -> list[int]:
        """Links of a rigid body measured through one height field, or [] for the exact per-link path.

        A body whose joints are all fixed moves as one piece, so one field in its base frame covers all its
        primitive links (a ridged connector: core plus ridge links).
        """
        if info.assembly is None:
            n = self._pb.getNumJoints(body)
            fixed = self._is_rigid(info, body)
            links = [link for link in range(-1, n) if self._shapes(info, body, link)] if fixed else []
            shapes = [sh for link in links for sh in self._shapes(info, body, link)]
            # One curved primitive touches the gel in a small patch, which is intersected exactly for less than a
            # field costs to build; flat faces (boxes), compounds and hulls are where the field pays.
            curved = len(shapes) == 1 and shapes[0].kind in (_SPHERE, _CAPSULE, _CYLINDER)
            info.assembly = [] if curved else links
        return info.assembly

    def _is_rigid(self, info: _BodyInfo, body: int) -> bool:
        """All joints fixed (the body moves as one piece); also lists the links that need rays."""
        if info.rigid is None:
            c = self._pb
            n = c.getNumJoints(body)
            info.rigid = all(c.getJointInfo(body, j)[2] == pybullet.JOINT_FIXED for j in range(n))
            info.ray_links = [link for link in range(-1, n) if self._shapes(info, body, link) is None]
        return info.rigid

    def _assembly_depth(self, origin: np.ndarray, rot: np.ndarray, body: int, info: _BodyInfo) -> Part | None:
        """Indentation of a rigid assembly (see _assembly_links) from its height field, rebuilt when needed."""

        def build(rel_pos: np.ndarray, rel_rot: np.ndarray) -> HeightField:
            placements = [(*self._link_pose(body, link), self._shapes(info, body, link)) for link in info.assembly]
            return self._build_field(origin, rot, placements, rel_pos, rel_rot)

        return self._field_part(origin, rot, body, _ASSEMBLY, build)

    def _field_part(
        self, origin: np.ndarray, rot: np.ndarray, body: int, kind: int,
        build: Callable[[np.ndarray, np.ndarray], HeightField],
    ) -> Part | None:
        """A rigid body's indentation from its height field of ``kind``: reused while the body has not moved,
        moved with it while the field covers the move, ``build(rel_pos, rel_rot)`` anew otherwise."""
        info = self._info[body]
        base_pos, base_rot = self._link_pose(body, -1)
        rel_pos, rel_rot = rot.T @ (base_pos - origin), rot.T @ base_rot
        key = (body, kind)
        reused = self._reused(key, rel_pos, rel_rot, info.scale)
        if reused is not None:
            return reused[0]
        field = self._fields.get(key)
        valid, part = field.depth(rel_pos, rel_rot) if field is not None else (False, None)
        if not valid:
            field = build(rel_pos, rel_rot)
            self._fields[key] = field
            part = field.depth(rel_pos, rel_rot)[1]
        if part is not None and info.scale != 1.0:
            part = (part[0], part[1], part[2] * np.float32(info.scale))
        self._part_cache[key] = (rel_pos, rel_rot, part, info.scale)
        return part

    def _build_field(
        self, origin: np.ndarray, rot: np.ndarray, placements: list[tuple[np.ndarray, np.ndarray, list[_Shape]]],
        rel_pos: np.ndarray, rel_rot: np.ndarray,
    ) -> HeightField:
        """Exact entry heights of the shapes' surface up to FIELD_MARGIN_M above the gel, on the fine grid.

        ``placements``: (world position, world rotation, shapes) of each link; ``rel_pos``/``rel_rot`` the pose
        of the reference (base) frame in the gel frame that the field moves with.
        """
        cfg, fine = self.config, self._fine
        hx, hy = cfg.sensing_width_m / 2, cfg.sensing_height_m / 2
        empty = HeightField(np.zeros((0, 0), np.float32), 0, 0, fine, rel_pos, rel_rot, (hx, hy),
                            cfg.gel_thickness_m)  # nothing near the gel: no need to look again until it moves
        placed: list = []
        for com_pos, com_rot, shapes in placements:
            if not (np.all(np.isfinite(com_pos)) and np.all(np.isfinite(com_rot))):
                return empty
            # Windows below z = FIELD_MARGIN_M; hull faces placed in a frame lowered by it (heights come back +).
            placed += _place_shapes(origin, rot, com_pos, com_rot, shapes, FIELD_MARGIN_M)
        if not placed:
            return empty
        lo = np.min([p[4][0] for p in placed], axis=0)
        hi = np.max([p[4][1] for p in placed], axis=0)
        window = fine.stored_window(lo, hi, (hx, hy), FIELD_BORDER_M)
        if window is None:
            return empty
        f0, f1, g0, g1 = window
        gx = (fine.x0_m + np.arange(f0, f1) * fine.pitch_x_m)[None, :]
        gy = (fine.y0_m + np.arange(g0, g1) * fine.pitch_y_m)[:, None]
        z = self._primitives_at(placed, gx, gy, raw=True, hull_lift_m=FIELD_MARGIN_M)
        heights = np.clip(z, self.z_from, FIELD_MARGIN_M)
        return HeightField(heights, f0, g0, fine, rel_pos, rel_rot, (hx, hy), cfg.gel_thickness_m)

    def _primitive_depth_now(
        self, origin: np.ndarray, rot: np.ndarray, com_pos: np.ndarray, com_rot: np.ndarray, shapes: list[_Shape],
        scale: float,
    ) -> Part | None:
        if not (np.all(np.isfinite(com_pos)) and np.all(np.isfinite(com_rot))):
            return None
        placed = _place_shapes(origin, rot, com_pos, com_rot, shapes, 0.0)
        if not placed:
            return None
        lo = np.min([p[4][0] for p in placed], axis=0)
        hi = np.max([p[4][1] for p in placed], axis=0)
        cfg = self.config
        lo = np.maximum(lo, (-cfg.sensing_width_m / 2, -cfg.sensing_height_m / 2))
        hi = np.minimum(hi, (cfg.sensing_width_m / 2, cfg.sensing_height_m / 2))
        # One sample more on each side: a cell whose centre is outside the region may still be partly covered.
        j0 = max(0, int(np.searchsorted(self.xs, lo[0])) - 1)
        j1 = min(len(self.xs), int(np.searchsorted(self.xs, hi[0], side="right")) + 1)
        i0 = max(0, int(np.searchsorted(self.ys, lo[1])) - 1)
        i1 = min(len(self.ys), int(np.searchsorted(self.ys, hi[1], side="right")) + 1)
        if j1 <= j0 or i1 <= i0:
            return None
        depth = self._primitives_at(placed, self.xs[j0:j1][None, :], self.ys[i0:i1][:, None])
        if not depth.any():
            return None
        # Edges and rims (large second difference): replace the point sample by the cell average of sub x sub
        # sub-samples, so that an edge between two samples still lands at its true position after the blur.
        sub = int(cfg.supersample)
        if sub > 1:
            fi, fj = np.nonzero(_second_difference(depth) > cfg.supersample_threshold_m)
            if fi.size:
                offs = (np.arange(sub) - (sub - 1) / 2.0) / sub
                sx = self.xs[j0 + fj][:, None, None] + offs[None, None, :] * self.pitch_x_m
                sy = self.ys[i0 + fi][:, None, None] + offs[None, :, None] * self.pitch_y_m
                depth[fi, fj] = self._primitives_at(placed, sx, sy).mean(axis=(1, 2))
        if scale != 1.0:
            depth *= scale
        return i0, j0, depth.astype(np.float32)

    def _primitives_at(
        self, placed: list, gx: np.ndarray, gy: np.ndarray, *, raw: bool = False, hull_lift_m: float = 0.0
    ) -> np.ndarray:
        """Indentation (m, unscaled) of placed primitives at gel points (gx, gy) (broadcast).

        ``raw``: the entry heights z themselves (inf where no shape is hit) instead of the clipped indentation;
        ``hull_lift_m`` is added to hull heights whose faces were placed in a frame lowered by that much.

        Each shape is evaluated only on the samples inside its own below-the-gel window (a ridge of a textured
        connector covers a thin band of the patch), which keeps many-shape compounds cheap.
        """
        shape = np.broadcast(gx, gy).shape
        z = np.full(shape, np.inf, np.float32 if raw else np.float64)  # raw heights are stored as float32 fields
        grid = gx.ndim == 2 and gx.shape[0] == 1 and gy.shape[1] == 1
        if not grid:  # sub-samples (N, sub, sub) around N sample points: select whole points per shape
            cx = np.broadcast_to(gx, shape).reshape(shape[0], -1).mean(axis=1)
            cy = np.broadcast_to(gy, shape).reshape(shape[0], -1).mean(axis=1)
        for s, centre, srot, extra, window in placed:
            (x0, y0), (x1, y1) = window
            x0, x1, y0, y1 = x0 - self.pitch_x_m, x1 + self.pitch_x_m, y0 - self.pitch_y_m, y1 + self.pitch_y_m
            if grid:
                j0, j1 = np.searchsorted(gx[0], x0), np.searchsorted(gx[0], x1, "right")
                i0, i1 = np.searchsorted(gy[:, 0], y0), np.searchsorted(gy[:, 0], y1, "right")
                if j1 <= j0 or i1 <= i0:
                    continue
                sub: tuple | np.ndarray = (slice(i0, i1), slice(j0, j1))
                sx, sy = gx[:, j0:j1], gy[i0:i1, :]
            else:
                sub = np.flatnonzero((cx >= x0) & (cx <= x1) & (cy >= y0) & (cy <= y1))
                if sub.size == 0:
                    continue
                sx, sy = gx[sub], gy[sub]
            if extra is not None:
                height = _hull_entry_height(extra, sx, sy, self._bin_m) + hull_lift_m
            elif grid and s.kind == _BOX:
                height = _box_entry_height_grid(s, centre, srot, sx[0], sy[:, 0], self.z_from)
            else:
                height = _entry_height(s, centre, srot, sx, sy, self.z_from)
            if grid:  # a view: in place
                view = z[sub]
                np.minimum(view, height, out=view)
            else:  # an index array selects a copy
                z[sub] = np.minimum(z[sub], height)
        return z if raw else np.clip(-z, 0.0, self.config.gel_thickness_m)

    # ------------------------------------------------------------------------------------------------ rays
    def _ray_depth(
        self, origin: np.ndarray, rot: np.ndarray, links: dict[int, list[int]], ignore: tuple[np.ndarray, np.ndarray]
    ) -> tuple[Part, list[int]] | None:
        """Indentation of mesh (and other non-primitive) links with rayTestBatch: coarse grid, then fine."""
        cfg, k = self.config, self.k
        hx, hy = cfg.sensing_width_m / 2, cfg.sensing_height_m / 2
        lo = np.array([np.inf, np.inf])
        hi = -lo
        for body, body_links in links.items():
            for link in body_links:
                amin, amax = self._pb.getAABB(body, link)
                corners = np.asarray(amin) + _SIGNS.clip(0, 1) * (np.asarray(amax) - np.asarray(amin))
                local = (corners - origin) @ rot
                lmin, lmax = local.min(0), local.max(0)
                if lmin[2] > cfg.probe_margin_m or lmax[2] < self.z_from:
                    continue
                lo = np.minimum(lo, lmin[:2])
                hi = np.maximum(hi, lmax[:2])
        if not np.all(np.isfinite(lo)):
            return None
        lo = np.maximum(lo, (-hx, -hy))
        hi = np.minimum(hi, (hx, hy))
        if np.any(lo > hi):
            return None
        # Coarse samples are the fine samples whose indices are multiples of k.
        j0, j1 = _index_range(self.xs, lo[0], hi[0], k)
        i0, i1 = _index_range(self.ys, lo[1], hi[1], k)
        ci = np.arange(i0, i1 + 1, k)
        cj = np.arange(j0, j1 + 1, k)
        gi, gj = np.meshgrid(ci, cj, indexing="ij")
        ids_c, z_c = self._cast(origin, rot, gi.ravel(), gj.ravel(), cfg.probe_margin_m, ignore)
        ids_c, z_c = ids_c.reshape(gi.shape), z_c.reshape(gi.shape)
        near = ids_c >= 0
        if not near.any():
            return None
        # Fine rays in the cells of near coarse samples, and one cell around coarse samples in contact (a sharp
        # edge may end anywhere before the next coarse sample).
        region = near | _dilate(near & (z_c < 0.0))
        rr = np.flatnonzero(region.any(1))
        cc = np.flatnonzero(region.any(0))
        half = k // 2
        fi = np.arange(max(0, int(ci[rr[0]]) - half), min(len(self.ys) - 1, int(ci[rr[-1]]) + half) + 1)
        fj = np.arange(max(0, int(cj[cc[0]]) - half), min(len(self.xs) - 1, int(cj[cc[-1]]) + half) + 1)
        map_i = np.clip(np.rint(fi / k).astype(int) - i0 // k, 0, len(ci) - 1)  # nearest coarse sample
        map_j = np.clip(np.rint(fj / k).astype(int) - j0 // k, 0, len(cj) - 1)
        mask = region[map_i][:, map_j]
        ids_f = np.full(mask.shape, -1, dtype=np.int64)
        z_f = np.full(mask.shape, np.inf)
        # Coarse samples are fine samples too: reuse their result.
        sub_i = np.flatnonzero((fi % k == 0) & (fi >= i0) & (fi <= i1))
        sub_j = np.flatnonzero((fj % k == 0) & (fj >= j0) & (fj <= j1))
        sel_c = np.ix_((fi[sub_i] - i0) // k, (fj[sub_j] - j0) // k)
        ids_f[np.ix_(sub_i, sub_j)] = ids_c[sel_c]
        z_f[np.ix_(sub_i, sub_j)] = z_c[sel_c]
        mask[np.ix_(sub_i, sub_j)] = False
        sel = np.flatnonzero(mask.ravel())
        if sel.size:
            ri, rj = np.divmod(sel, mask.shape[1])
            got_ids, got_z = self._cast(origin, rot, fi[ri], fj[rj], 0.0, ignore)
            ids_f.ravel()[sel] = got_ids
            z_f.ravel()[sel] = got_z
        depth = np.clip(-z_f, 0.0, cfg.gel_thickness_m) * (ids_f >= 0)
        touched = sorted({int(b) for b in np.unique(ids_f[depth > 0])})
        if not touched:
            return None
        for body in touched:
            scale = self._body_info(body).scale
            if scale != 1.0:
                depth = np.where(ids_f == body, depth * scale, depth)
        return (int(fi[0]), int(fj[0]), depth.astype(np.float32)), touched

    def _cast(
        self,
        origin: np.ndarray,
        rot: np.ndarray,
        fi: np.ndarray,
        fj: np.ndarray,
        z_to: float,
        ignore: tuple[np.ndarray, np.ndarray],
    ) -> tuple[np.ndarray, np.ndarray]:
        """Rays at fine samples (fi, fj) from inside the gel to height z_to; hit body ids (-1: none) and heights z.

        A ray whose first hit is the sensor's own body restarts past it. When that hit is behind the gel surface
        (the pad, the housing: fixed in the gel frame) the sample remembers the restart height, so later frames
        cast once instead of two or three times.
        """
        ids, _, z = self._cast_points(origin, rot, self.xs[fj], self.ys[fi], self._start_z[fi, fj].copy(), z_to,
                                      ignore, learn=(fi, fj))
        return ids, z

    def _cast_points(
        self,
        origin: np.ndarray,
        rot: np.ndarray,
        x: np.ndarray,
        y: np.ndarray,
        z_start: np.ndarray,
        z_to: float,
        ignore: tuple[np.ndarray, np.ndarray],
        learn: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Rays along gel +z at gel points (x, y) from heights ``z_start`` to ``z_to``: (body ids, links, z).

        ``learn``: the fine-sample indices of the points (-1: off the grid), whose own-body restart heights are
        remembered.
        """
        n = x.size
        ids = np.full(n, -1, dtype=np.int64)
        links = np.full(n, -1, dtype=np.int64)
        z = np.full(n, np.inf)
        base = origin + np.outer(x, rot[:, 0]) + np.outer(y, rot[:, 1])
        ez = rot[:, 2]
        todo = np.arange(n)
        for attempt in range(len(_RECAST_STEPS_M) + 1):
            if todo.size == 0:
                break
            zs = z_start[todo]
            fr = base[todo] + zs[:, None] * ez
            to = base[todo] + z_to * ez
            got_ids = np.empty(todo.size, dtype=np.int64)
            got_links = np.empty(todo.size, dtype=np.int64)
            frac = np.empty(todo.size)
            for s in range(0, todo.size, _MAX_RAYS_PER_BATCH):
                res = self._pb.rayTestBatch(fr[s:s + _MAX_RAYS_PER_BATCH], to[s:s + _MAX_RAYS_PER_BATCH],
                                               numThreads=1)
                got_ids[s:s + len(res)] = [r[0] for r in res]
                got_links[s:s + len(res)] = [r[1] for r in res]
                frac[s:s + len(res)] = [r[2] for r in res]
            self.rays_last_frame += todo.size
            zh = zs + frac * (z_to - zs)
            own = got_ids == self.body
            keep = ~own
            ids[todo[keep]] = got_ids[keep]
            links[todo[keep]] = got_links[keep]
            z[todo[keep]] = zh[keep]
            if attempt == len(_RECAST_STEPS_M):
                break
            step = _RECAST_STEPS_M[attempt]
            if learn is not None:
                fi, fj = learn
                behind = own & (zh < 0.0) & (fi[todo] >= 0) & (fj[todo] >= 0)  # index -1: off the grid
                np.maximum.at(self._start_z, (fi[todo[behind]], fj[todo[behind]]),
                              np.minimum(zh[behind] + step, self._max_start_z))
            z_start[todo[own]] = zh[own] + step
            todo = todo[own & (zh + step < z_to)]
        pairs, bodies = ignore  # links measured exactly, soft bodies (node splat): not by rays
        if pairs.size or bodies.size:
            skip = np.isin(ids * _LINK_KEY + links + 1, pairs) | np.isin(ids, bodies)
            ids[skip & (ids >= 0)] = -1
        z[ids < 0] = np.inf
        return ids, links, z

    def _ray_field_depth(
        self, origin: np.ndarray, rot: np.ndarray, body: int, links: list[int], ignore: tuple[np.ndarray, np.ndarray]
    ) -> Part | None:
        """Indentation of a rigid body's mesh links from a height field of rays (see height_field.py).

        The rays are cast once on the sample grid (plus a border) and the field then moves with the body, so a
        held or sliding mesh object costs rays only when it has moved too far. The field holds the body's own
        surface: a ray that first meets another object counts as a miss for it.
        """
        return self._field_part(
            origin, rot, body, _RAY_ASSEMBLY,
            lambda rel_pos, rel_rot: self._build_ray_field(origin, rot, body, links, rel_pos, rel_rot, ignore))

    def _build_ray_field(
        self, origin: np.ndarray, rot: np.ndarray, body: int, links: list[int], rel_pos: np.ndarray,
        rel_rot: np.ndarray, ignore: tuple[np.ndarray, np.ndarray],
    ) -> HeightField:
        cfg, grid = self.config, self._sample_grid
        hx, hy = cfg.sensing_width_m / 2, cfg.sensing_height_m / 2
        empty = HeightField(np.zeros((0, 0), np.float32), 0, 0, grid, rel_pos, rel_rot, (hx, hy),
                            cfg.gel_thickness_m)
        lo = np.array([np.inf, np.inf])
        hi = -lo
        for link in links:
            amin, amax = self._pb.getAABB(body, link)
            corners = np.asarray(amin) + _SIGNS.clip(0, 1) * (np.asarray(amax) - np.asarray(amin))
            local = (corners - origin) @ rot
            lmin, lmax = local.min(0), local.max(0)
            if lmin[2] > FIELD_MARGIN_M or lmax[2] < self.z_from:
                continue
            lo = np.minimum(lo, lmin[:2])
            hi = np.maximum(hi, lmax[:2])
        if not np.all(np.isfinite(lo)):
            return empty
        window = grid.stored_window(lo, hi, (hx, hy), RAY_FIELD_BORDER_M)
        if window is None:
            return empty
        f0, f1, g0, g1 = window
        fj, fi = np.meshgrid(np.arange(f0, f1), np.arange(g0, g1))
        fi, fj = fi.ravel(), fj.ravel()
        on_grid = (fi >= 0) & (fi < len(self.ys)) & (fj >= 0) & (fj < len(self.xs))
        start = np.full(fi.size, self.z_from)
        start[on_grid] = self._start_z[fi[on_grid], fj[on_grid]]  # learned restarts past the pad
        learn = (np.where(on_grid, fi, -1), np.where(on_grid, fj, -1))
        ids, _, z = self._cast_points(origin, rot, grid.x0_m + fj * grid.pitch_x_m, grid.y0_m + fi * grid.pitch_y_m,
                                      start, FIELD_MARGIN_M, ignore, learn=learn)
        z[ids != body] = np.inf
        heights = np.clip(z.reshape(g1 - g0, f1 - f0), self.z_from, FIELD_MARGIN_M)
        return HeightField(heights, f0, g0, grid, rel_pos, rel_rot, (hx, hy), cfg.gel_thickness_m,
                           interpolate_heights=True, border_m=RAY_FIELD_BORDER_M)

    # ------------------------------------------------------------------------------------------------ soft
    def _soft_depth(self, origin: np.ndarray, rot: np.ndarray, body: int) -> Part | None:
        """Imprint of an FEM soft body: node splats where nodes pass the margin, plus a Hertz imprint per contact.

        PyBullet holds a pressed soft node one collision margin off a rigid surface whatever the force, so the
        nodes' geometry alone leaves (almost) no imprint; each node still counts by ``(margin - z) * E/(E+E_gel)``,
        splatted over the node footprint. The pressure shows instead through the soft contacts PyBullet reports
        on this gel: each is treated as a Hertz contact of the fruit (radius R) under its own normal force f,
        a = (3 f R / (4 E*))^(1/3), approach d = a^2 / R, of which the gel takes its compliance share s
        ((1 - nu^2) / E, the gel incompressible). Inside the contact the gel surface is displaced by
        s (d - r^2 / (2 R)) (Hertz), a paraboloid of peak s d that meets the gel plane at r = sqrt(2) a: the
        imprint's size follows the force and the fruit's stiffness, not the FEM mesh's node spacing (a 27-node
        tomato has 24 mm between surface nodes, a splat of that size is a broad faint blur that barely moves
        when the gel slides over the skin).
        """
        cfg = self.config
        info = self._info[body]
        _, verts = self._pb.getMeshData(body, -1, flags=pybullet.MESH_DATA_SIMULATION_MESH)
        if not verts:
            return None
        nodes = np.asarray(verts, dtype=float)
        nodes = nodes[np.all(np.isfinite(nodes), axis=1)]
        if len(nodes) == 0:
            return None
        if info.splat_radius_m <= 0.0:
            info.splat_radius_m = cfg.soft_splat_radius_m or 0.6 * _median_spacing(nodes)
        if info.hertz is None:
            info.hertz = self._hertz_terms(body, nodes)
        rs = info.splat_radius_m
        hx, hy = cfg.sensing_width_m / 2, cfg.sensing_height_m / 2
        local = (nodes - origin) @ rot
        sel = (np.abs(local[:, 0]) <= hx + rs) & (np.abs(local[:, 1]) <= hy + rs)
        sel &= (local[:, 2] < info.margin_m) & (local[:, 2] > self.z_from - info.margin_m)
        pts = local[sel]
        compliance, gel_share, radius = info.hertz
        # A node pressed past the margin by p stands for the fruit's surface cut by the gel: the circle a sphere of
        # the fruit's radius leaves at depth p, sqrt(2 R p), never wider than the node footprint.
        pressed = info.margin_m - pts[:, 2]
        centres = [pts[:, :2]]
        heights = [np.minimum(pressed * info.scale, cfg.gel_thickness_m)]
        radii = [np.minimum(rs, np.sqrt(2.0 * radius * pressed))]
        xy, forces = self._soft_contacts_on_gel(body, origin, rot)
        if forces.size:
            a = (0.75 * forces * radius * compliance) ** (1.0 / 3.0)
            centres.append(xy)
            heights.append(np.minimum(gel_share * a * a / radius, cfg.gel_thickness_m))
            radii.append(math.sqrt(2.0) * a)
        c, h, r = np.concatenate(centres), np.concatenate(heights), np.concatenate(radii)
        keep = (h > 0.0) & (r > 0.0)
        if not keep.any():
            return None
        c, h, r = c[keep], h[keep], r[keep]
        j0 = int(np.searchsorted(self.xs, (c[:, 0] - r).min()))
        j1 = int(np.searchsorted(self.xs, (c[:, 0] + r).max(), side="right"))
        i0 = int(np.searchsorted(self.ys, (c[:, 1] - r).min()))
        i1 = int(np.searchsorted(self.ys, (c[:, 1] + r).max(), side="right"))
        if j1 <= j0 or i1 <= i0:
            return None
        gx = self.xs[j0:j1]
        gy = self.ys[i0:i1]
        depth = np.zeros((gy.size, gx.size))
        inv_r2 = 1.0 / (r * r)
        for chunk in range(0, len(c), 64):  # paraboloid footprint per node / contact, max-combined
            p = c[chunk:chunk + 64]
            d2 = (gy[None, :, None] - p[:, 1, None, None]) ** 2 + (gx[None, None, :] - p[:, 0, None, None]) ** 2
            foot = h[chunk:chunk + 64, None, None] * np.clip(1.0 - d2 * inv_r2[chunk:chunk + 64, None, None], 0.0, None)
            np.maximum(depth, foot.max(0), out=depth)
        if not depth.any():
            return None
        return i0, j0, depth.astype(np.float32)

    def _hertz_terms(self, body: int, nodes: np.ndarray) -> tuple[float, float, float]:
        """(1/E*, the gel's share of the approach, the fruit's radius) from the body's published material."""
        e_obj = _user_float(self.client, body, "young_modulus_pa") or RIGID_MODULUS_PA
        nu_obj = _user_float(self.client, body, "poisson_ratio")
        nu_obj = DEFAULT_SOFT_POISSON if nu_obj is None else nu_obj
        c_obj = (1.0 - nu_obj**2) / e_obj
        c_gel = (1.0 - GEL_POISSON**2) / self.config.gel_young_modulus_pa
        distances = np.sort(np.linalg.norm(nodes - nodes.mean(axis=0), axis=1))
        radius = float(distances[len(distances) // 2:].mean())  # the outer half: surface nodes
        return c_obj + c_gel, c_gel / (c_obj + c_gel), radius

    def _soft_contacts_on_gel(self, body: int, origin: np.ndarray, rot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Gel-frame (x, y) (K, 2) and normal forces (K,) N of ``body``'s pressing contacts on this gel surface."""
        cfg = self.config
        xy: list[tuple[float, float]] = []
        forces: list[float] = []
        for cp in self._pb.getContactPoints(bodyA=self.body, bodyB=body):
            if cp[9] <= 0.0:
                continue
            x, y, z = (np.asarray(cp[5]) - origin) @ rot
            if abs(x) <= cfg.sensing_width_m / 2 and abs(y) <= cfg.sensing_height_m / 2 and abs(z) <= GEL_CONTACT_Z_M:
                xy.append((x, y))
                forces.append(cp[9])
        return np.asarray(xy, dtype=float).reshape(-1, 2), np.asarray(forces, dtype=float)

    def _normal_force_on_gel(self, body: int, origin: np.ndarray, rot: np.ndarray) -> float:
        """Normal force (N) ``body`` exerts on this gel: its contacts with the sensor's body on the gel surface."""
        return float(self._soft_contacts_on_gel(body, origin, rot)[1].sum())

    # ------------------------------------------------------------------------------------------------ helpers
    def _body_info(self, body: int) -> _BodyInfo:
        """Soft/rigid type and stiffness factor of a body, read once (re-read if the id now names another body)."""
        c = self._pb
        key = tuple(c.getBodyInfo(body))
        info = self._info.get(body)
        if info is not None and info.key == key:
            return info
        soft = c.getDynamicsInfo(body, -1)[10] == _SOFT_BODY_TYPE
        e_obj = _user_float(c, body, "young_modulus_pa")
        scale = 1.0
        if e_obj is not None:
            if not e_obj > 0:
                raise ValueError(f"body {body}: user data young_modulus_pa must be > 0 Pa, got {e_obj}")
            scale = e_obj / (e_obj + self.config.gel_young_modulus_pa)
        margin = _user_float(c, body, "collision_margin_m") if soft else None
        if margin is None:
            margin = self.config.soft_collision_margin_m
        info = _BodyInfo(key=key, soft=soft, scale=scale, margin_m=float(margin), splat_radius_m=0.0, shapes={})
        self._info[body] = info
        return info

    def _shapes(self, info: _BodyInfo, body: int, link: int) -> list[_Shape] | None:
        """The link's primitive collision shapes (cached), or None if any of them needs rays.

        A link whose only shape is a convex mesh becomes its hull (PyBullet gives its vertices in the link's
        inertial frame); concave triangle meshes (no vertices from getMeshData), compounds with meshes, planes and
        heightfields need rays.
        """
        if link in info.shapes:
            return info.shapes[link]
        shapes: list[_Shape] | None = []
        data = self._pb.getCollisionShapeData(body, link)
        if len(data) == 1 and data[0][2] == _MESH:
            n, verts = self._pb.getMeshData(body, link)
            hull = _convex_hull(np.asarray(verts, dtype=float)) if n >= 4 else None
            if hull is None:
                shapes = None
            else:
                v, f = hull
                shapes = [_Shape(_HULL, np.zeros(3), 0.0, np.zeros(3), np.eye(3), verts=v, faces=f)]
            info.shapes[link] = shapes
            return shapes
        for entry in data:
            kind, dims, pos, orn = entry[2], entry[3], entry[5], entry[6]
            if kind == _SPHERE:
                half, radius = np.full(3, dims[0]), float(dims[0])
            elif kind == _BOX:
                half, radius = np.asarray(dims, dtype=float) / 2.0, 0.0
            elif kind in (_CAPSULE, _CYLINDER):
                half, radius = np.array([dims[1], dims[1], dims[0] / 2.0]), float(dims[1])
            else:
                shapes = None
                break
            shapes.append(_Shape(kind, half, radius, np.asarray(pos, dtype=float), _rotation(self.client, orn)))
        info.shapes[link] = shapes
        return shapes

    def _merge(self, parts: list[Part], bodies: tuple[int, ...]) -> ContactPatch:
        """Max-combine fine-grid parts into one window, zero-padded for the gel blur (clipped to the grid)."""
        p = self.pad
        ni, nj = len(self.ys), len(self.xs)
        i0 = max(0, min(q[0] for q in parts) - p)
        j0 = max(0, min(q[1] for q in parts) - p)
        i1 = min(ni, max(q[0] + q[2].shape[0] for q in parts) + p)
        j1 = min(nj, max(q[1] + q[2].shape[1] for q in parts) + p)
        out = np.zeros((i1 - i0, j1 - j0), dtype=np.float32)
        for pi, pj, g in parts:
            dst = out[pi - i0:pi - i0 + g.shape[0], pj - j0:pj - j0 + g.shape[1]]
            np.maximum(dst, g, out=dst)
        return ContactPatch(depth=out, i0=i0, j0=j0, bodies=bodies)


# ---------------------------------------------------------------------------------------------------- primitives
def _place_shapes(
    origin: np.ndarray, rot: np.ndarray, com_pos: np.ndarray, com_rot: np.ndarray, shapes: list[_Shape],
    lift_m: float,
) -> list[tuple]:
    """(shape, centre, axes, hull faces, xy window) in the gel frame of each shape reaching below z = lift_m.

    Hull faces are selected in a frame lowered by ``lift_m``, so their heights come back ``lift_m`` low.
    """
    lift = np.array([0.0, 0.0, lift_m])
    placed = []
    boxes = [s for s in shapes if s.kind == _BOX]
    if len(boxes) > 1:  # a compound of boxes (a ridged connector): all at once
        placed += _place_boxes(origin, rot, com_pos, com_rot, boxes, lift_m)
        shapes = [s for s in shapes if s.kind != _BOX]
    for s in shapes:
        centre = rot.T @ (com_pos + com_rot @ s.pos - origin)
        srot = rot.T @ com_rot @ s.rot  # shape axes in the gel frame (columns)
        extra = None
        if s.kind == _HULL:
            extra = _lower_faces(s, centre - lift, srot)
            window = None if extra is None else (extra[3].min(0), extra[3].max(0))
        else:
            window = _below_plane_window(s, centre - lift, srot)
        if window is not None:
            placed.append((s, centre, srot, extra, window))
    return placed


def _place_boxes(
    origin: np.ndarray, rot: np.ndarray, com_pos: np.ndarray, com_rot: np.ndarray, boxes: list[_Shape],
    lift_m: float,
) -> list[tuple]:
    """``_place_shapes`` for boxes, vectorised over them (the per-shape NumPy calls on 3-vectors cost ~30 us each)."""
    pos = np.array([b.pos for b in boxes])
    axes = rot.T @ com_rot
    centres = (com_pos - origin) @ rot + pos @ axes.T
    srots = np.matmul(axes, np.array([b.rot for b in boxes]))
    half = np.array([b.half for b in boxes])
    corners = centres[:, None, :] + np.einsum("nkj,nij->nki", _SIGNS * half[:, None, :], srots)
    z = corners[..., 2] - lift_m  # heights in the lowered frame
    a_z, b_z = z[:, _BOX_EDGES[:, 0]], z[:, _BOX_EDGES[:, 1]]
    a_xy, b_xy = corners[:, _BOX_EDGES[:, 0], :2], corners[:, _BOX_EDGES[:, 1], :2]
    cross = (a_z < 0.0) != (b_z < 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(cross, a_z / (a_z - b_z), 0.0)
    # Candidate points of the below-plane part: corners below the plane and edges' crossings of it.
    xy = np.concatenate([corners[..., :2], a_xy + t[..., None] * (b_xy - a_xy)], axis=1)
    keep = np.concatenate([z < 0.0, cross], axis=1)[..., None]
    lo = np.where(keep, xy, np.inf).min(axis=1)
    hi = np.where(keep, xy, -np.inf).max(axis=1)
    return [(b, centres[n], srots[n], None, (lo[n], hi[n])) for n, b in enumerate(boxes) if keep[n].any()]


def _below_plane_window(s: _Shape, centre: np.ndarray, srot: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """Gel-frame (x, y) bounds of the part of a shape below z = 0, or None if it is entirely above."""
    if s.kind == _SPHERE:
        if centre[2] - s.radius >= 0.0:
            return None
        rho = math.sqrt(max(s.radius**2 - max(centre[2], 0.0) ** 2, 0.0))
        return centre[:2] - rho, centre[:2] + rho
    half = s.half.copy()
    if s.kind == _CAPSULE:
        half[2] += s.radius
    corners = centre + (_SIGNS * half) @ srot.T
    if corners[:, 2].min() >= 0.0:
        return None
    below = corners[corners[:, 2] < 0.0, :2]
    a, b = corners[_BOX_EDGES[:, 0]], corners[_BOX_EDGES[:, 1]]
    cross = (a[:, 2] < 0.0) != (b[:, 2] < 0.0)
    if cross.any():
        a, b = a[cross], b[cross]
        t = a[:, 2] / (a[:, 2] - b[:, 2])
        below = np.vstack([below, a[:, :2] + t[:, None] * (b[:, :2] - a[:, :2])])
    return below.min(0), below.max(0)


def _entry_height(
    s: _Shape, centre: np.ndarray, srot: np.ndarray, gx: np.ndarray, gy: np.ndarray, z0: float
) -> np.ndarray:
    """Gel height where vertical rays from (gx, gy, z0) enter the shape (z0 if they start inside; inf: miss)."""
    if s.kind == _SPHERE:
        r2 = s.radius**2 - (gx - centre[0]) ** 2 - (gy - centre[1]) ** 2
        with np.errstate(invalid="ignore"):
            zl = centre[2] - np.sqrt(r2)
            zu = centre[2] + np.sqrt(r2)
        return np.where((r2 >= 0.0) & (zu >= z0), np.maximum(zl, z0), np.inf)
    # Ray origin o and direction d in the shape frame (d = gel +z axis seen from the shape).
    dx, dy, d = gx - centre[0], gy - centre[1], z0 - centre[2]
    o = [dx * srot[0, k] + dy * srot[1, k] + d * srot[2, k] for k in range(3)]
    dvec = srot[2, :]
    if s.kind == _BOX:
        t_in = np.full(np.broadcast(gx, gy).shape, -np.inf)
        t_out = np.full_like(t_in, np.inf)
        for k in range(3):
            h = s.half[k]
            if abs(dvec[k]) < _EPS:
                outside = np.abs(o[k]) > h
                t_out = np.where(outside, -np.inf, t_out)
                continue
            t1 = (-h - o[k]) / dvec[k]
            t2 = (h - o[k]) / dvec[k]
            t_in = np.maximum(t_in, np.minimum(t1, t2))
            t_out = np.minimum(t_out, np.maximum(t1, t2))
        t = np.where((t_out >= np.maximum(t_in, 0.0)), np.maximum(t_in, 0.0), np.inf)
        return z0 + t
    r, hl = s.radius, s.half[2]
    # Lateral surface of the infinite cylinder around the shape's z axis, kept where |z| <= hl.
    t = np.full(np.broadcast(gx, gy).shape, np.inf)
    a = dvec[0] ** 2 + dvec[1] ** 2
    if a > _EPS:
        b = o[0] * dvec[0] + o[1] * dvec[1]
        c = o[0] ** 2 + o[1] ** 2 - r * r
        disc = b * b - a * c
        with np.errstate(invalid="ignore"):
            sq = np.sqrt(disc)
        t_in, t_out = (-b - sq) / a, (-b + sq) / a
        ts = np.maximum(t_in, 0.0)
        zs = o[2] + ts * dvec[2]
        ok = (disc >= 0.0) & (t_out >= 0.0) & (np.abs(zs) <= hl)
        t = np.where(ok, ts, t)
    if s.kind == _CAPSULE:
        for zc in (-hl, hl):
            oz = o[2] - zc
            b = o[0] * dvec[0] + o[1] * dvec[1] + oz * dvec[2]
            c = o[0] ** 2 + o[1] ** 2 + oz**2 - r * r
            disc = b * b - c
            with np.errstate(invalid="ignore"):
                sq = np.sqrt(disc)
            ok = (disc >= 0.0) & (-b + sq >= 0.0)
            t = np.where(ok, np.minimum(t, np.maximum(-b - sq, 0.0)), t)
    else:  # cylinder caps
        inside = (o[0] ** 2 + o[1] ** 2 <= r * r) & (np.abs(o[2]) <= hl)
        if abs(dvec[2]) > _EPS:
            for zc in (-hl, hl):
                tc = (zc - o[2]) / dvec[2]
                ok = (tc >= 0.0) & ((o[0] + tc * dvec[0]) ** 2 + (o[1] + tc * dvec[1]) ** 2 <= r * r)
                t = np.where(ok, np.minimum(t, tc), t)
        t = np.where(inside, 0.0, t)
    return z0 + t


def _box_entry_height_grid(
    s: _Shape, centre: np.ndarray, srot: np.ndarray, xs: np.ndarray, ys: np.ndarray, z0: float
) -> np.ndarray:
    """``_entry_height`` of a box on the grid ``xs`` x ``ys`` (float32, rows = ys), from planes.

    All rays are parallel, so each slab's entry and exit parameters are linear in (x, y): a plane, evaluated as a
    row plus a column (one pass over the grid). Entry = the last slab entered, exit = the first left; about a
    third of the passes of the per-point slab test, in float32 (a plane's rounding is below 0.1 um here).
    """
    dvec = srot[2, :]  # the ray direction (gel +z) in the box frame
    # Ray origin in the box frame, o_k = ox_k x + oy_k y + oc_k.
    ox, oy = srot[0, :], srot[1, :]
    oc = -centre[0] * ox - centre[1] * oy + (z0 - centre[2]) * dvec
    t_in = t_out = outside = None
    for k in range(3):
        h = float(s.half[k])
        if abs(dvec[k]) < _EPS:  # parallel to this slab: inside it or missed everywhere
            o = _plane(ox[k], oy[k], oc[k], xs, ys)
            off = np.abs(o) > h
            outside = off if outside is None else outside | off
            continue
        # t = (+-h - o_k) / d_k; the near face is -h for d_k > 0.
        near, far = (-h, h) if dvec[k] > 0 else (h, -h)
        inv = 1.0 / dvec[k]
        t1 = _plane(-ox[k] * inv, -oy[k] * inv, (near - oc[k]) * inv, xs, ys)
        t2 = _plane(-ox[k] * inv, -oy[k] * inv, (far - oc[k]) * inv, xs, ys)
        t_in = t1 if t_in is None else np.maximum(t_in, t1, out=t_in)
        t_out = t2 if t_out is None else np.minimum(t_out, t2, out=t_out)
    shape = (len(ys), len(xs))
    if t_in is None:  # degenerate rotation: never happens for a unit direction
        return np.full(shape, np.inf, np.float32)
    np.maximum(t_in, 0.0, out=t_in)
    miss = t_out < t_in
    if outside is not None:
        miss |= outside
    t_in += np.float32(z0)
    t_in[miss] = np.inf
    return t_in


def _plane(a: float, b: float, c: float, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """a x + b y + c on the grid xs x ys (rows = ys), float32."""
    return (a * xs).astype(np.float32)[None, :] + (b * ys + c).astype(np.float32)[:, None]


def _lower_faces(s: _Shape, centre: np.ndarray, srot: np.ndarray) -> tuple[np.ndarray, ...] | None:
    """Hull faces facing the gel (outward normal z < 0) with a vertex below z = 0, in the gel frame.

    Returns (triangles (K, 3, 3), normals (K, 3), offsets (K,), their vertices' xy (3K, 2)) or None. Vertical rays
    enter a convex body through the lower face above them; a point not under a selected face is under a face
    that lies entirely above the gel plane, i.e. out of contact.
    """
    assert s.verts is not None and s.faces is not None
    v = centre + s.verts @ srot.T
    tri = v[s.faces]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    keep = (normal[:, 2] < 0.0) & (tri[:, :, 2].min(1) < 0.0)
    if not keep.any():
        return None
    tri, normal = tri[keep], normal[keep]
    offset = np.einsum("ij,ij->i", normal, tri[:, 0])
    return tri, normal, offset, tri[:, :, :2].reshape(-1, 2)


def _hull_entry_height(extra: tuple[np.ndarray, ...], gx: np.ndarray, gy: np.ndarray, pitch: float) -> np.ndarray:
    """Gel height where vertical rays at (gx, gy) enter the hull through one of the selected lower faces.

    Points are binned on a ``pitch`` grid and each face is tested only against the points in the bins its
    bounding box overlaps (a face covers a few samples).
    """
    tri, normal, offset = extra[0], extra[1], extra[2]
    shape = np.broadcast(gx, gy).shape
    x = np.broadcast_to(gx, shape).ravel()
    y = np.broadcast_to(gy, shape).ravel()
    out = np.full(x.size, np.inf)
    x0, y0 = x.min(), y.min()
    bj = ((x - x0) / pitch).astype(np.int64)
    bi = ((y - y0) / pitch).astype(np.int64)
    nbi, nbj = int(bi.max()) + 1, int(bj.max()) + 1
    order = np.argsort(bi * nbj + bj, kind="stable")
    sorted_keys = (bi * nbj + bj)[order]
    fx, fy = tri[:, :, 0], tri[:, :, 1]
    j0 = np.clip(np.floor((fx.min(1) - x0) / pitch), 0, nbj).astype(np.int64)
    j1 = np.clip(np.floor((fx.max(1) - x0) / pitch), -1, nbj - 1).astype(np.int64)
    i0 = np.clip(np.floor((fy.min(1) - y0) / pitch), 0, nbi).astype(np.int64)
    i1 = np.clip(np.floor((fy.max(1) - y0) / pitch), -1, nbi - 1).astype(np.int64)
    ni, nj = np.maximum(i1 - i0 + 1, 0), np.maximum(j1 - j0 + 1, 0)
    count = ni * nj
    face = np.repeat(np.arange(len(tri)), count)
    local = np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
    keys = (i0[face] + local // nj[face]) * nbj + j0[face] + local % nj[face]
    start = np.searchsorted(sorted_keys, keys, side="left")
    hits = np.searchsorted(sorted_keys, keys, side="right") - start
    pair_face = np.repeat(face, hits)
    pair_point = order[np.repeat(start, hits) + np.arange(hits.sum()) - np.repeat(np.cumsum(hits) - hits, hits)]
    px, py = x[pair_point], y[pair_point]
    t = tri[pair_face]
    e0 = (t[:, 1, 0] - t[:, 0, 0]) * (py - t[:, 0, 1]) - (t[:, 1, 1] - t[:, 0, 1]) * (px - t[:, 0, 0])
    e1 = (t[:, 2, 0] - t[:, 1, 0]) * (py - t[:, 1, 1]) - (t[:, 2, 1] - t[:, 1, 1]) * (px - t[:, 1, 0])
    e2 = (t[:, 0, 0] - t[:, 2, 0]) * (py - t[:, 2, 1]) - (t[:, 0, 1] - t[:, 2, 1]) * (px - t[:, 2, 0])
    tol = 1e-14  # m^2: points on a shared edge belong to both faces, no cracks
    inside = ((e0 >= -tol) & (e1 >= -tol) & (e2 >= -tol)) | ((e0 <= tol) & (e1 <= tol) & (e2 <= tol))
    nf = normal[pair_face[inside]]
    z = (offset[pair_face[inside]] - nf[:, 0] * px[inside] - nf[:, 1] * py[inside]) / nf[:, 2]
    np.minimum.at(out, pair_point[inside], z)
    return out.reshape(shape)


def _convex_hull(points: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """Incremental 3D convex hull: (vertices, outward triangles), or None if the points are (nearly) flat."""
    pts = np.unique(points, axis=0)
    if len(pts) < 4:
        return None
    scale = float(np.ptp(pts, axis=0).max())
    eps = 1e-9 * scale
    i0 = int(np.argmin(pts[:, 0]))
    i1 = int(np.argmax(((pts - pts[i0]) ** 2).sum(1)))
    line = pts[i1] - pts[i0]
    i2 = int(np.argmax((np.cross(pts - pts[i0], line) ** 2).sum(1)))
    nrm = np.cross(line, pts[i2] - pts[i0])
    dist = (pts - pts[i0]) @ nrm
    i3 = int(np.argmax(np.abs(dist)))
    if abs(dist[i3]) < eps * np.linalg.norm(nrm) * 1e3:
        return None
    faces = np.array([[i0, i1, i2], [i0, i2, i3], [i0, i3, i1], [i1, i3, i2]])
    inner = pts[[i0, i1, i2, i3]].mean(0)

    def planes(f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        t = pts[f]
        n = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        return n, np.einsum("ij,ij->i", n, t[:, 0])

    n, d = planes(faces)
    flip = n @ inner - d > 0.0
    faces[flip] = faces[flip][:, [0, 2, 1]]
    n, d = planes(faces)
    order = np.argsort(-np.abs((pts - inner) @ np.ones(3)))  # roughly outside-in: fewer faces to replace
    for p in order:
        if p in (i0, i1, i2, i3):
            continue
        visible = n @ pts[p] - d > eps
        if not visible.any():
            continue
        vf = faces[visible]
        edges = np.concatenate([vf[:, [0, 1]], vf[:, [1, 2]], vf[:, [2, 0]]])
        keys = set((edges[:, 0] * len(pts) + edges[:, 1]).tolist())
        horizon = [e for e in edges.tolist() if e[1] * len(pts) + e[0] not in keys]
        new = np.array([[a, b, p] for a, b in horizon])
        nn, nd = planes(new)
        faces = np.vstack([faces[~visible], new])
        n = np.vstack([n[~visible], nn])
        d = np.concatenate([d[~visible], nd])
    used = np.unique(faces)
    remap = np.full(len(pts), -1)
    remap[used] = np.arange(len(used))
    return pts[used], remap[faces]


# ---------------------------------------------------------------------------------------------------- small helpers
def _rotation(client: BulletClient, orn: tuple[float, ...]) -> np.ndarray:
    return np.array(client.getMatrixFromQuaternion(orn), dtype=float).reshape(3, 3)


def _second_difference(d: np.ndarray) -> np.ndarray:
    """max(|d[i-1] - 2 d[i] + d[i+1]|) over rows and columns, zero outside."""
    p = np.pad(d, 1)
    rows = np.abs(p[:-2, 1:-1] - 2.0 * d + p[2:, 1:-1])
    cols = np.abs(p[1:-1, :-2] - 2.0 * d + p[1:-1, 2:])
    return np.maximum(rows, cols)


def _dilate(mask: np.ndarray) -> np.ndarray:
    """3x3 binary dilation."""
    out = mask.copy()
    out[1:] |= mask[:-1]
    out[:-1] |= mask[1:]
    tmp = out.copy()
    out[:, 1:] |= tmp[:, :-1]
    out[:, :-1] |= tmp[:, 1:]
    return out


def _index_range(pos: np.ndarray, lo: float, hi: float, k: int) -> tuple[int, int]:
    """Indices [a, b] (multiples of k, within pos) of the samples covering [lo, hi] plus one sample each side."""
    a = int(np.searchsorted(pos, lo, side="left")) - 1
    b = int(np.searchsorted(pos, hi, side="right"))
    last = ((len(pos) - 1) // k) * k
    a = (max(a, 0) // k) * k
    b = min(last, -(-min(b, len(pos) - 1) // k) * k)
    return a, b


def _median_spacing(nodes: np.ndarray) -> float:
    """Median nearest-neighbour distance of (a sample of) the mesh nodes."""
    sample = nodes[:: max(1, len(nodes) // 200)]
    d2 = ((sample[:, None, :] - nodes[None, :, :]) ** 2).sum(-1)
    d2[d2 <= 0.0] = np.inf
    return float(np.sqrt(np.median(d2.min(1))))


def _user_float(client: BulletClient, body: int, key: str) -> float | None:
    """A numeric PyBullet user data value of the body, or None when absent."""
    uid = client.getUserDataId(body, key)
    if uid is None or uid < 0:
        return None
    raw = client.getUserData(uid)
    text = raw.decode() if isinstance(raw, bytes) else str(raw)
    try:
        return float(text)
    except ValueError as exc:
        raise ValueError(f"body {body}: user data {key!r} must be a number, got {text!r}") from exc
