"""A rigid body's imprint made to carry the physics' pad force by the elastic-layer law (gel_model="elastic_layer").

The physics gives the pads through Bullet's penalty spring per contact point, and in a grasp the penetration is set
by the constraint solver, not by that spring (docs/gel.md): the geometric overlap of a body with the gel is therefore
not the indentation that makes the force the finger feels. Here the overlap h only says *where* and *in what shape*
the body presses; the depth comes from the force. The overlap is lowered by one offset c >= 0,
d = max(0, h - c), chosen so that the layer's force k A sum(d) (k = E*/t, A the cell area; vt_gym.sim.gel_law)
equals the body's normal force F on this gel's pad at the last physics substep. The rendered imprint then integrates
to the pad force on both fingers, whatever the solver's penetration: no imprint without force, no force without an
imprint (where the body overlaps the gel at all).

If the overlap is too shallow to carry F even at c = 0 (the physics penetrates less than the law would sink, e.g. a
stiff pad or the first micrometres of a touch), the body is measured again with the gel plane moved out along its
normal by a shift s (the body as if sunk s deeper; ``remeasure``), s grown until that overlap carries F, and the
offset is solved on it: d = max(0, h_s - c), the body's surface lowered to where the law puts it (for a sphere the
law's contact radius, which a scaled overlap would not have). Only if no shift up to the gel thickness carries F
(a force the layer cannot take) is the overlap scaled instead, d = h F / force(h), clipped to the gel thickness.
A body with F > 0 whose surface does not reach the gel at all (a convex hull's collision margin makes Bullet's
contact start 0.1 mm before the surface, vt_gym.sim.rigid.base.HULL_MARGIN_M) is measured with shifts the same way,
from MIN_SHIFT_M up to the gel thickness. A body with F = 0 leaves no imprint.

The gel is domed (``DigitConfig.gel_dome_radius_m``): the overlaps are taken with its curved surface, which recedes
r^2 / (2 R) behind the flat plane the sources measure against, so that a flat face pressed on the gel shows a patch
that grows with the force, as on a real DIGIT.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from vt_gym.sim.client import BoundClient
from vt_gym.sim.gel_law import ElasticLayer
from vt_gym.tactile.depth.law_kernels import NO_OVERLAP, SOLVED, force_offset
from vt_gym.tactile.depth.source import Part, max_combined


@dataclass(frozen=True)
class LawSolution:
    """How one body's overlap was turned into its imprint: ``offset_m`` c (lowered) or ``scale`` (scaled up)."""

    indentation_m: np.ndarray  # d on the same cells as the overlap
    offset_m: float  # c of d = max(0, h - c); 0 when scaled
    scale: float  # factor of d = h * scale; 1 when offset
    shift_m: float = 0.0  # how far out the gel plane was moved to measure h (0: the overlap as the physics has it)

    @property
    def scaled(self) -> bool:
        """The overlap could not carry the force: it was scaled up, not lowered."""
        return self.scale > 1.0


