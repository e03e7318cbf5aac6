"""Tetrahedral meshes of ellipsoids for PyBullet's NeoHookean FEM soft bodies, and their legacy-VTK files.

pybullet_data ships no tetrahedral mesh of a fruit and scipy (Delaunay) is not a dependency, so the mesh is built
here from a structured grid: the cube [-1, 1]^3 is divided into ``divisions``^3 small cubes, each split into six
tetrahedra (Kuhn/Freudenthal split along the cube diagonal that points away from the centre, mirrored per octant so
the mesh is symmetric and conforming), and the cube is mapped onto the unit ball with the smooth "elliptical grid"
cube-to-sphere map, then scaled to the ellipsoid's semi-axes.

Resolution (measured with pybullet 3.2.7 on this 2-core machine, see docs/notes/fruit-model.md): the shipped meshes use
``divisions=2``: 27 nodes, 48 tetrahedra, a node on each pole and on each face centre (the +-x, +-y, +-z axes), surface
node spacing = a quarter great circle / 2 (7.9 mm on a 2 cm grape, 24 mm on a 6 cm tomato). Finer meshes (64 nodes
at divisions 3, 125 at 4) were 6-20x slower in finger contact and, worse, blew up (inverted tetrahedra) in most trials
when the fruit was released from its stem while gripped; divisions 2 survived those trials. (Re-measured for the
tomato in its detach task: at divisions 4 the episode ran at 0.8x real time instead of 2.6x and the contact did not
change: a flat pad touches a convex fruit at one node either way.) A flat finger pressing
along a mesh axis always meets the face-centre node, so it cannot pass through; pressing between nodes of the coarse
tomato mesh (a closing axis 15-30 deg off the x/y axes) is not covered and is documented in the fruit module.

Bullet builds its rest shape matrix from ``[x1 - x0, x2 - x0, x3 - x0]``; a tetrahedron whose determinant is negative
starts inverted and the NeoHookean energy blows the body up, so every tetrahedron is written positively oriented and
checked (``check_mesh``). Bullet's VTK reader (btSoftBodyHelpers::CreateFromVtkFile) is line based: one point per line
after ``POINTS``, one ``4 a b c d`` cell per line after ``CELLS``, and it stops reading at ``CELL_TYPES``.

A flat pad pressing a coarse mesh's pole node touches the faces around that one node. ``grip_mesh`` refines a mesh
around the two nodes on a closing axis (``refine_pole``): every edge from the pole is split where the surface has
fallen ``GRIP_RING_DROP_M`` below the pole's tangent plane, so a pad meets the pole and a ring of nodes around it.
The fruits use it only on request (``grip_pole_rings``; measured in docs/notes/fruit-model.md, "a ring around the grip
poles").

``python -m vt_gym.sim.tetmesh`` regenerates the shipped meshes in urdf/fruits/ deterministically (byte-identical).
"""

from __future__ import annotations

import argparse
import itertools
from dataclasses import dataclass
from pathlib import Path

import numpy as np

# Shipped fruit meshes: file name -> semi-axes (x, y, z) in metres. They are the varieties' default sizes in
# vt_gym.sim.fruits.VARIETIES (sources there); a fruit of another size rescales its mesh at load time.
SHIPPED_MESHES: dict[str, tuple[float, float, float]] = {
    "tomato.vtk": (0.030, 0.030, 0.026),
    "grape_white.vtk": (0.0105, 0.0105, 0.0120),
    "grape_black.vtk": (0.0100, 0.0100, 0.0110),
}
DEFAULT_DIVISIONS = 2
# Where the ring around a grip pole lies: the surface this far below the pole's tangent plane, half the fruits' 1 mm
# collision margin, so a flat pad touches the ring through its margin skin under a light grip. Fitted to the held
# fruits' drift (docs/notes/fruit-model.md, "a ring around the grip poles"): a ring nearer the pole (about 0.15 mm,
# the tomato's pole edges split at 1/8) let the held tomato creep at 0.03 mm/s, one at 0.25 mm let as many
# grip-and-release trials go unstable (8 of 144 either way), and splitting the pole edges at a fixed fraction missed
# the tomato's pads (1/2) or blew up the black grape (1/4).
GRIP_RING_DROP_M = 0.0005
# A tetrahedron whose mean-ratio shape quality (1 for the regular tetrahedron, 0 for a flat one; A. Liu and B. Joe,
# BIT 34, 1994) is below this counts as degenerate (a sliver makes a stiff, unstable element). The elliptical-grid
# ball's worst element at divisions 2..8 is above 0.4, a ringed grip pole's above 0.15.
MIN_SHAPE_QUALITY = 0.1


