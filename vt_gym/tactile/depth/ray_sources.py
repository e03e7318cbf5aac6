"""Depth sources of links PyBullet's rays must measure: concave meshes, compounds with meshes, planes, heightfields.

A rigid body's ray links are read from a height field of rays (see height_field.py) that moves with the body, so a
held or sliding mesh object costs rays only when it has moved too far. Other bodies' ray links are cast every
frame, first on a coarse grid over their AABBs, then on the fine grid only around the coarse hits (point samples:
an edge is placed to within half a sample pitch).
"""

from __future__ import annotations

import numpy as np

from vt_gym.sim.client import BoundClient
from vt_gym.tactile.depth.discovery import BodyCatalog
from vt_gym.tactile.depth.height_field import FIELD_MARGIN_M, RAY_FIELD_BORDER_M, HeightField
from vt_gym.tactile.depth.primitives import CORNER_SIGNS
from vt_gym.tactile.depth.rays import RayCaster, RayExclusions
from vt_gym.tactile.depth.reuse import PartCache
from vt_gym.tactile.depth.source import Imprint, SourceKey, SourceKind


class MeshRaySource:
    """Ray links of bodies that are not rigid, cast every frame: coarse grid, then fine around the hits."""

    def __init__(self, pb: BoundClient, caster: RayCaster, catalog: BodyCatalog, links: dict[int, list[int]],
                 exclusions: RayExclusions):
        self._pb, self._caster, self._catalog = pb, caster, catalog
        self.links, self.exclusions = links, exclusions

    def imprint(self, origin: np.ndarray, rot: np.ndarray) -> Imprint | None:
        samples = self._caster.samples
        cfg, xs, ys = samples.config, samples.xs_m, samples.ys_m
        k = int(cfg.coarse_factor)
        hx, hy = samples.half_extent_m
        pairs = [(body, link) for body, body_links in self.links.items() for link in body_links]
        lo, hi = _links_xy_bounds(self._pb, pairs, origin, rot, cfg.probe_margin_m, samples.z_from_m)
        if not np.all(np.isfinite(lo)):
            return None
        lo = np.maximum(lo, (-hx, -hy))
        hi = np.minimum(hi, (hx, hy))
        if np.any(lo > hi):
            return None
        # Coarse samples are the fine samples whose indices are multiples of k.
        j0, j1 = _index_range(xs, lo[0], hi[0], k)
        i0, i1 = _index_range(ys, lo[1], hi[1], k)
        ci = np.arange(i0, i1 + 1, k)
        cj = np.arange(j0, j1 + 1, k)
        gi, gj = np.meshgrid(ci, cj, indexing="ij")
        ids_c, z_c = self._caster.cast_samples(origin, rot, gi.ravel(), gj.ravel(), cfg.probe_margin_m,
                                               self.exclusions)
        ids_c, z_c = ids_c.reshape(gi.shape), z_c.reshape(gi.shape)
        near = ids_c >= 0
        if not near.any():
            return None
        # Fine rays in the cells of near coarse samples, and one cell around coarse samples in contact (a sharp
        # edge may end anywhere before the next coarse sample).
        region = near | dilate(near & (z_c < 0.0))
        rr = np.flatnonzero(region.any(1))
        cc = np.flatnonzero(region.any(0))
        half = k // 2
        fi = np.arange(max(0, int(ci[rr[0]]) - half), min(len(ys) - 1, int(ci[rr[-1]]) + half) + 1)
        fj = np.arange(max(0, int(cj[cc[0]]) - half), min(len(xs) - 1, int(cj[cc[-1]]) + half) + 1)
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
            got_ids, got_z = self._caster.cast_samples(origin, rot, fi[ri], fj[rj], 0.0, self.exclusions)
            ids_f.ravel()[sel] = got_ids
            z_f.ravel()[sel] = got_z
        depth = np.clip(-z_f, 0.0, cfg.gel_thickness_m) * (ids_f >= 0)
        touched = sorted({int(b) for b in np.unique(ids_f[depth > 0])})
        if not touched:
            return None
        for body in touched:
            scale = self._catalog.info(body).scale
            if scale != 1.0:
                depth = np.where(ids_f == body, depth * scale, depth)
        return Imprint((int(fi[0]), int(fj[0]), depth.astype(np.float32)), tuple(touched))


