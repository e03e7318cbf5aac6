"""Convex hulls: a convex mesh's hull from its vertices, and the rasterised heights of its faces that face the gel.

PyBullet collides with a convex mesh's hull; rasterising the hull's lower faces in NumPy is exact for it, where
Bullet's rays on a hull are both slow and wrong near their start (see primitives.py).
"""

from __future__ import annotations

import numpy as np

from vt_gym.tactile.depth.hull_raster import raster_lower_faces
from vt_gym.tactile.depth.primitives import Shape

# Hulls by their points' bytes: a shape's hull is the same in every sensor, episode and body id (the env builds two
# sensors per reset, each reading the object's mesh anew). Small: a scene holds a handful of convex meshes.
_HULLS: dict[bytes, tuple[np.ndarray, np.ndarray] | None] = {}
_HULLS_SIZE = 64


def convex_hull(points: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """The convex hull of ``points`` (N, 3), computed once per distinct point set (read-only arrays)."""
    pts = np.ascontiguousarray(points, dtype=np.float64)
    key = pts.shape[0].to_bytes(8, "little") + pts.tobytes()
    if key in _HULLS:
        return _HULLS[key]
    hull = _incremental_hull(pts)
    if hull is not None:
        for a in hull:
            a.setflags(write=False)
    if len(_HULLS) >= _HULLS_SIZE:
        _HULLS.pop(next(iter(_HULLS)))
    _HULLS[key] = hull
    return hull


def _incremental_hull(points: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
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


def lower_faces(s: Shape, centre: np.ndarray, srot: np.ndarray) -> tuple[np.ndarray, ...] | None:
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


def hull_entry_height(faces: tuple[np.ndarray, ...], gx: np.ndarray, gy: np.ndarray, pitch: float) -> np.ndarray:
    """Gel height where vertical rays at (gx, gy) enter the hull through one of its ``lower_faces``.

    On a grid (``gx`` one row, ``gy`` one column: a height field) the compiled z-buffer scans each face's bounding
    box. Elsewhere (sub-samples) points are binned on a ``pitch`` grid and each face is tested only against the
    points in the bins its bounding box overlaps (a face covers a few samples).
    """
    tri, normal, offset = faces[0], faces[1], faces[2]
    if gx.ndim == 2 and gy.ndim == 2 and gx.shape[0] == 1 and gy.shape[1] == 1:
        xs = np.ascontiguousarray(gx[0], dtype=np.float64)
        ys = np.ascontiguousarray(gy[:, 0], dtype=np.float64)
        grid = np.full((ys.size, xs.size), np.inf)
        raster_lower_faces(np.ascontiguousarray(tri, dtype=np.float64), np.ascontiguousarray(normal, dtype=np.float64),
                           np.ascontiguousarray(offset, dtype=np.float64), xs, ys, grid)
        return grid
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
