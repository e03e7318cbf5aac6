"""The elastic-layer gel in the physics: each pad's contact spring retuned so that Bullet's contact force is the law's.

Bullet pushes back at every point of a contact manifold with ``contactStiffness * penetration``, so a pad's force on
a flat face depends on how many points the manifold happens to hold. Once per control step, for each pad, this sets
the pad link's stiffness to k = W / P: W the elastic layer's force (vt_gym.sim.gel_law) of the pad's geometric
overlap with what it touches, P the sum of the penetrations of the pad's contact points. The points' springs then add
up to W whatever the manifold, and the overlap the DIGIT renders is the one that makes the force (docs/gel.md).

The overlap is measured by the DIGIT's geometry layer, which the scene may not import (the layer contracts in
pyproject.toml): the env hands a factory of ``PadOverlap`` objects in (``GelContact``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from vt_gym.sim.client import BulletClient, bound
from vt_gym.sim.gel_law import ElasticLayer

# The choice of RobotParams.gel_model that selects this model ("per_point_spring" is Bullet's spring as it is).
ELASTIC_LAYER = "elastic_layer"
# Bullet's contact slop: the first contactSlop of each penetration carries no force (PyBullet's default is 1e-5 m,
# measured: the same forces with contactSlop=1e-5 set explicitly). The elastic-layer world sets it to 0, so that the
# first micrometres of an overlap (0.85 N over a 16 x 24 mm face at 10 um) are not an imprint without force.
CONTACT_SLOP_M = 0.0
# The per-point stiffness is kept within this range (N/m). Below 100 N/m a contact of a few micrometres would hold
# nothing; 1e6 is ten times the law's whole-pad stiffness E* A / t (9.6e4 N/m for the 24 x 18 mm pad) carried by a
# single point. A choice; outside it the force no longer follows the law (never reached in docs/gel.md's runs).
STIFFNESS_RANGE_N_M = (1.0e2, 1.0e6)
# Damping ratio of the pad's contact on the finger's moving mass, per point c = 2 zeta sqrt(k m / n) (n pressing
# points, so that the manifold's n dampers together damp the finger critically). A choice, as the default spring's
# "about critical" 45 N s/m.
DAMPING_RATIO = 1.0


class OverlapPatch(Protocol):
    depth: np.ndarray  # indentation (m) on cells of pitch_x_m x pitch_y_m


class PadOverlap(Protocol):
    """What touches one gel pad and how deep, on a grid (vt_gym.tactile.geometry.GelGeometry is one)."""

    pitch_x_m: float
    pitch_y_m: float

    def compute(self) -> OverlapPatch | None: ...

    def forget_poses(self) -> None: ...

    def clear_cache(self) -> None: ...


# (client, robot body id, gel link) -> the overlap of that gel
OverlapFactory = Callable[[BulletClient, int, int], PadOverlap]


@dataclass(frozen=True)
class GelContact:
    """What the scene needs for ``gel_model="elastic_layer"``: the layer's law and the pads' overlap geometry."""

    layer: ElasticLayer
    make_overlap: OverlapFactory


class PadSprings:
    """The two pads' contact springs set from the law once per control step (``update``)."""

    def __init__(self, client: BulletClient, body: int, pad_links: Sequence[int], overlaps: Sequence[PadOverlap],
                 layer: ElasticLayer, initial_stiffness_n_m: float, finger_mass_kg: float) -> None:
        self.client, self.body, self.layer = client, int(body), layer
        self.pad_links = [int(link) for link in pad_links]
        self.overlaps = list(overlaps)
        self.initial_stiffness_n_m = float(initial_stiffness_n_m)
        self.finger_mass_kg = float(finger_mass_kg)
        self._contact_points = bound(client, "getContactPoints")
        self._collide = bound(client, "performCollisionDetection")
        self._change_dynamics = bound(client, "changeDynamics")
        n = len(self.pad_links)
        self.law_force_n = [0.0] * n  # W of the last update, per pad
        self.stiffness_n_m = [self.initial_stiffness_n_m] * n
        self.restart(same_bodies=False)

    def restart(self, same_bodies: bool) -> None:
        """A new episode: the pads' springs as loaded, nothing cached of where bodies were (``same_bodies``: the same
        bodies as before, so what was read of their shapes is kept)."""
        for overlap in self.overlaps:
            overlap.forget_poses() if same_bodies else overlap.clear_cache()
        for i in range(len(self.pad_links)):
            self._set(i, self.initial_stiffness_n_m, 1)
        self.law_force_n = [0.0] * len(self.pad_links)

    def update(self) -> None:
        """Each pad's stiffness k = W / P at the current poses (a collision pass first, so that the contact points are
        those of the poses the overlap is measured at). A pad without a pressing point or without an overlap goes
        back to the loaded stiffness: the next contact starts from it."""
        self._collide()
        layer, body, slop = self.layer, self.body, CONTACT_SLOP_M
        low, high = STIFFNESS_RANGE_N_M
        for i, (pad, overlap) in enumerate(zip(self.pad_links, self.overlaps)):
            patch = overlap.compute()
            w = 0.0 if patch is None else layer.force_n(patch.depth, overlap.pitch_x_m * overlap.pitch_y_m)
            self.law_force_n[i] = w
            penetration, points = 0.0, 0
            for cp in self._contact_points(bodyA=body, linkIndexA=pad):
                depth = -cp[8] - slop
                if depth > 0.0:
                    penetration += depth
                    points += 1
            if w > 0.0 and points:
                self._set(i, min(max(w / penetration, low), high), points)
            elif self.stiffness_n_m[i] != self.initial_stiffness_n_m:
                self._set(i, self.initial_stiffness_n_m, 1)

    def _set(self, i: int, stiffness: float, points: int) -> None:
        damping = 2.0 * DAMPING_RATIO * math.sqrt(stiffness * self.finger_mass_kg / points)
        self._change_dynamics(self.body, self.pad_links[i], contactStiffness=stiffness, contactDamping=damping)
        self.stiffness_n_m[i] = stiffness
