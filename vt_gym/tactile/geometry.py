"""Contact geometry: which bodies press into the gel, and how deep (metres), on the fine sample grid.

This is the only tactile part that talks to PyBullet (through :mod:`vt_gym.tactile.depth`). An object surface
point at gel height z < 0 indents the gel by -z, clipped to the gel thickness; the gel pad behind z = 0 is a rigid
box with soft contact, so rigid objects really interpenetrate it by 0.1-2 mm (on the default elastic layer this
overlap gives only the imprint's shape, see below). Each touching link is measured by
the depth source that fits what it is made of:

* analytic shapes (spheres, boxes, capsules, cylinders, compounds of them, a convex mesh's hull): exact
  intersection per link (``depth.shape_sources.ExactLinkSource``), or one height field per rigid body
  (``ShapeFieldSource``);
* everything else (concave meshes, compounds with meshes, planes, heightfields): PyBullet's rays, through a
  height field per rigid body (``depth.ray_sources.RayFieldSource``) or cast every frame (``MeshRaySource``);
* FEM soft bodies: node splats plus an imprint from the contact force (the elastic layer's sphere, or Hertz
  contacts with the per-point model; ``depth.soft_contact.SoftBodySource``).

With ``config.gel_model == "elastic_layer"`` a rigid body's overlap only gives the imprint's shape: its depth is
lowered until the elastic-layer law integrates it to the body's normal force on this gel's pad link
(``depth.law_imprint``; docs/gel.md).

The optics then smooth the patch (gel elasticity) and upsample it to image pixels.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vt_gym.sim.client import BoundClient, BulletClient
from vt_gym.sim.gel_law import ELASTIC_LAYER, GEL_POISSON_RATIO, ElasticLayer
from vt_gym.tactile.config import DigitConfig, ImageGrid
from vt_gym.tactile.depth.discovery import BodyCatalog, BodyInfo, ProbeBox
from vt_gym.tactile.depth.frames import rotation
from vt_gym.tactile.depth.law_imprint import LawImprints, PadForces, dome_recess_m
from vt_gym.tactile.depth.ray_sources import MeshRaySource, RayFieldSource
from vt_gym.tactile.depth.rays import RayCaster, RayExclusions
from vt_gym.tactile.depth.reuse import PartCache
from vt_gym.tactile.depth.sampling import GelSamples
from vt_gym.tactile.depth.shape_sources import ExactLinkSource, ShapeFieldSource
from vt_gym.tactile.depth.soft_contact import SoftBodySource
from vt_gym.tactile.depth.source import DepthSource, OneBodySource, Part, max_combined


@dataclass(frozen=True)
class ContactPatch:
    """Raw (unsmoothed) indentation (m) on fine samples ``[i0:i0+h, j0:j0+w]`` of the grid, zero-padded for blur."""

    depth: np.ndarray
    i0: int
    j0: int
    bodies: tuple[int, ...]


class GelGeometry:
    """Indentation of the gel of link ``link`` of ``body`` (gel frame = that link's frame, see the module doc).

    ``contact_link``: the link of ``body`` whose contact forces are the gel's (the robot's pad link, behind a gel
    frame that has no collision shape of its own). Used only with ``config.gel_model == "elastic_layer"``; without it
    the gel frame's link is the pad, which must then have a collision shape (else a ValueError: its force would be
    zero and no imprint would ever show).
    """

    def __init__(self, client: BulletClient, body: int, link: int, width: int, height: int, config: DigitConfig,
                 *, contact_link: int | None = None):
        self.client = client
        self._pb = BoundClient(client)  # the hot loop's PyBullet calls, bound once
        self.body = int(body)
        self.link = int(link)
        self.width = int(width)
        self.height = int(height)
        self.config = cfg = config
        self.grid = grid = ImageGrid.build(self.width, self.height, cfg)
        self._samples = samples = GelSamples.of(grid, cfg)
        self.k = int(cfg.coarse_factor)
        self.xs = samples.xs_m
        self.ys = samples.ys_m
        self.z_from = samples.z_from_m
        self.pitch_x_m = samples.pitch_x_m  # fine sample pitch
        self.pitch_y_m = samples.pitch_y_m
        sigma_samples = cfg.gel_smoothing_sigma_m / min(self.pitch_x_m, self.pitch_y_m)
        self.pad = math.ceil(3.0 * sigma_samples) + 1
        self._probe = ProbeBox.of(cfg, self.z_from)
        self._catalog = BodyCatalog(self._pb, cfg)
        self._cache = PartCache()
        self._fields = self._cache.fields  # the stored height fields (one per rigid body), see height_field.py
        self._rays = RayCaster(self._pb, self.body, samples)
        self.law: LawImprints | None = None
        if cfg.gel_model == ELASTIC_LAYER:
            pad = self.link if contact_link is None else int(contact_link)
            if contact_link is None and not self._pb.getCollisionShapeData(self.body, pad):
                raise ValueError(f'gel_model="elastic_layer" reads the gel\'s force from its pad link, and link {pad} '
                                 f"of body {self.body} has no collision shape: pass contact_link (the pad link)")
            layer = ElasticLayer(cfg.gel_young_modulus_pa, GEL_POISSON_RATIO, cfg.gel_thickness_m)
            self.law = LawImprints(PadForces(self._pb, self.body, pad), layer, self.pitch_x_m * self.pitch_y_m,
                                   dome_recess_m(self.xs, self.ys, cfg.gel_dome_radius_m))

    @property
    def rays_last_frame(self) -> int:
        """Rays cast by the last ``compute``."""
        return self._rays.count

    def pose(self) -> tuple[np.ndarray, np.ndarray]:
        """World origin (3,) and rotation (3, 3) of the gel frame (columns = gel x, y, z axes)."""
        c = self._pb
        if self.link < 0:
            pos, orn = c.getBasePositionAndOrientation(self.body)
        else:
            state = c.getLinkState(self.body, self.link, computeForwardKinematics=True)
            pos, orn = state[4], state[5]
        return np.asarray(pos, dtype=float), rotation(c, orn)

    def clear_cache(self) -> None:
        """Forget per-body data (call after resetSimulation if body ids are reused)."""
        self._catalog.clear()
        self._cache.clear()

    def forget_poses(self) -> None:
        """Forget what depends on where bodies were (height fields, last imprints), keep what they are made of."""
        self._cache.clear()

    def compute(self) -> ContactPatch | None:
        """Indentation patch of everything touching the gel now, or None when nothing indents it."""
        self._rays.count = 0
        law = self.law
        forces = law.read_forces() if law is not None else {}
        origin, rot = self.pose()
        o, r = origin.tolist(), rot.tolist()
        if not all(map(math.isfinite, [*o, *r[0], *r[1], *r[2]])):
            return None  # an exploded simulation: no contact rather than garbage (the env flags instability)
        hits = self._probe.overlapping(self._pb, o, r)
        if not hits:
            return None
        parts: list[Part] = []
        bodies: list[int] = []
        rigid: dict[tuple[int, ...], list[Part]] = {}  # elastic layer: the rigid bodies' overlaps, solved below
        rigid_sources: dict[tuple[int, ...], list[DepthSource]] = {}
        sources = self._sources(hits)
        for source in sources:
            imprint = source.imprint(origin, rot)
            if imprint is None:
                continue
            if law is not None and not isinstance(source, SoftBodySource):
                rigid.setdefault(imprint.bodies, []).append(imprint.part)
                rigid_sources.setdefault(imprint.bodies, []).append(source)
                continue
            parts.append(imprint.part)
            bodies.extend(b for b in imprint.bodies if b not in bodies)
        if law is not None:
            self._add_forced_without_overlap(forces, sources, rigid, rigid_sources)
        if rigid:
            assert law is not None
            normal = rot[:, 2]

            def remeasure(group: tuple[int, ...], shift_m: float) -> list[Part]:
                """The group's overlap with the gel plane moved out by ``shift_m`` (the gel's x, y grid unchanged)."""
                moved = origin + normal * shift_m
                found = (source.imprint(moved, rot) for source in rigid_sources[group])
                return [imprint.part for imprint in found if imprint is not None]

            law_parts, law_bodies = law.apply(forces, rigid, remeasure)
            parts.extend(law_parts)
            bodies.extend(b for b in law_bodies if b not in bodies)
        if not parts:
            return None
        return self._merge(parts, tuple(bodies))

    @staticmethod
    def _add_forced_without_overlap(forces: dict[int, float], sources: list[DepthSource],
                                    rigid: dict[tuple[int, ...], list[Part]],
                                    rigid_sources: dict[tuple[int, ...], list[DepthSource]]) -> None:
        """Bodies with a pad force and no overlap join ``rigid`` with no parts and their own (single-body) sources,
        so that the law's imprint can measure them with the gel plane moved out (depth.law_imprint)."""
        imprinted = {b for group in rigid for b in group}
        for body, force in forces.items():
            if force > 0.0 and body not in imprinted:
                own = [s for s in sources
                       if isinstance(s, OneBodySource) and s.body == body and not isinstance(s, SoftBodySource)]
                if own:
                    rigid[(body,)] = []
                    rigid_sources[(body,)] = own

    def _sources(self, hits: list[tuple[int, int]]) -> list[DepthSource]:
        """The depth sources of the links the broadphase found, in measuring order.

        Exact links, then shape fields, ray fields, per-frame rays and soft bodies: the rays skip what the shapes
        and the soft contacts measure, and the ray fields learn the ray starts the per-frame rays then use.
        """
        pb, samples, cache, catalog = self._pb, self._samples, self._cache, self._catalog
        exact: list[DepthSource] = []
        shape_fields: dict[int, DepthSource] = {}
        ray_links: dict[int, list[int]] = {}  # body -> its hit links that need rays
        ray_bodies: dict[int, BodyInfo] = {}
        shape_links: list[tuple[int, int]] = []  # (body, link) measured from shapes: rays must not count them again
        soft: dict[int, DepthSource] = {}
        for body, link in hits:
            if body == self.body:
                continue
            info = catalog.info(body)
            if info.soft:
                if body not in soft:
                    soft[body] = SoftBodySource(pb, samples, self.body, body, info)
                continue
            shapes = catalog.shapes(info, body, link)
            if shapes is None:
                ray_links.setdefault(body, []).append(link)
                ray_bodies[body] = info
                continue
            shape_links.append((body, link))
            assembly = catalog.assembly(info, body)
            if assembly:
                if body not in shape_fields:
                    shape_fields[body] = ShapeFieldSource(pb, samples, cache, body, assembly, info.scale)
                continue
            exact.append(ExactLinkSource(pb, samples, cache, body, link, shapes, info.scale))
        sources = exact + list(shape_fields.values())
        if ray_links:
            exclusions = RayExclusions.of(shape_links, list(soft))
            for body in [b for b in ray_links if catalog.is_rigid(ray_bodies[b], b)]:
                del ray_links[body]
                info = ray_bodies[body]
                assert info.ray_links is not None  # set by is_rigid
                sources.append(RayFieldSource(pb, cache, self._rays, body, info.ray_links, info.scale, exclusions))
            if ray_links:
                sources.append(MeshRaySource(pb, self._rays, catalog, ray_links, exclusions))
        return sources + list(soft.values())

    def _merge(self, parts: list[Part], bodies: tuple[int, ...]) -> ContactPatch:
        """Max-combine fine-grid parts into one window, zero-padded for the gel blur (clipped to the grid)."""
        p = self.pad
        ni, nj = len(self.ys), len(self.xs)
        i0 = max(0, min(q[0] for q in parts) - p)
        j0 = max(0, min(q[1] for q in parts) - p)
        i1 = min(ni, max(q[0] + q[2].shape[0] for q in parts) + p)
        j1 = min(nj, max(q[1] + q[2].shape[1] for q in parts) + p)
        return ContactPatch(depth=max_combined(parts, i0, j0, i1, j1), i0=i0, j0=j0, bodies=bodies)
