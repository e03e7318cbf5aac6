"""Depth sources of links made of analytic shapes (primitives, compounds of them, convex hulls).

A link's shapes are intersected exactly on every fine sample of the region where they are below the gel plane;
samples on edges and rims are supersampled (box filter) so that an edge lands where it is, not on the nearest
sample. A rigid body of flat faces, compounds or hulls is instead read from one height field of all its links
(see height_field.py), which a held, creeping body reuses for many frames.
"""

from __future__ import annotations

import bisect
import math

import numpy as np

from vt_gym.sim.client import BoundClient
from vt_gym.tactile.depth.frames import in_gel, link_pose
from vt_gym.tactile.depth.height_field import FIELD_BORDER_M, FIELD_MARGIN_M, HeightField
from vt_gym.tactile.depth.placement import (
    PlacedShape,
    kernel_shapes,
    place_shapes,
    placed_window,
    shape_indentation,
)
from vt_gym.tactile.depth.primitive_kernels import exact_indentation
from vt_gym.tactile.depth.primitives import Shape
from vt_gym.tactile.depth.reuse import PartCache
from vt_gym.tactile.depth.sampling import GelSamples
from vt_gym.tactile.depth.source import Imprint, Part, SourceKey, SourceKind


class ExactLinkSource:
    """One link's analytic shapes, intersected exactly (reused while the link has not moved relative to the gel)."""

    def __init__(self, pb: BoundClient, samples: GelSamples, cache: PartCache, body: int, link: int,
                 shapes: list[Shape], scale: float):
        self._pb, self._samples, self._cache = pb, samples, cache
        self.body, self.link, self.shapes, self.scale = body, link, shapes, scale
        self.key = SourceKey(body, SourceKind.LINK_SHAPES, link)

    def imprint(self, origin: np.ndarray, rot: np.ndarray) -> Imprint | None:
        com_pos, com_rot = link_pose(self._pb, self.body, self.link)
        rel_pos, rel_rot = in_gel(origin, rot, com_pos, com_rot)
        reused = self._cache.reused(self.key, rel_pos, rel_rot, self.scale)
        if reused is not None:
            part = reused[0]
        else:
            part = self._measure(origin, rot, com_pos, com_rot)
            self._cache.store(self.key, rel_pos, rel_rot, part, self.scale)
        return None if part is None else Imprint(part, (self.body,))

    def _measure(self, origin: np.ndarray, rot: np.ndarray, com_pos: np.ndarray, com_rot: np.ndarray) -> Part | None:
        """Indentation on the fine samples where the shapes are below z = 0, supersampled on edges and rims."""
        if not (all(map(math.isfinite, com_pos.tolist())) and all(map(math.isfinite, com_rot.ravel().tolist()))):
            return None
        placed = place_shapes(origin, rot, com_pos, com_rot, self.shapes, 0.0)
        if not placed:
            return None
        samples = self._samples
        xs, ys = samples.xs_m, samples.ys_m
        lo, hi = placed_window(placed)
        hx, hy = samples.half_extent_m
        lo = np.maximum(lo, (-hx, -hy))
        hi = np.minimum(hi, (hx, hy))
        # One sample more on each side: a cell whose centre is outside the region may still be partly covered.
        j0 = max(0, _search(xs, lo[0], "left") - 1)
        j1 = min(len(xs), _search(xs, hi[0], "right") + 1)
        i0 = max(0, _search(ys, lo[1], "left") - 1)
        i1 = min(len(ys), _search(ys, hi[1], "right") + 1)
        if j1 <= j0 or i1 <= i0:
            return None
        cfg = samples.config
        if all(p.hull_faces is None for p in placed):  # primitives only: one compiled pass
            depth = exact_indentation(*kernel_shapes(placed, samples.pitch_x_m, samples.pitch_y_m), xs[j0:j1],
                                      ys[i0:i1], samples.z_from_m, cfg.gel_thickness_m, int(cfg.supersample),
                                      cfg.supersample_threshold_m, samples.pitch_x_m, samples.pitch_y_m)
            if not depth.any():
                return None
        else:
            depth = self._measure_with_hulls(placed, i0, i1, j0, j1)
            if depth is None:
                return None
        if self.scale != 1.0:
            depth *= self.scale
        return i0, j0, depth.astype(np.float32)

    def _measure_with_hulls(self, placed: list[PlacedShape], i0: int, i1: int, j0: int, j1: int) -> np.ndarray | None:
        """``_measure``'s indentation when a hull is among the shapes (NumPy rasteriser and sub-sample pass)."""
        samples = self._samples
        xs, ys = samples.xs_m, samples.ys_m
        depth = shape_indentation(placed, xs[j0:j1][None, :], ys[i0:i1][:, None], samples)
        if not depth.any():
            return None
        # Edges and rims (large second difference): replace the point sample by the cell average of sub x sub
        # sub-samples, so that an edge between two samples still lands at its true position after the blur.
        cfg = samples.config
        sub = int(cfg.supersample)
        if sub > 1:
            fi, fj = np.nonzero(second_difference(depth) > cfg.supersample_threshold_m)
            if fi.size:
                offs = (np.arange(sub) - (sub - 1) / 2.0) / sub
                sx = xs[j0 + fj][:, None, None] + offs[None, None, :] * samples.pitch_x_m
                sy = ys[i0 + fi][:, None, None] + offs[None, :, None] * samples.pitch_y_m
                depth[fi, fj] = shape_indentation(placed, sx, sy, samples).mean(axis=(1, 2))
        return depth


