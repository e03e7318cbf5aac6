"""Reuse a rigid body's surface heights while it moves a little relative to the gel (a held, creeping object).

A body made of many primitives (the rough connector's ridges), a hull or a mesh costs a millisecond or more to
intersect with the gel's rays, and a held object creeps and rocks by micrometres every frame, so the exact
per-frame result can almost never be reused as is. But a rigid surface does not change: its height above the gel
plane, sampled once around the contact (on the renderer's 5x supersampling grid, or one ray per sample for meshes),
can be moved with the body.

For a small relative motion (new -> old gel coordinates ``q0 = D q + e``, D close to the identity) a point
(x, y) of the gel sees the surface at height::

    z(x, y) = (Z0(D_xy (x, y) + e_xy) - D_zx x - D_zy y - e_z) / D_zz

i.e. an in-plane rigid warp (``cv2.warpAffine``, bilinear) of the stored heights Z0 minus a plane; the
indentation is formed on the stored points first and then warped (see ``depth``). Ignoring the
tilt's coupling of height into the in-plane shift costs |z| x tilt: at the 0.06 rad allowed, 30 um for a point
0.5 mm deep in the gel, 0.12 mm (1.6 px at QVGA) at the deepest points of a connector pressed 2 mm in. The field
is rebuilt (exactly) once the link has moved so far that the stored window no longer covers the
sensing area, tilted past FIELD_MAX_TILT_RAD, or approached by more than the height margin stored above the gel
(or moved away, if some stored heights were clamped at the floor).

Heights are stored clamped to [start of the rays inside the gel, ``margin_m`` above it]: "no surface here" and
"surface far above" are the same thing to the gel, and a bounded field interpolates without NaN/inf.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from vt_gym.tactile.depth.field_kernels import (
    BOX_SIZE,
    below_span,
    field_window,
    plane_indentation,
    plane_indentation_box,
    positive_box,
)

# Stored window: the sensing area plus this border, so a link may slide this far before the field is rebuilt.
# Rays cost more per point than the NumPy primitives, so ray fields store a wider border (fewer rebuilds).
FIELD_BORDER_M = 1.5e-3
RAY_FIELD_BORDER_M = 3e-3
# Heights are kept up to this far above the gel plane: the link may approach the gel by 0.8 x this before rebuild.
FIELD_MARGIN_M = 1.5e-3
# Largest tilt (rad) of the link relative to its pose at build time; beyond it the field is rebuilt exactly.
# The move is exact to first order except that the tilt couples a point's height z into its in-plane position:
# |z| x tilt, 30 um (0.4 px at QVGA) for a point 0.5 mm deep in the gel, 0.12 mm for one 2 mm deep. A held plug
# rocks by a few hundredths of a radian within a few frames; a tighter bound rebuilds nearly every frame.
FIELD_MAX_TILT_RAD = 6e-2
_NO_RING = np.zeros((0, 0), np.float32)


@dataclass(frozen=True)
class FineGrid:
    """The supersampling grid: ``sub`` x ``sub`` fine points per sample cell, fine index f = sample j * sub + m.

    Fine point f lies at ``x0_m + f * pitch_x_m`` (f may be negative or past the grid: the border of a field).
    """

    x0_m: float
    y0_m: float
    pitch_x_m: float
    pitch_y_m: float
    sub: int
    n_cols: int  # sample columns of the gel grid
    n_rows: int

    @classmethod
    def of(cls, xs: np.ndarray, ys: np.ndarray, sub: int) -> FineGrid:
        px = float(xs[1] - xs[0]) / sub if len(xs) > 1 else 1.0
        py = float(ys[1] - ys[0]) / sub if len(ys) > 1 else 1.0
        off = (sub - 1) / 2.0
        return cls(float(xs[0]) - off * px, float(ys[0]) - off * py, px, py, sub, len(xs), len(ys))

    def cols_covering(self, lo_m: float, hi_m: float, border: int = 0) -> tuple[int, int]:
        """Fine column range [a, b) covering x in [lo, hi], at most ``border`` fine points outside the grid."""
        a = math.floor((lo_m - self.x0_m) / self.pitch_x_m)
        b = math.ceil((hi_m - self.x0_m) / self.pitch_x_m) + 1
        return max(a, -border), min(b, self.n_cols * self.sub + border)

    def rows_covering(self, lo_m: float, hi_m: float, border: int = 0) -> tuple[int, int]:
        a = math.floor((lo_m - self.y0_m) / self.pitch_y_m)
        b = math.ceil((hi_m - self.y0_m) / self.pitch_y_m) + 1
        return max(a, -border), min(b, self.n_rows * self.sub + border)

    def stored_window(
        self, lo_m: np.ndarray, hi_m: np.ndarray, half_extent_m: tuple[float, float], border_m: float
    ) -> tuple[int, int, int, int] | None:
        """Fine ranges (f0, f1, g0, g1) of the gel-frame box [lo, hi] within the sensing area plus ``border_m``."""
        hx, hy = half_extent_m
        lo = np.maximum(lo_m, (-hx - border_m, -hy - border_m))
        hi = np.minimum(hi_m, (hx + border_m, hy + border_m))
        f0, f1 = self.cols_covering(lo[0], hi[0], int(np.ceil(border_m / self.pitch_x_m)))
        g0, g1 = self.rows_covering(lo[1], hi[1], int(np.ceil(border_m / self.pitch_y_m)))
        return None if f1 <= f0 or g1 <= g0 else (f0, f1, g0, g1)


class HeightField:
    """Entry heights Z0 (m, gel frame at build time) of one rigid link on fine points [g0:, f0:] of a FineGrid."""

    def __init__(
        self,
        heights: np.ndarray,
        f0: int,
        g0: int,
        grid: FineGrid,
        rel_pos: np.ndarray,
        rel_rot: np.ndarray,
        half_extent_m: tuple[float, float],
        thickness_m: float,
        interpolate_heights: bool = False,
        border_m: float = FIELD_BORDER_M,
        floor_m: float | None = None,
    ):
        # interpolate_heights: for point samples as coarse as the sample grid (rays), where interpolating the
        # clipped indentation would smear a curved contact's rim outwards by up to slope x pitch / 4 (40 um on
        # a 10 mm sphere); heights interpolate to second order there. Fine fields interpolate the indentation.
        self.interpolate_heights = bool(interpolate_heights)
        self.border_m = float(border_m)  # how far beyond the sensing area the heights were stored
        self.heights = np.ascontiguousarray(heights, dtype=np.float32)
        self._work_buffer: np.ndarray | None = None  # see _work
        self._ring_px = grid.sub // 2 + 1  # zero ring around a block: how far a cell's box filter reaches past it
        self._row_min = self.heights.min(axis=1) if self.heights.size else np.zeros(0, np.float32)
        self._col_min = self.heights.min(axis=0) if self.heights.size else np.zeros(0, np.float32)
        # Plain floats for the per-frame tests: every row (column) reaches below a plane above these.
        self._rows_all_below = float(self._row_min.max()) if self.heights.size else 0.0
        self._cols_all_below = float(self._col_min.max()) if self.heights.size else 0.0
        self._lowest = float(self._row_min.min()) if self.heights.size else 0.0
        self.f0, self.g0 = int(f0), int(g0)
        # A link that moves away from the gel keeps every stored height exact (the ones clamped at the margin only
        # get further out of reach), unless some were clamped at the floor (``floor_m``, where the rays start):
        # those may stand for a surface deeper still. Without floor-clamped heights the field allows any retreat.
        floor_clamped = floor_m is None or (self.heights.size > 0 and self._lowest <= floor_m + 1e-9)
        self._max_retreat_m = 0.8 * FIELD_MARGIN_M if floor_clamped else float("inf")
        # The stored points' gel coordinates (float32 is exact to 1 nm here), for the plane of ``depth``.
        n_rows, n_cols = self.heights.shape if self.heights.size else (0, 0)
        self._x_m = (grid.x0_m + (self.f0 + np.arange(n_cols)) * grid.pitch_x_m).astype(np.float32)
        self._y_m = (grid.y0_m + (self.g0 + np.arange(n_rows)) * grid.pitch_y_m).astype(np.float32)
        self.grid = grid
        self.rel_pos = np.array(rel_pos, dtype=float)
        self.rel_rot = np.array(rel_rot, dtype=float)
        self.half_extent_m = half_extent_m
        self.thickness_m = float(thickness_m)
        h, w = self.heights.shape if self.heights.size else (1, 1)
        # Lateral bounds (m) of the stored window, to find where it lands after a move.
        # Plain floats: read by the per-frame bookkeeping.
        lo_x, lo_y = grid.x0_m + self.f0 * grid.pitch_x_m, grid.y0_m + self.g0 * grid.pitch_y_m
        hi_x, hi_y = lo_x + (w - 1) * grid.pitch_x_m, lo_y + (h - 1) * grid.pitch_y_m
        self._lo_list, self._hi_list = (lo_x, lo_y), (hi_x, hi_y)
        self._box_list = [(x, y) for x in (lo_x, hi_x) for y in (lo_y, hi_y)]
        # the same numbers for field_kernels.field_window
        self._grid_params = (grid.x0_m, grid.y0_m, grid.pitch_x_m, grid.pitch_y_m, grid.sub, grid.n_cols,
                             grid.n_rows)
        self._field_params = (lo_x, lo_y, hi_x, hi_y, self.f0, self.g0)
        hx, hy = half_extent_m
        self._corner_list = [(sx * hx, sy * hy) for sx in (-1, 1) for sy in (-1, 1)]

    def _motion(self, rel_pos: np.ndarray, rel_rot: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """(D, e) with q_old = D q_new + e, or None when the move is too large for the stored field.

        The corner tests run on plain floats: this runs every frame, and NumPy's per-call cost on 3-vectors is
        what a frame's bookkeeping would otherwise be made of.
        """
        d = self.rel_rot @ rel_rot.T
        e = self.rel_pos - d @ rel_pos
        (d00, d01, _), (d10, d11, _), (d20, d21, _) = d.tolist()
        e0, e1, e2 = e.tolist()
        if abs(d20) > FIELD_MAX_TILT_RAD or abs(d21) > FIELD_MAX_TILT_RAD:
            return None
        hx, hy = self.half_extent_m
        border = self.border_m - max(self.grid.pitch_x_m, self.grid.pitch_y_m)
        reach, retreat = 0.8 * FIELD_MARGIN_M, self._max_retreat_m
        for cx, cy in self._corner_list:
            # Where the sensing corner was in the stored field, and how far the stored heights moved down there
            # (up: the link approached the gel, which the stored margin bounds).
            up = cx * d20 + cy * d21 + e2
            if (abs(cx * d00 + cy * d01 + e0) > hx + border or abs(cx * d10 + cy * d11 + e1) > hy + border
                    or up > reach or -up > retreat):
                return None
        return d, e

    def depth(self, rel_pos: np.ndarray, rel_rot: np.ndarray) -> tuple[bool, tuple[int, int, np.ndarray] | None]:
        """(valid, part): the link's raw indentation on the sample grid now, from the stored heights.

        ``valid`` is False when the link moved too far for this field (rebuild it); ``part`` is None when it is
        valid but nothing indents the gel.
        """
        motion = self._motion(np.asarray(rel_pos, dtype=float), np.asarray(rel_rot, dtype=float))
        if motion is None:
            return False, None
        d, e = motion
        if self.heights.size == 0:  # nothing of the link was within the margin: still out of contact
            return True, None
        g = self.grid
        s = g.sub
        px, py = g.pitch_x_m, g.pitch_y_m
        status = 2
        if not self.interpolate_heights:  # the bookkeeping compiled (field_kernels.field_window), same floats
            status, ints, floats = field_window(d, e, self._grid_params, self._field_params, self._row_min,
                                                self._col_min, (self._rows_all_below, self._cols_all_below))
            if status == 0:
                return True, None
        if status == 2:
            window = self._window(d, e)
            if window is None or window[0] == "sampled":
                return True, None if window is None else self._sampled_heights(d, e, *window[1])
            ints, floats = window[1], window[2]
        i0, i1, j0, j1, ra, rb, ca, cb = ints.tolist() if isinstance(ints, np.ndarray) else ints
        u0, u1, v0, v1, x_c, y_c, a_x, a_y, plane_top = floats.tolist() if isinstance(floats, np.ndarray) else floats
        (d00, d01, _), (d10, d11, _), (_, _, d22) = d.tolist()
        e0, e1, e2 = e.tolist()
        u = [u0, u1, 0.0]
        v = [v0, v1, 0.0]
        # The block sits in a reused buffer inside a zero ring `pad` wide: each sample is the mean over its cell of
        # fine points, so the indentation is box-filtered once (s x s points, the cell; a cell centred just outside
        # the block still averages the points inside it), then read at the samples' old positions (bilinear)
        # instead of moving every point.
        pad = self._ring_px
        # (plane - Z0) / D_zz clipped to [0, T] is (plane - Z0) clipped to [0, T D_zz], divided by D_zz after the
        # (linear) filter and warp: on the samples, 25 times fewer points. The plane at the stored points is
        # x_term[col] + y_term[row]; one compiled pass writes the block and its ring (see field_kernels).
        top = self.thickness_m * d22
        plane = (e0, e1, e2, a_x, a_y)
        top_m = top if plane_top - self._lowest > top else math.inf
        # One compiled pass when its float64 sums are exact (then it equals OpenCV's blur to the bit), else the
        # indentation and OpenCV's box filter.
        ring = plane_indentation_box(self.heights, self._x_m, self._y_m, (ra, rb), (ca, cb), plane, top_m,
                                     pad) if s == BOX_SIZE else _NO_RING
        if ring.size == 0:
            work = self._work()
            plane_indentation(self.heights, self._x_m, self._y_m, (ra, rb), (ca, cb), plane, top_m, work, pad)
            ring = work[ra:rb + 2 * pad, ca:cb + 2 * pad]
            cv2.blur(ring, (s, s), dst=ring, borderType=cv2.BORDER_CONSTANT)
        ra, ca = ra - pad, ca - pad
        # in the computed block (which starts at stored point (ra, ca))
        u[2] = (d00 * x_c + d01 * y_c + e0 - g.x0_m) / px - (self.f0 + ca)
        v[2] = (d10 * x_c + d11 * y_c + e1 - g.y0_m) / py - (self.g0 + ra)
        samples = cv2.warpAffine(ring, np.array([u, v]), (j1 - j0, i1 - i0),
                                 flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_CONSTANT,
                                 borderValue=0.0)
        # Crop to the samples that indent (one compare and OpenCV's bounding box of the non-zero mask).
        c0, r0, cw, rh = positive_box(samples)
        if cw == 0:
            return True, None
        samples = np.ascontiguousarray(samples[r0:r0 + rh, c0:c0 + cw])
        if d22 != 1.0:
            samples *= np.float32(1.0 / d22)
        return True, (i0 + r0, j0 + c0, samples)

    def _window(self, d: np.ndarray, e: np.ndarray) -> tuple | None:
        """``depth``'s bookkeeping in Python (``field_kernels.field_window`` compiles the same steps): None when
        nothing can indent the gel, ("sampled", (i0, i1, j0, j1), ()) for a field read at the samples, else
        ("filtered", (i0, i1, j0, j1, ra, rb, ca, cb), (u0, u1, v0, v1, x_c, y_c, a_x, a_y, plane_top))."""
        g = self.grid
        # Plain floats for the bookkeeping (NumPy's per-call cost on 2-vectors would dominate it).
        (d00, d01, d02), (d10, d11, d12), (d20, d21, d22) = d.tolist()
        e0, e1, e2 = e.tolist()
        # Where the stored window lands now (forward map of its corners; the in-plane inverse is D^T), in whole
        # sample cells on the grid.
        now_x = [(bx - e0) * d00 + (by - e1) * d10 for bx, by in self._box_list]
        now_y = [(bx - e0) * d01 + (by - e1) * d11 for bx, by in self._box_list]
        s = g.sub
        f_lo, f_hi = g.cols_covering(min(now_x), max(now_x))
        g_lo, g_hi = g.rows_covering(min(now_y), max(now_y))
        j0, j1 = max(0, f_lo // s), min(g.n_cols, -(-f_hi // s))
        i0, i1 = max(0, g_lo // s), min(g.n_rows, -(-g_hi // s))
        if j1 <= j0 or i1 <= i0:
            return None
        px, py = g.pitch_x_m, g.pitch_y_m
        # The indentation is formed on the stored points (where the heights are exact) and only then moved:
        # interpolating heights across a ridge wall would shift the wall's zero crossing towards the lower side.
        # The plane (approach and tilt) is evaluated at each stored point's new position; only the rows and
        # columns that can reach below it are computed.
        a_x = d20 * d00 + d21 * d01  # plane slope along old x: [D_zx, D_zy] D_xy^T
        a_y = d20 * d10 + d21 * d11
        (lo_x, lo_y), (hi_x, hi_y) = self._lo_list, self._hi_list
        plane_top = abs(a_x) * max(abs(lo_x - e0), abs(hi_x - e0)) + abs(a_y) * max(
            abs(lo_y - e1), abs(hi_y - e1)) + e2
        if self.interpolate_heights:
            return "sampled", (i0, i1, j0, j1), ()
        rows = _reaching(self._row_min, self._rows_all_below, plane_top, s)
        cols = _reaching(self._col_min, self._cols_all_below, plane_top, s)
        if rows is None or cols is None:
            return None
        (ra, rb), (ca, cb) = rows, cols
        # Destination sample (jj, ii) -> its metres -> old metres -> stored fine index (u, v):
        # x = sx jj + x_c, y = sy ii + y_c; old = D_xy (x, y) + e; (u, v) = (old - grid origin) / pitch - field start.
        centre = (s - 1) / 2.0
        sx, sy = s * px, s * py
        x_c, y_c = g.x0_m + (j0 * s + centre) * px, g.y0_m + (i0 * s + centre) * py
        u = [d00 * sx / px, d01 * sy / px, (d00 * x_c + d01 * y_c + e0 - g.x0_m) / px - self.f0]
        v = [d10 * sx / py, d11 * sy / py, (d10 * x_c + d11 * y_c + e1 - g.y0_m) / py - self.g0]
        # Only the stored points the bilinear read reaches through the cell filter are formed and filtered: the
        # samples' two taps each way (one more for the read's fixed-point rounding), plus the filter's reach.
        reach = s // 2 + 2
        last_j, last_i = j1 - j0 - 1, i1 - i0 - 1
        us = [u[2], u[2] + u[0] * last_j, u[2] + u[1] * last_i, u[2] + u[0] * last_j + u[1] * last_i]
        vs = [v[2], v[2] + v[0] * last_j, v[2] + v[1] * last_i, v[2] + v[0] * last_j + v[1] * last_i]
        ca, cb = max(ca, math.floor(min(us)) - reach), min(cb, math.floor(max(us)) + 1 + reach)
        ra, rb = max(ra, math.floor(min(vs)) - reach), min(rb, math.floor(max(vs)) + 1 + reach)
        if cb <= ca or rb <= ra:
            return None
        return "filtered", (i0, i1, j0, j1, ra, rb, ca, cb), (u[0], u[1], v[0], v[1], x_c, y_c, a_x, a_y, plane_top)

    def _work(self) -> np.ndarray:
        """The reused float32 buffer of the stored heights' shape plus the zero ring on each side (see ``depth``)."""
        if self._work_buffer is None:
            h, w = self.heights.shape
            pad = self._ring_px
            self._work_buffer = np.empty((h + 2 * pad, w + 2 * pad), np.float32)
        return self._work_buffer

    def _sampled_heights(self, d: np.ndarray, e: np.ndarray, i0: int, i1: int, j0: int, j1: int):
        """Heights read at the samples' old positions (bilinear), then the plane and the clip: sub must be 1."""
        g = self.grid
        px, py = g.pitch_x_m, g.pitch_y_m
        x_of_c = np.array([px, 0.0, g.x0_m + j0 * px])
        y_of_r = np.array([0.0, py, g.y0_m + i0 * py])
        old_x = d[0, 0] * x_of_c + d[0, 1] * y_of_r + np.array([0.0, 0.0, e[0]])
        old_y = d[1, 0] * x_of_c + d[1, 1] * y_of_r + np.array([0.0, 0.0, e[1]])
        u = (old_x - np.array([0.0, 0.0, g.x0_m])) / px - np.array([0.0, 0.0, self.f0])
        v = (old_y - np.array([0.0, 0.0, g.y0_m])) / py - np.array([0.0, 0.0, self.g0])
        heights = cv2.warpAffine(self.heights, np.stack([u, v]), (j1 - j0, i1 - i0),
                                 flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_CONSTANT,
                                 borderValue=FIELD_MARGIN_M)
        xs = (g.x0_m + np.arange(j0, j1) * px) * d[2, 0]
        ys = (g.y0_m + np.arange(i0, i1) * py) * d[2, 1]
        plane = xs.astype(np.float32)[None, :] + ys.astype(np.float32)[:, None] + np.float32(e[2])
        samples = np.clip((plane - heights) * np.float32(1.0 / d[2, 2]), 0.0, self.thickness_m)
        rows, cols = np.flatnonzero(samples.any(axis=1)), np.flatnonzero(samples.any(axis=0))
        if rows.size == 0:
            return None
        r0, r1, c0, c1 = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1
        return i0 + int(r0), j0 + int(c0), np.ascontiguousarray(samples[r0:r1, c0:c1])


def _reaching(mins: np.ndarray, all_below: float, plane_top: float, margin: int) -> tuple[int, int] | None:
    """Index range [a, b) of the rows (or columns) whose lowest stored height is below ``plane_top``, widened by
    ``margin`` (a cell's reach); None if none is. ``all_below`` = max(mins): above it every one is (a pressed
    object), without a pass over ``mins``."""
    if plane_top > all_below:
        return 0, len(mins)
    # NumPy compares a float32 array with a Python float in float32, with a NumPy float64 in float64
    first, end = below_span(mins, np.float32(plane_top) if type(plane_top) is float else np.float64(plane_top))
    if end == 0:
        return None
    return max(0, first - margin), min(len(mins), end + margin)
