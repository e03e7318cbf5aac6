"""A link's shapes placed in the gel frame, and the heights where vertical rays enter them at gel points."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from vt_gym.tactile.depth.box_raster import lower_to_boxes_entry, place_boxes
from vt_gym.tactile.depth.hull_raster import raster_lower_faces
from vt_gym.tactile.depth.hulls import hull_entry_height, lower_faces
from vt_gym.tactile.depth.primitives import (
    BOX,
    CAPSULE,
    CYLINDER,
    HULL,
    KERNEL_KIND,
    Shape,
    below_plane_window,
    entry_height,
)
from vt_gym.tactile.depth.sampling import GelSamples

_BOXED = (BOX, CAPSULE, CYLINDER)  # kinds placed by the compiled box pass


class PlacedShape(NamedTuple):
    """A shape in the gel frame: its centre, axes (columns), lower hull faces (hulls only) and xy window."""

    shape: Shape
    centre: np.ndarray
    axes: np.ndarray
    hull_faces: tuple[np.ndarray, ...] | None
    window: tuple[np.ndarray, np.ndarray]  # (x, y) bounds of its part below the gel plane


def place_shapes(
    origin: np.ndarray, rot: np.ndarray, com_pos: np.ndarray, com_rot: np.ndarray, shapes: list[Shape],
    lift_m: float,
) -> list[PlacedShape]:
    """The shapes of a link at world pose (com_pos, com_rot) that reach below z = lift_m of the gel frame.

    Hull faces are selected in a frame lowered by ``lift_m``, so their heights come back ``lift_m`` low.
    """
    lift = np.array([0.0, 0.0, lift_m])
    placed = []
    boxed = [s for s in shapes if s.kind in _BOXED]
    if boxed:  # boxes, cylinders and capsules (their window is their bounding box's): all in one compiled pass
        placed += _place_boxes(origin, rot, com_pos, com_rot, boxed, lift_m)
        shapes = [s for s in shapes if s.kind not in _BOXED]
    for s in shapes:
        centre = rot.T @ (com_pos + com_rot @ s.pos - origin)
        srot = rot.T @ com_rot @ s.rot  # shape axes in the gel frame (columns)
        faces = None
        if s.kind == HULL:
            faces = lower_faces(s, centre - lift, srot)
            window = None if faces is None else (faces[3].min(0), faces[3].max(0))
        else:
            window = below_plane_window(s, centre - lift, srot)
        if window is not None:
            placed.append(PlacedShape(s, centre, srot, faces, window))
    return placed


def _place_boxes(
    origin: np.ndarray, rot: np.ndarray, com_pos: np.ndarray, com_rot: np.ndarray, boxes: list[Shape],
    lift_m: float,
) -> list[PlacedShape]:
    """``place_shapes`` for boxes, cylinders and capsules, all at once in one compiled pass (per-shape NumPy calls
    on 3-vectors cost ~30 us each); their windows are those of ``below_plane_window``."""
    pos, rots, half = _box_stack(boxes)
    centres, srots, lo, hi, below = place_boxes(origin, rot, com_pos, com_rot, pos, rots, half, float(lift_m))
    return [PlacedShape(b, centres[n], srots[n], None, (lo[n], hi[n])) for n, b in enumerate(boxes) if below[n]]


# A link's boxes stacked once, keyed by the boxes' ids (an entry holds the shapes, so no id is reused while cached).
_BOX_STACKS: dict[tuple[int, ...], tuple[list[Shape], tuple[np.ndarray, np.ndarray, np.ndarray]]] = {}
_BOX_STACKS_SIZE = 256


def _box_stack(boxes: list[Shape]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    key = tuple(map(id, boxes))
    hit = _BOX_STACKS.get(key)
    if hit is not None:
        return hit[1]
    # the box bounding each shape: a capsule's caps stick out of its cylinder by the radius
    half = np.array([b.half for b in boxes], dtype=np.float64).reshape(-1, 3)
    half[:, 2] += [b.radius if b.kind == CAPSULE else 0.0 for b in boxes]
    stack = (np.array([b.pos for b in boxes], dtype=np.float64), np.array([b.rot for b in boxes], dtype=np.float64),
             half)
    if len(_BOX_STACKS) >= _BOX_STACKS_SIZE:
        _BOX_STACKS.pop(next(iter(_BOX_STACKS)))
    _BOX_STACKS[key] = (list(boxes), stack)  # holds the shapes: their ids stay theirs while cached
    return stack


def placed_window(placed: list[PlacedShape]) -> tuple[np.ndarray, np.ndarray]:
    """Gel-frame (x, y) bounds of all the placed shapes' windows."""
    if len(placed) == 1:  # what np.min/np.max of one window give: new arrays of its dtype
        return np.array(placed[0].window[0]), np.array(placed[0].window[1])
    return np.min([p.window[0] for p in placed], axis=0), np.max([p.window[1] for p in placed], axis=0)