@dataclass(frozen=True)
class TetMesh:
    """Nodes (N, 3) in metres and tetrahedra (M, 4) as node indices, every tetrahedron positively oriented."""

    nodes_m: np.ndarray
    tets: np.ndarray

    @property
    def n_nodes(self) -> int:
        return int(self.nodes_m.shape[0])

    @property
    def n_tets(self) -> int:
        return int(self.tets.shape[0])


def signed_volumes_m3(nodes_m: np.ndarray, tets: np.ndarray) -> np.ndarray:
    """Signed volume of each tetrahedron, det([x1-x0, x2-x0, x3-x0]) / 6 (Bullet's orientation convention)."""
    x0 = nodes_m[tets[:, 0]]
    e1 = nodes_m[tets[:, 1]] - x0
    e2 = nodes_m[tets[:, 2]] - x0
    e3 = nodes_m[tets[:, 3]] - x0
    return np.einsum("ij,ij->i", np.cross(e1, e2), e3) / 6.0


def orient_positive(nodes_m: np.ndarray, tets: np.ndarray) -> np.ndarray:
    """Return ``tets`` with the last two indices swapped wherever the signed volume is negative."""
    fixed = tets.copy()
    negative = signed_volumes_m3(nodes_m, fixed) < 0.0
    fixed[negative, 2], fixed[negative, 3] = tets[negative, 3], tets[negative, 2]
    return fixed


def shape_quality(mesh: TetMesh) -> np.ndarray:
    """Mean-ratio quality of each tetrahedron, 12 (3 |V|)^(2/3) / (sum of its squared edge lengths)."""
    x = mesh.nodes_m[mesh.tets]
    squared_edges = sum(np.sum((x[:, a] - x[:, b]) ** 2, axis=1)
                        for a, b in itertools.combinations(range(4), 2))
    volume = np.abs(signed_volumes_m3(mesh.nodes_m, mesh.tets))
    return 12.0 * (3.0 * volume) ** (2.0 / 3.0) / squared_edges


def check_mesh(mesh: TetMesh) -> None:
    """Raise ValueError unless every tetrahedron is positively oriented and none is degenerate."""
    if mesh.tets.ndim != 2 or mesh.tets.shape[1] != 4:
        raise ValueError(f"tets must have shape (M, 4), got {mesh.tets.shape}")
    if mesh.tets.min() < 0 or mesh.tets.max() >= mesh.n_nodes:
        raise ValueError("tets reference nodes outside 0..n_nodes-1")
    if not np.all(np.isfinite(mesh.nodes_m)):
        raise ValueError("mesh has non-finite node coordinates")
    vol = signed_volumes_m3(mesh.nodes_m, mesh.tets)
    if np.any(vol <= 0.0):
        raise ValueError(f"{int(np.sum(vol <= 0.0))} tetrahedra are not positively oriented")
    quality = float(shape_quality(mesh).min())
    if quality < MIN_SHAPE_QUALITY:
        raise ValueError(f"degenerate tetrahedron: shape quality {quality:.3g} < {MIN_SHAPE_QUALITY}")
    used = np.zeros(mesh.n_nodes, dtype=bool)
    used[mesh.tets.ravel()] = True
    if not used.all():
        raise ValueError(f"{int((~used).sum())} nodes belong to no tetrahedron")


