"""Depth source of FEM soft bodies, which PyBullet's rays do not hit: node splats plus an imprint from the force.

PyBullet holds a pressed soft node one collision margin off a rigid surface whatever the force, so the nodes'
geometry alone leaves (almost) no imprint; the pressure shows instead through the soft contacts PyBullet reports on
the gel. On the elastic layer (the default) the fruit's whole normal force on the gel makes the law's imprint of a
sphere of the fruit's radius; with ``gel_model="per_point_spring"`` each contact is a Hertz contact under its own
normal force (footprint and depth from the force and both materials).
"""

from __future__ import annotations

import math

import numpy as np
import pybullet

from vt_gym.sim.client import BoundClient
from vt_gym.sim.gel_law import GEL_POISSON_RATIO, ElasticLayer
from vt_gym.tactile.depth.discovery import BodyInfo, user_float
from vt_gym.tactile.depth.sampling import GelSamples
from vt_gym.tactile.depth.source import Imprint
from vt_gym.tactile.depth.splats import splat_paraboloids

# Contacts within GEL_CONTACT_Z_M of the gel plane press on this gel; the DIGIT gel is nearly incompressible.
GEL_CONTACT_Z_M = 3e-3
GEL_POISSON = 0.5
DEFAULT_SOFT_POISSON = 0.4  # fruit tissue, when a soft body does not publish poisson_ratio
RIGID_MODULUS_PA = 1e9