def shape_indentation(
    placed: list[PlacedShape], gx: np.ndarray, gy: np.ndarray, samples: GelSamples, *, raw: bool = False,
    hull_lift_m: float = 0.0,
) -> np.ndarray:
    """Indentation (m, unscaled) of placed shapes at gel points (gx, gy) (broadcast).

    ``raw``: the entry heights z themselves (inf where no shape is hit) instead of the clipped indentation;
    ``hull_lift_m`` is added to hull heights whose faces were placed in a frame lowered by that much.

    Each shape is evaluated only on the samples inside its own below-the-gel window (a ridge of a textured
    connector covers a thin band of the patch), which keeps many-shape compounds cheap.
    """
    pitch_x_m, pitch_y_m = samples.pitch_x_m, samples.pitch_y_m
    shape = np.broadcast(gx, gy).shape
    z = np.full(shape, np.inf, np.float32 if raw else np.float64)  # raw heights are stored as float32 fields
    grid = gx.ndim == 2 and gx.shape[0] == 1 and gy.shape[1] == 1
    if not grid:  # sub-samples (N, sub, sub) around N sample points: select whole points per shape
        cx = np.broadcast_to(gx, shape).reshape(shape[0], -1).mean(axis=1)
        cy = np.broadcast_to(gy, shape).reshape(shape[0], -1).mean(axis=1)
    if grid:
        grid_x = np.ascontiguousarray(gx[0], dtype=np.float64)
        grid_y = np.ascontiguousarray(gy[:, 0], dtype=np.float64)
    if grid:  # boxes: all in one compiled pass, in place
        boxes = [p for p in placed if p.shape.kind == BOX]
        if boxes:
            lower_to_boxes_entry(*_box_arrays(boxes, pitch_x_m, pitch_y_m), grid_x, grid_y, samples.z_from_m, z)
            placed = [p for p in placed if p.shape.kind != BOX]
    for s, centre, srot, faces, window in placed:
        (x0, y0), (x1, y1) = window
        x0, x1, y0, y1 = x0 - pitch_x_m, x1 + pitch_x_m, y0 - pitch_y_m, y1 + pitch_y_m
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
        if grid and faces is not None:  # compiled, in place
            raster_lower_faces(faces[0], faces[1], faces[2], grid_x[j0:j1], grid_y[i0:i1], z[i0:i1, j0:j1],
                               hull_lift_m)
            continue
        if faces is not None:
            height = hull_entry_height(faces, sx, sy, samples.bin_m) + hull_lift_m
        else:
            height = entry_height(s, centre, srot, sx, sy, samples.z_from_m)
        if grid:  # a view: in place
            view = z[sub]
            np.minimum(view, height, out=view)
        else:  # an index array selects a copy
            z[sub] = np.minimum(z[sub], height)
    return z if raw else np.clip(-z, 0.0, samples.config.gel_thickness_m)


def _box_arrays(boxes: list[PlacedShape], pitch_x_m: float, pitch_y_m: float) -> tuple[np.ndarray, ...]:
    """Half sizes, centres, axes and windows (x0, x1, y0, y1) widened by a pitch of placed boxes, stacked."""
    halves = np.array([p.shape.half for p in boxes], dtype=np.float64)
    centres = np.array([p.centre for p in boxes], dtype=np.float64)
    srots = np.array([p.axes for p in boxes], dtype=np.float64)
    windows = np.array([(p.window[0][0] - pitch_x_m, p.window[1][0] + pitch_x_m, p.window[0][1] - pitch_y_m,
                         p.window[1][1] + pitch_y_m) for p in boxes], dtype=np.float64)
    return halves, centres, srots, windows


def kernel_shapes(placed: list[PlacedShape], pitch_x_m: float, pitch_y_m: float) -> tuple[np.ndarray, ...]:
    """Placed primitives (no hulls) as the arrays of ``primitive_kernels.exact_indentation``: kinds, radii, half
    sizes, centres, axes and windows (x0, x1, y0, y1) widened by a pitch, as ``shape_indentation`` widens them."""
    kinds = np.array([KERNEL_KIND[p.shape.kind] for p in placed], dtype=np.int64)
    radii = np.array([p.shape.radius for p in placed], dtype=np.float64)
    halves = np.array([p.shape.half for p in placed], dtype=np.float64).reshape(-1, 3)
    centres = np.array([p.centre for p in placed], dtype=np.float64).reshape(-1, 3)
    srots = np.array([p.axes for p in placed], dtype=np.float64).reshape(-1, 3, 3)
    windows = np.array([(p.window[0][0] - pitch_x_m, p.window[1][0] + pitch_x_m, p.window[0][1] - pitch_y_m,
                         p.window[1][1] + pitch_y_m) for p in placed], dtype=np.float64).reshape(-1, 4)
    return kinds, radii, halves, centres, srots, windows