def _cube_to_ball(p: np.ndarray) -> np.ndarray:
    """The smooth 'elliptical grid' map of the cube [-1, 1]^3 onto the unit ball (faces -> sphere)."""
    x2, y2, z2 = p[:, 0] ** 2, p[:, 1] ** 2, p[:, 2] ** 2
    out = np.empty_like(p)
    out[:, 0] = p[:, 0] * np.sqrt(1.0 - y2 / 2.0 - z2 / 2.0 + y2 * z2 / 3.0)
    out[:, 1] = p[:, 1] * np.sqrt(1.0 - z2 / 2.0 - x2 / 2.0 + z2 * x2 / 3.0)
    out[:, 2] = p[:, 2] * np.sqrt(1.0 - x2 / 2.0 - y2 / 2.0 + x2 * y2 / 3.0)
    return out


def ellipsoid_mesh(semi_axes_m: tuple[float, float, float], divisions: int = DEFAULT_DIVISIONS) -> TetMesh:
    """Tetrahedral mesh of the ellipsoid with the given semi-axes (x, y, z) in metres, centred at the origin.

    ``divisions`` (>= 2; an even number puts a node on each pole and on each face centre, i.e. on the +-x, +-y and
    +-z axes) cubes per edge of the cube mapped onto the ball: (divisions + 1)^3 nodes, 6 * divisions^3
    tetrahedra. Deterministic: the same arguments always give the same arrays.
    """
    if isinstance(divisions, bool) or not isinstance(divisions, int) or divisions < 2:
        raise ValueError(f"divisions must be an integer >= 2, got {divisions!r}")
    axes = np.asarray(semi_axes_m, dtype=float)
    if axes.shape != (3,) or np.any(~np.isfinite(axes)) or np.any(axes <= 0.0):
        raise ValueError(f"semi_axes_m must be three positive lengths, got {semi_axes_m}")
    n = divisions
    ticks = np.linspace(-1.0, 1.0, n + 1)
    grid = np.array(list(itertools.product(range(n + 1), repeat=3)), dtype=int)  # (i, j, k), k fastest

    def index(ijk: np.ndarray) -> int:
        return int((ijk[0] * (n + 1) + ijk[1]) * (n + 1) + ijk[2])

    centre = (n - 1) / 2.0
    tets: list[list[int]] = []
    for cell in itertools.product(range(n), repeat=3):
        c = np.array(cell)
        # Kuhn split along the cube diagonal that runs from the corner nearest the centre outwards. The sign depends
        # on each axis alone, so two face-adjacent cubes split their shared face the same way (conforming mesh).
        sign = np.where(c >= centre, 1, -1)
        start = np.where(sign > 0, c, c + 1)
        for perm in itertools.permutations(range(3)):
            corner = start.copy()
            verts = [index(corner)]
            for axis in perm:
                corner = corner.copy()
                corner[axis] += sign[axis]
                verts.append(index(corner))
            tets.append(verts)
    nodes = _cube_to_ball(ticks[grid]) * axes
    tet_array = orient_positive(nodes, np.asarray(tets, dtype=np.int64))
    mesh = TetMesh(nodes_m=nodes, tets=tet_array)
    check_mesh(mesh)
    return mesh