class RayFieldSource:
    """A rigid body's ray links, through one height field of rays that moves with the body.

    The field holds the body's own surface: a ray that first meets another object counts as a miss for it.
    """

    def __init__(self, pb: BoundClient, cache: PartCache, caster: RayCaster, body: int, links: list[int],
                 scale: float, exclusions: RayExclusions):
        self._pb, self._cache, self._caster = pb, cache, caster
        self.body, self.links, self.scale, self.exclusions = body, links, scale, exclusions
        self.key = SourceKey(body, SourceKind.BODY_RAYS)

    def imprint(self, origin: np.ndarray, rot: np.ndarray) -> Imprint | None:
        return self._cache.body_field_imprint(self._pb, self.key, origin, rot, self.scale, self._build)

    def _build(self, origin: np.ndarray, rot: np.ndarray, rel_pos: np.ndarray, rel_rot: np.ndarray) -> HeightField:
        """One ray per sample (plus a border) from the learned start heights up to FIELD_MARGIN_M above the gel."""
        caster = self._caster
        samples = caster.samples
        grid, hx_hy, thickness = samples.points, samples.half_extent_m, samples.config.gel_thickness_m
        empty = HeightField(np.zeros((0, 0), np.float32), 0, 0, grid, rel_pos, rel_rot, hx_hy, thickness)
        pairs = [(self.body, link) for link in self.links]
        lo, hi = _links_xy_bounds(self._pb, pairs, origin, rot, FIELD_MARGIN_M, samples.z_from_m)
        if not np.all(np.isfinite(lo)):
            return empty
        window = grid.stored_window(lo, hi, hx_hy, RAY_FIELD_BORDER_M)
        if window is None:
            return empty
        f0, f1, g0, g1 = window
        fj, fi = np.meshgrid(np.arange(f0, f1), np.arange(g0, g1))
        fi, fj = fi.ravel(), fj.ravel()
        on_grid = (fi >= 0) & (fi < len(samples.ys_m)) & (fj >= 0) & (fj < len(samples.xs_m))
        start = np.full(fi.size, samples.z_from_m)
        start[on_grid] = caster.start_z[fi[on_grid], fj[on_grid]]  # learned restarts past the pad
        learn = (np.where(on_grid, fi, -1), np.where(on_grid, fj, -1))
        ids, _, z = caster.cast_points(origin, rot, grid.x0_m + fj * grid.pitch_x_m, grid.y0_m + fi * grid.pitch_y_m,
                                       start, FIELD_MARGIN_M, self.exclusions, learn=learn)
        z[ids != self.body] = np.inf
        heights = np.clip(z.reshape(g1 - g0, f1 - f0), samples.z_from_m, FIELD_MARGIN_M)
        return HeightField(heights, f0, g0, grid, rel_pos, rel_rot, hx_hy, thickness,
                           interpolate_heights=True, border_m=RAY_FIELD_BORDER_M, floor_m=samples.z_from_m)


def _links_xy_bounds(
    pb: BoundClient, links: list[tuple[int, int]], origin: np.ndarray, rot: np.ndarray, z_top_m: float,
    z_from_m: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Gel-frame (x, y) bounds of the (body, link) AABBs that reach between z_from_m and z_top_m (inf: none)."""
    lo = np.array([np.inf, np.inf])
    hi = -lo
    for body, link in links:
        amin, amax = pb.getAABB(body, link)
        corners = np.asarray(amin) + CORNER_SIGNS.clip(0, 1) * (np.asarray(amax) - np.asarray(amin))
        local = (corners - origin) @ rot
        lmin, lmax = local.min(0), local.max(0)
        if lmin[2] > z_top_m or lmax[2] < z_from_m:
            continue
        lo = np.minimum(lo, lmin[:2])
        hi = np.maximum(hi, lmax[:2])
    return lo, hi


def dilate(mask: np.ndarray) -> np.ndarray:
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
