"""A fruit's tetrahedral mesh at its size: the file, or a rescaled or ringed copy, cached on disk and in memory."""

from __future__ import annotations

import functools
import hashlib
import tempfile
from pathlib import Path

import numpy as np

from vt_gym.sim.tetmesh import GRIP_RING_DROP_M, TetMesh, grip_mesh, read_vtk, scaled, write_vtk

_SCALED_MESH_DIR: Path | None = None


@functools.lru_cache(maxsize=64)
def mesh_for(mesh_path: Path, semi_axes_m: tuple[float, float, float],
             ring_axis: int | None = None, ring_drop_m: float = GRIP_RING_DROP_M) -> tuple[Path, TetMesh]:
    """The VTK file to load for the requested size: the file itself, or a copy rescaled per axis (cached on disk);
    with ``ring_axis`` (0, 1, 2), that mesh refined around its two pole nodes on that axis, the rings ``ring_drop_m``
    below them (``grip_mesh``).

    Cached per shape (every reset spawns a fruit, and a bunch several of the same few sizes): the mesh's arrays are
    shared, so they are read-only. Raises ValueError if the mesh cannot be refined (no node on a pole).
    """
    global _SCALED_MESH_DIR
    mesh = read_vtk(mesh_path)
    extent = (mesh.nodes_m.max(axis=0) - mesh.nodes_m.min(axis=0)) / 2.0
    factors = np.asarray(semi_axes_m, dtype=float) / extent
    if np.allclose(factors, 1.0, rtol=1e-6, atol=0.0) and ring_axis is None:
        return mesh_path, _read_only(mesh)
    mesh = scaled(mesh, tuple(factors))
    title = f"{mesh_path.name} rescaled to semi-axes {tuple(semi_axes_m)} m"
    if ring_axis is not None:
        mesh = grip_mesh(mesh, semi_axes_m, ring_axis, ring_drop_m)
        title += f", grip poles on axis {'xyz'[ring_axis]} ringed {ring_drop_m} m below them"
    mesh = _read_only(mesh)
    key = np.asarray(semi_axes_m, dtype=float).tobytes() + str(ring_axis).encode()
    if ring_axis is not None and ring_drop_m != GRIP_RING_DROP_M:  # the default's files keep their names
        key += np.float64(ring_drop_m).tobytes()
    digest = hashlib.sha1(mesh_path.read_bytes() + key).hexdigest()[:16]
    if _SCALED_MESH_DIR is None:
        _SCALED_MESH_DIR = Path(tempfile.mkdtemp(prefix="vt_gym_meshes_"))
    out = _SCALED_MESH_DIR / f"{mesh_path.stem}_{digest}.vtk"
    if not out.exists():
        write_vtk(mesh, out, title)
    return out, mesh


def _read_only(mesh: TetMesh) -> TetMesh:
    mesh.nodes_m.flags.writeable = False
    mesh.tets.flags.writeable = False
    return mesh
