"""A link's shapes placed in the gel frame, and the heights where vertical rays enter them at gel points."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from vt_gym.tactile.depth.hulls import hull_entry_height, lower_faces
from vt_gym.tactile.depth.primitives import (
    BOX,
    BOX_EDGES,
    CORNER_SIGNS,
    HULL,
    Shape,
    below_plane_window,
    box_entry_height_grid,
    entry_height,
)
from vt_gym.tactile.depth.sampling import GelSamples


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
    boxes = [s for s in shapes if s.kind == BOX]
    if len(boxes) > 1:  # a compound of boxes (a ridged connector): all at once
        placed += _place_boxes(origin, rot, com_pos, com_rot, boxes, lift_m)
        shapes = [s for s in shapes if s.kind != BOX]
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
    """``place_shapes`` for boxes, vectorised over them (the per-shape NumPy calls on 3-vectors cost ~30 us each)."""
    pos = np.array([b.pos for b in boxes])
    axes = rot.T @ com_rot
    centres = (com_pos - origin) @ rot + pos @ axes.T
    srots = np.matmul(axes, np.array([b.rot for b in boxes]))
    half = np.array([b.half for b in boxes])
    corners = centres[:, None, :] + np.einsum("nkj,nij->nki", CORNER_SIGNS * half[:, None, :], srots)
    z = corners[..., 2] - lift_m  # heights in the lowered frame
    a_z, b_z = z[:, BOX_EDGES[:, 0]], z[:, BOX_EDGES[:, 1]]
    a_xy, b_xy = corners[:, BOX_EDGES[:, 0], :2], corners[:, BOX_EDGES[:, 1], :2]
    cross = (a_z < 0.0) != (b_z < 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(cross, a_z / (a_z - b_z), 0.0)
    # Candidate points of the below-plane part: corners below the plane and edges' crossings of it.
    xy = np.concatenate([corners[..., :2], a_xy + t[..., None] * (b_xy - a_xy)], axis=1)
    keep = np.concatenate([z < 0.0, cross], axis=1)[..., None]
    lo = np.where(keep, xy, np.inf).min(axis=1)
    hi = np.where(keep, xy, -np.inf).max(axis=1)
    return [PlacedShape(b, centres[n], srots[n], None, (lo[n], hi[n])) for n, b in enumerate(boxes) if keep[n].any()]


def placed_window(placed: list[PlacedShape]) -> tuple[np.ndarray, np.ndarray]:
    """Gel-frame (x, y) bounds of all the placed shapes' windows."""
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
        if faces is not None:
            height = hull_entry_height(faces, sx, sy, samples.bin_m) + hull_lift_m
        elif grid and s.kind == BOX:
            height = box_entry_height_grid(s, centre, srot, sx[0], sy[:, 0], samples.z_from_m)
        else:
            height = entry_height(s, centre, srot, sx, sy, samples.z_from_m)
        if grid:  # a view: in place
            view = z[sub]
            np.minimum(view, height, out=view)
        else:  # an index array selects a copy
            z[sub] = np.minimum(z[sub], height)
    return z if raw else np.clip(-z, 0.0, samples.config.gel_thickness_m)