def refine_pole(mesh: TetMesh, semi_axes_m: tuple[float, float, float], axis: int, sign: int,
                drop_m: float = GRIP_RING_DROP_M) -> TetMesh:
    """The mesh with a ring of nodes around its pole node on ``sign`` x ``axis`` (0, 1, 2 for x, y, z).

    Every edge from the pole is split once: an edge to a surface node where the ellipsoid (the edge's point pushed
    radially onto it) lies ``drop_m`` below the pole's tangent plane, an edge into the interior at the mean fraction
    of those. Each tetrahedron at the pole becomes a small one at the pole and a prism, cut into three tetrahedra
    with the diagonals from each quadrilateral's lowest node index (so two prisms sharing a face cut it alike).
    """
    if sign not in (-1, 1) or axis not in (0, 1, 2):
        raise ValueError(f"pole must be on axis 0, 1 or 2 with sign +-1, got axis {axis!r}, sign {sign!r}")
    axes = np.asarray(semi_axes_m, dtype=float)
    tip = np.zeros(3)
    tip[axis] = sign * axes[axis]
    pole = int(np.argmin(np.linalg.norm(mesh.nodes_m - tip, axis=1)))
    if np.linalg.norm(mesh.nodes_m[pole] - tip) > 1e-9:
        raise ValueError(f"the mesh has no node on its pole {tip.tolist()}")
    neighbours = np.unique(mesh.tets[np.any(mesh.tets == pole, axis=1)])
    neighbours = neighbours[neighbours != pole]
    on_surface = np.isin(neighbours, surface_nodes(mesh))

    def on_ellipsoid(point: np.ndarray) -> np.ndarray:
        return point / np.sqrt(np.sum((point / axes) ** 2))

    def drop(node: int, t: float) -> float:
        point = on_ellipsoid(mesh.nodes_m[pole] + t * (mesh.nodes_m[node] - mesh.nodes_m[pole]))
        return axes[axis] - sign * point[axis]

    fractions: dict[int, float] = {}
    for node in neighbours[on_surface]:
        if drop(int(node), 1.0) <= drop_m:
            raise ValueError(f"drop_m {drop_m} m is deeper than the pole's neighbour node {int(node)}")
        low, high = 0.0, 1.0
        for _ in range(60):  # bisection: the drop grows along the edge
            middle = (low + high) / 2.0
            low, high = (middle, high) if drop(int(node), middle) < drop_m else (low, middle)
        fractions[int(node)] = (low + high) / 2.0
    inner_fraction = float(np.mean(list(fractions.values())))
    nodes = list(mesh.nodes_m)
    ring: dict[int, int] = {}
    for node in neighbours:
        t = fractions.get(int(node), inner_fraction)
        point = mesh.nodes_m[pole] + t * (mesh.nodes_m[node] - mesh.nodes_m[pole])
        nodes.append(on_ellipsoid(point) if int(node) in fractions else point)
        ring[int(node)] = len(nodes) - 1
    tets: list[list[int]] = []
    for tet in mesh.tets.tolist():
        if pole not in tet:
            tets.append(tet)
            continue
        far = [v for v in tet if v != pole]
        near = [ring[v] for v in far]
        tets.append([pole, *near])
        tets.extend(_split_prism(near, far))
    node_array = np.asarray(nodes, dtype=float)
    out = TetMesh(nodes_m=node_array, tets=orient_positive(node_array, np.asarray(tets, dtype=np.int64)))
    check_mesh(out)
    return out


def _split_prism(bottom: list[int], top: list[int]) -> list[list[int]]:
    """Three tetrahedra filling the prism bottom[i] -> top[i], cut by the lowest-index diagonal of each side."""
    if min(top) < min(bottom):
        bottom, top = top, bottom
    first = bottom.index(min(bottom))
    order = [first, (first + 1) % 3, (first + 2) % 3]
    b = [bottom[i] for i in order]
    t = [top[i] for i in order]
    if min(b[1], t[2]) < min(b[2], t[1]):  # the side b1 b2 t2 t1 cut along b1-t2
        return [[b[0], b[1], b[2], t[2]], [b[0], b[1], t[2], t[1]], [b[0], t[1], t[2], t[0]]]
    return [[b[0], b[1], b[2], t[1]], [b[0], t[1], b[2], t[2]], [b[0], t[1], t[2], t[0]]]


def grip_mesh(coarse: TetMesh, semi_axes_m: tuple[float, float, float], axis: int,
              drop_m: float = GRIP_RING_DROP_M) -> TetMesh:
    """``coarse`` refined around both of its pole nodes on ``axis`` (the closing axis of a detach task), the rings
    ``drop_m`` below the poles' tangent planes."""
    return refine_pole(refine_pole(coarse, semi_axes_m, axis, 1, drop_m), semi_axes_m, axis, -1, drop_m)