def overlap_force_offset(overlap_m: np.ndarray, force_n: float, layer: ElasticLayer, cell_area_m2: float
                         ) -> LawSolution:
    """The indentation of ``overlap_m`` (raw, >= 0) lowered or scaled until the law's force is ``force_n`` (> 0).

    F(c) = k A sum_{h_i > c} (h_i - c) is piecewise linear and decreasing in c: with the overlaps sorted in
    decreasing order h_(1) >= h_(2) >= ..., S_m their partial sums and h_(n+1) = 0, F(h_(m+1)) = k A (S_m - m h_(m+1))
    grows with m, so the first m at which it reaches F holds the solution c = (S_m - F / (k A)) / m. O(n log n).
    A float32 overlap (a frame's) is solved by the compiled kernel in the same steps (depth.law_kernels).
    """
    h = np.asarray(overlap_m, dtype=np.float64)
    target = float(force_n) / (layer.stiffness_per_area_pa_m * cell_area_m2)  # sum of d the force needs (m)
    if isinstance(overlap_m, np.ndarray) and overlap_m.dtype == np.float32:  # a frame's overlap: the compiled solve
        verdict, offset = force_offset(np.sort(overlap_m, axis=None), target)
        if verdict == NO_OVERLAP:
            return LawSolution(np.zeros_like(h), 0.0, 1.0)
        if verdict == SOLVED:
            return LawSolution(np.maximum(h - offset, 0.0), offset, 1.0)
    flat = np.sort(h[h > 0.0], axis=None)[::-1]
    if flat.size == 0 or not target > 0.0:
        return LawSolution(np.zeros_like(h), 0.0, 1.0)
    total = float(flat.sum())
    if total <= target:  # even c = 0 carries less than F: scale the overlap up instead
        scale = target / total
        return LawSolution(np.minimum(h * scale, layer.thickness_m), 0.0, scale)
    partial = np.cumsum(flat)
    below = np.append(flat[1:], 0.0)
    reach = partial - np.arange(1, flat.size + 1) * below  # F(h_(m+1)) / (k A), non-decreasing in m
    m = int(np.searchsorted(reach, target))  # first index with reach >= target
    offset = max(0.0, (float(partial[m]) - target) / (m + 1))
    return LawSolution(np.maximum(h - offset, 0.0), offset, 1.0)


def merge_parts(parts: Sequence[Part]) -> Part:
    """Max-combine one body's parts into the smallest window holding them all (no padding)."""
    if len(parts) == 1:
        return parts[0]
    i0 = min(p[0] for p in parts)
    j0 = min(p[1] for p in parts)
    i1 = max(p[0] + p[2].shape[0] for p in parts)
    j1 = max(p[1] + p[2].shape[1] for p in parts)
    return i0, j0, max_combined(parts, i0, j0, i1, j1)


class PadForces:
    """The normal force (N) each body exerts on one pad link at the last physics substep (Bullet's cp[9])."""

    def __init__(self, pb: BoundClient, body: int, pad_link: int) -> None:
        self._pb, self.body, self.pad_link = pb, int(body), int(pad_link)

    def read(self) -> dict[int, float]:
        """{other body: sum of the normal forces of its contact points with the pad}; bodies without force omitted."""
        forces: dict[int, float] = {}
        for cp in self._pb.getContactPoints(bodyA=self.body, linkIndexA=self.pad_link):
            fn = cp[9]
            if fn > 0.0 and cp[2] != self.body:
                forces[cp[2]] = forces.get(cp[2], 0.0) + fn
        return forces


# (the bodies of a group, shift s) -> their overlap parts with the gel plane moved out by s along its normal
Remeasure = Callable[[tuple[int, ...], float], list[Part]]
# The first shift tried when the overlap is too shallow is the scaled overlap's extra peak depth (the exact shift for
# a flat face, more than needed for a curved one); it grows by this factor, at most SHIFT_TRIES times. A choice.
SHIFT_GROWTH = 2.0
SHIFT_TRIES = 6
MIN_SHIFT_M = 1.0e-6


def dome_recess_m(xs_m: np.ndarray, ys_m: np.ndarray, radius_m: float) -> np.ndarray | None:
    """How far a domed gel's surface lies behind its apex at each sample, r^2 / (2 R) (rows ys, columns xs; the
    paraboloid of a sphere of radius R near its apex); None for a flat gel (R = 0)."""
    if radius_m <= 0.0:
        return None
    return ((xs_m[None, :] ** 2 + ys_m[:, None] ** 2) / (2.0 * radius_m)).astype(np.float32)


def on_dome(parts: Sequence[Part], recess_m: np.ndarray | None) -> list[Part]:
    """Overlaps with the flat gel plane turned into overlaps with the domed surface (the recess taken off); parts
    left without overlap are dropped."""
    if recess_m is None:
        return list(parts)
    out = []
    for i0, j0, g in parts:
        domed = np.maximum(g - recess_m[i0:i0 + g.shape[0], j0:j0 + g.shape[1]], 0.0)
        if domed.any():
            out.append((i0, j0, domed))
    return out