class ShapeFieldSource:
    """A rigid body's analytic shapes on all its links, through one height field that moves with the body."""

    def __init__(self, pb: BoundClient, samples: GelSamples, cache: PartCache, body: int,
                 links: list[tuple[int, list[Shape]]], scale: float):
        self._pb, self._samples, self._cache = pb, samples, cache
        self.body, self.links, self.scale = body, links, scale
        self.key = SourceKey(body, SourceKind.BODY_SHAPES)

    def imprint(self, origin: np.ndarray, rot: np.ndarray) -> Imprint | None:
        return self._cache.body_field_imprint(self._pb, self.key, origin, rot, self.scale, self._build)

    def _build(self, origin: np.ndarray, rot: np.ndarray, rel_pos: np.ndarray, rel_rot: np.ndarray) -> HeightField:
        """Exact entry heights of the shapes' surface up to FIELD_MARGIN_M above the gel, on the fine grid.

        ``rel_pos``/``rel_rot``: the pose of the body's base frame in the gel frame, which the field moves with.
        """
        samples, fine = self._samples, self._samples.fine
        # Nothing near the gel: no need to look again until it moves.
        empty = HeightField(np.zeros((0, 0), np.float32), 0, 0, fine, rel_pos, rel_rot, samples.half_extent_m,
                            samples.config.gel_thickness_m)
        placed: list[PlacedShape] = []
        poses = [link_pose(self._pb, self.body, link) for link, _ in self.links]
        for (com_pos, com_rot), (_, shapes) in zip(poses, self.links):
            if not (np.all(np.isfinite(com_pos)) and np.all(np.isfinite(com_rot))):
                return empty
            # Windows below z = FIELD_MARGIN_M; hull faces placed in a frame lowered by it (heights come back +).
            placed += place_shapes(origin, rot, com_pos, com_rot, shapes, FIELD_MARGIN_M)
        if not placed:
            return empty
        lo, hi = placed_window(placed)
        window = fine.stored_window(lo, hi, samples.half_extent_m, FIELD_BORDER_M)
        if window is None:
            return empty
        f0, f1, g0, g1 = window
        gx = (fine.x0_m + np.arange(f0, f1) * fine.pitch_x_m)[None, :]
        gy = (fine.y0_m + np.arange(g0, g1) * fine.pitch_y_m)[:, None]
        z = shape_indentation(placed, gx, gy, samples, raw=True, hull_lift_m=FIELD_MARGIN_M)
        heights = np.clip(z, samples.z_from_m, FIELD_MARGIN_M)
        return HeightField(heights, f0, g0, fine, rel_pos, rel_rot, samples.half_extent_m,
                           samples.config.gel_thickness_m, floor_m=samples.z_from_m)


_SORTED_LISTS: dict[int, tuple[np.ndarray, list[float]]] = {}


def _search(values: np.ndarray, x: float, side: str) -> int:
    """``np.searchsorted(values, x, side)`` for an ascending float array, by bisection of a cached list (a NumPy
    call on a scalar costs several microseconds; this runs four times per frame). Non-finite x goes to NumPy."""
    if not math.isfinite(x):
        return int(np.searchsorted(values, x, side=side))
    hit = _SORTED_LISTS.get(id(values))
    if hit is None or hit[0] is not values:
        hit = (values, values.tolist())  # holds the array, so its id stays its own while cached
        _SORTED_LISTS[id(values)] = hit
    return (bisect.bisect_left if side == "left" else bisect.bisect_right)(hit[1], x)


def second_difference(d: np.ndarray) -> np.ndarray:
    """max(|d[i-1] - 2 d[i] + d[i+1]|) over rows and columns, zero outside."""
    p = np.pad(d, 1)
    rows = np.abs(p[:-2, 1:-1] - 2.0 * d + p[2:, 1:-1])
    cols = np.abs(p[1:-1, :-2] - 2.0 * d + p[1:-1, 2:])
    return np.maximum(rows, cols)