def scaled(mesh: TetMesh, factors: tuple[float, float, float]) -> TetMesh:
    """The mesh stretched by positive per-axis factors (orientation is preserved, so it stays valid)."""
    f = np.asarray(factors, dtype=float)
    if f.shape != (3,) or np.any(~np.isfinite(f)) or np.any(f <= 0.0):
        raise ValueError(f"scale factors must be three positive numbers, got {factors}")
    out = TetMesh(nodes_m=mesh.nodes_m * f, tets=mesh.tets.copy())
    check_mesh(out)
    return out


def surface_nodes(mesh: TetMesh) -> np.ndarray:
    """Indices of the nodes on the boundary (faces used by exactly one tetrahedron), sorted."""
    faces = np.concatenate([mesh.tets[:, [0, 1, 2]], mesh.tets[:, [0, 1, 3]], mesh.tets[:, [0, 2, 3]],
                            mesh.tets[:, [1, 2, 3]]])
    faces = np.sort(faces, axis=1)
    uniq, counts = np.unique(faces, axis=0, return_counts=True)
    return np.unique(uniq[counts == 1].ravel())


def write_vtk(mesh: TetMesh, path: str | Path, title: str = "vt-gym tetrahedral mesh") -> Path:
    """Write ``mesh`` as a legacy-ASCII VTK unstructured grid (cell type 10 = tetra) that loadSoftBody reads."""
    check_mesh(mesh)
    path = Path(path)
    lines = ["# vtk DataFile Version 2.0", title.replace("\n", " ")[:255], "ASCII", "DATASET UNSTRUCTURED_GRID",
             f"POINTS {mesh.n_nodes} double"]
    lines += [f"{x:.9g} {y:.9g} {z:.9g}" for x, y, z in mesh.nodes_m]
    lines += ["", f"CELLS {mesh.n_tets} {5 * mesh.n_tets}"]
    lines += [f"4 {a} {b} {c} {d}" for a, b, c, d in mesh.tets]
    lines += ["", f"CELL_TYPES {mesh.n_tets}"]
    lines += ["10"] * mesh.n_tets
    path.write_text("\n".join(lines) + "\n", encoding="ascii")
    return path


def read_vtk(path: str | Path) -> TetMesh:
    """Read a legacy-ASCII VTK tetrahedral mesh as written by ``write_vtk`` (and parsed by Bullet)."""
    text = Path(path).read_text(encoding="ascii").splitlines()
    nodes: list[list[float]] = []
    tets: list[list[int]] = []
    mode = ""
    for raw in text:
        line = raw.strip()
        if not line:
            continue
        if line.startswith("POINTS"):
            mode = "points"
        elif line.startswith("CELLS"):
            mode = "cells"
        elif line.startswith("CELL_TYPES"):
            mode = "types"
        elif mode == "points":
            nodes.append([float(v) for v in line.split()[:3]])
        elif mode == "cells":
            fields = [int(v) for v in line.split()]
            if fields[0] != 4:
                raise ValueError(f"{path}: only 4-node (tetrahedral) cells are supported, got {fields[0]} nodes")
            tets.append(fields[1:5])
        elif mode == "types" and line != "10":
            raise ValueError(f"{path}: cell type {line} is not 10 (VTK_TETRA)")
    return TetMesh(nodes_m=np.asarray(nodes, dtype=float), tets=np.asarray(tets, dtype=np.int64))


def main(argv: list[str] | None = None) -> None:
    """Regenerate the shipped fruit meshes (deterministic: rerunning gives byte-identical files)."""
    from vt_gym.assets import data_root  # local import: the mesh functions above need no package data

    default_out = data_root("urdf") / "fruits"
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=default_out, help="output folder (default: urdf/fruits)")
    parser.add_argument("--divisions", type=int, default=DEFAULT_DIVISIONS)
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    for name, axes in SHIPPED_MESHES.items():
        mesh = ellipsoid_mesh(axes, args.divisions)
        title = (f"vt-gym {name}: ellipsoid semi-axes {axes} m, divisions {args.divisions}, "
                 "python -m vt_gym.sim.tetmesh")
        path = write_vtk(mesh, args.out / name, title)
        print(f"{path}: {mesh.n_nodes} nodes, {mesh.n_tets} tetrahedra")


if __name__ == "__main__":
    main()