class LawImprints:
    """Each rigid body's parts replaced by the law's imprint under its pad force (see the module doc).

    ``apply``'s groups may hold a group with no parts: a body with force whose surface does not reach the gel.
    ``recess_m``: the domed gel's recess behind the flat plane at every sample (``dome_recess_m``), None if flat.
    """

    def __init__(self, forces: PadForces, layer: ElasticLayer, cell_area_m2: float,
                 recess_m: np.ndarray | None = None) -> None:
        self.forces, self.layer, self.cell_area_m2 = forces, layer, float(cell_area_m2)
        self.recess_m = recess_m
        self.pad_force_n = 0.0  # every body's normal force on the pad at the last ``apply``
        self.unimprinted_force_n = 0.0  # of it, the force of bodies that overlap no gel cell (no imprint to show)
        self.solutions: dict[tuple[int, ...], LawSolution] = {}  # of the last ``apply``, per group of bodies

    def read_forces(self) -> dict[int, float]:
        forces = self.forces.read()
        self.pad_force_n = sum(forces.values())
        self.unimprinted_force_n = self.pad_force_n
        self.solutions = {}
        return forces

    def apply(self, forces: dict[int, float], groups: dict[tuple[int, ...], list[Part]],
              remeasure: Remeasure | None = None) -> tuple[list[Part], list[int]]:
        """The imprints of the rigid bodies' parts grouped by the bodies that made them (a ray source may measure
        several bodies at once: their forces add up), and the bodies that leave one. ``remeasure``: how to measure
        a group again with the gel plane moved out (None: a too shallow overlap is scaled)."""
        parts: list[Part] = []
        bodies: list[int] = []
        self.pad_force_n = self.unimprinted_force_n = sum(forces.values())
        self.solutions = {}
        for group, flat_parts in groups.items():
            force = sum(forces.get(b, 0.0) for b in group)
            if not force > 0.0:
                continue  # no imprint without force
            group_parts = on_dome(flat_parts, self.recess_m)
            if group_parts:
                i0, j0, overlap = merge_parts(group_parts)
                solution = overlap_force_offset(overlap, force, self.layer, self.cell_area_m2)
            else:  # force where the body's surface does not reach the gel: only a shifted measurement can show it
                i0, j0, overlap = 0, 0, np.zeros((0, 0), np.float32)
                solution = LawSolution(overlap, 0.0, math.inf)
            if solution.scaled and remeasure is not None:
                i0, j0, overlap, solution = self._shifted(group, force, overlap, solution, remeasure, (i0, j0))
            if not solution.indentation_m.any():
                continue
            self.solutions[group] = solution
            self.unimprinted_force_n -= force
            parts.append((i0, j0, solution.indentation_m.astype(np.float32)))
            bodies.extend(b for b in group if b not in bodies)
        self.unimprinted_force_n = max(0.0, self.unimprinted_force_n)
        return parts, bodies

    def _shifted(self, group: tuple[int, ...], force: float, overlap: np.ndarray, scaled: LawSolution,
                 remeasure: Remeasure, corner: tuple[int, int]) -> tuple[int, int, np.ndarray, LawSolution]:
        """The group measured with the gel plane moved out until its overlap carries ``force``, then lowered."""
        thickness = self.layer.thickness_m
        tries = SHIFT_TRIES
        if overlap.any():
            shift = max(float(scaled.indentation_m.max()) - float(overlap.max()), MIN_SHIFT_M)
        else:  # no overlap to start from: from MIN_SHIFT_M up to the thickness
            shift, tries = MIN_SHIFT_M, 1 + math.ceil(math.log(thickness / MIN_SHIFT_M, SHIFT_GROWTH))
        for _ in range(tries):
            shift = min(shift, thickness)
            parts = on_dome(remeasure(group, shift), self.recess_m)
            if parts:
                i0, j0, shifted = merge_parts(parts)
                if self.layer.force_n(shifted, self.cell_area_m2) >= force:
                    solution = overlap_force_offset(shifted, force, self.layer, self.cell_area_m2)
                    return i0, j0, shifted, LawSolution(solution.indentation_m, solution.offset_m, 1.0, shift)
            if shift >= thickness:
                break
            shift *= SHIFT_GROWTH
        return corner[0], corner[1], overlap, scaled