class SoftBodySource:
    """The imprint of one FEM soft body on the gel of ``gel_body``."""

    def __init__(self, pb: BoundClient, samples: GelSamples, gel_body: int, body: int, info: BodyInfo):
        self._pb, self._samples = pb, samples
        self.gel_body, self.body, self.info = gel_body, body, info

    def imprint(self, origin: np.ndarray, rot: np.ndarray) -> Imprint | None:
        """Node splats where nodes pass the margin, plus a Hertz imprint per contact.

        Each node still counts by ``(margin - z) * E/(E+E_gel)``, splatted over the node footprint. Each contact
        on this gel is a Hertz contact of the fruit (radius R) under its own normal force f,
        a = (3 f R / (4 E*))^(1/3), approach d = a^2 / R, of which the gel takes its compliance share s
        ((1 - nu^2) / E, the gel incompressible). Inside the contact the gel surface is displaced by
        s (d - r^2 / (2 R)) (Hertz), a paraboloid of peak s d that meets the gel plane at r = sqrt(2) a: the
        imprint's size follows the force and the fruit's stiffness, not the FEM mesh's node spacing (a 27-node
        tomato has 24 mm between surface nodes, a splat of that size is a broad faint blur that barely moves
        when the gel slides over the skin).

        With ``gel_model="elastic_layer"`` the contacts' part is instead the elastic-layer law's imprint of a rigid
        sphere of the fruit's radius under the body's whole force on this gel (``_layer_imprint``): PyBullet's
        deformable contacts leave the pad rigid, so the law says how deep that force sinks into the gel.
        """
        samples, info, body = self._samples, self.info, self.body
        cfg, xs, ys = samples.config, samples.xs_m, samples.ys_m
        _, verts = self._pb.getMeshData(body, -1, flags=pybullet.MESH_DATA_SIMULATION_MESH)
        if not verts:
            return None
        nodes = np.asarray(verts, dtype=float)
        finite = np.isfinite(nodes)
        if not finite.all():
            nodes = nodes[finite.all(axis=1)]
            if len(nodes) == 0:
                return None
        if info.splat_radius_m <= 0.0:
            info.splat_radius_m = cfg.soft_splat_radius_m or 0.6 * _median_spacing(nodes)
        if info.hertz is None:
            info.hertz = self._hertz_terms(nodes)
        rs = info.splat_radius_m
        hx, hy = samples.half_extent_m
        local = (nodes - origin) @ rot
        sel = (np.abs(local[:, 0]) <= hx + rs) & (np.abs(local[:, 1]) <= hy + rs)
        sel &= (local[:, 2] < info.margin_m) & (local[:, 2] > samples.z_from_m - info.margin_m)
        pts = local[sel]
        compliance, gel_share, radius = info.hertz
        xy, forces = self._contacts_on_gel(origin, rot)
        if len(pts) == 0 and forces.size == 0:
            return None  # near the gel (the broadphase found it) but no node past the margin and no contact
        # A node pressed past the margin by p stands for the fruit's surface cut by the gel: the circle a sphere of
        # the fruit's radius leaves at depth p, sqrt(2 R p), never wider than the node footprint.
        pressed = info.margin_m - pts[:, 2]
        centres = [pts[:, :2]]
        heights = [np.minimum(pressed * info.scale, cfg.gel_thickness_m)]
        radii = [np.minimum(rs, np.sqrt(2.0 * radius * pressed))]
        if forces.size and cfg.gel_model == "elastic_layer":
            centre, depth_m, contact_radius_m = self._layer_imprint(xy, forces, radius)
            centres.append(centre)
            heights.append(np.array([min(depth_m, cfg.gel_thickness_m)]))
            radii.append(np.array([contact_radius_m]))
        elif forces.size:
            a = (0.75 * forces * radius * compliance) ** (1.0 / 3.0)
            centres.append(xy)
            heights.append(np.minimum(gel_share * a * a / radius, cfg.gel_thickness_m))
            radii.append(math.sqrt(2.0) * a)
        c, h, r = np.concatenate(centres), np.concatenate(heights), np.concatenate(radii)
        keep = (h > 0.0) & (r > 0.0)
        if not keep.any():
            return None
        c, h, r = c[keep], h[keep], r[keep]
        j0 = int(np.searchsorted(xs, (c[:, 0] - r).min()))
        j1 = int(np.searchsorted(xs, (c[:, 0] + r).max(), side="right"))
        i0 = int(np.searchsorted(ys, (c[:, 1] - r).min()))
        i1 = int(np.searchsorted(ys, (c[:, 1] + r).max(), side="right"))
        if j1 <= j0 or i1 <= i0:
            return None
        gx = xs[j0:j1]
        gy = ys[i0:i1]
        # paraboloid footprint per node / contact, max-combined
        f64 = np.float64
        depth = splat_paraboloids(np.ascontiguousarray(c[:, 0], f64), np.ascontiguousarray(c[:, 1], f64),
                                  np.ascontiguousarray(h, f64), np.ascontiguousarray(r, f64),
                                  np.ascontiguousarray(gx, f64), np.ascontiguousarray(gy, f64))
        if not depth.any():
            return None
        return Imprint((i0, j0, depth.astype(np.float32)), (body,))

    def _layer_imprint(self, xy: np.ndarray, forces: np.ndarray, radius_m: float
                       ) -> tuple[np.ndarray, float, float]:
        """Centre (1, 2), depth d = sqrt(F t / (pi R E*)) and radius a = sqrt(2 R d) of a sphere of the fruit's radius
        R pressed with the body's total force F on this gel, at the force-weighted centre of its contacts; the
        paraboloid of peak d and radius a is the sphere's cap d - r^2 / (2 R)."""
        cfg = self._samples.config
        layer = ElasticLayer(cfg.gel_young_modulus_pa, GEL_POISSON_RATIO, cfg.gel_thickness_m)
        total = float(forces.sum())
        centre = (forces @ xy / total).reshape(1, 2)
        depth = layer.sphere_indentation_m(radius_m, total)
        return centre, depth, layer.sphere_contact_radius_m(radius_m, depth)

    def _hertz_terms(self, nodes: np.ndarray) -> tuple[float, float, float]:
        """(1/E*, the gel's share of the approach, the fruit's radius) from the body's published material."""
        e_obj = user_float(self._pb, self.body, "young_modulus_pa") or RIGID_MODULUS_PA
        nu_obj = user_float(self._pb, self.body, "poisson_ratio")
        nu_obj = DEFAULT_SOFT_POISSON if nu_obj is None else nu_obj
        c_obj = (1.0 - nu_obj**2) / e_obj
        c_gel = (1.0 - GEL_POISSON**2) / self._samples.config.gel_young_modulus_pa
        distances = np.sort(np.linalg.norm(nodes - nodes.mean(axis=0), axis=1))
        radius = float(distances[len(distances) // 2:].mean())  # the outer half: surface nodes
        return c_obj + c_gel, c_gel / (c_obj + c_gel), radius

    def _contacts_on_gel(self, origin: np.ndarray, rot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Gel-frame (x, y) (K, 2) and normal forces (K,) N of the body's pressing contacts on this gel surface."""
        hx, hy = self._samples.half_extent_m
        xy: list[tuple[float, float]] = []
        forces: list[float] = []
        for cp in self._pb.getContactPoints(bodyA=self.gel_body, bodyB=self.body):
            if cp[9] <= 0.0:
                continue
            x, y, z = (np.asarray(cp[5]) - origin) @ rot
            if abs(x) <= hx and abs(y) <= hy and abs(z) <= GEL_CONTACT_Z_M:
                xy.append((x, y))
                forces.append(cp[9])
        return np.asarray(xy, dtype=float).reshape(-1, 2), np.asarray(forces, dtype=float)


def _median_spacing(nodes: np.ndarray) -> float:
    """Median nearest-neighbour distance of (a sample of) the mesh nodes."""
    sample = nodes[:: max(1, len(nodes) // 200)]
    d2 = ((sample[:, None, :] - nodes[None, :, :]) ** 2).sum(-1)
    d2[d2 <= 0.0] = np.inf
    return float(np.sqrt(np.median(d2.min(1))))
