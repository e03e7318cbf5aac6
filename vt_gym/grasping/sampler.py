"""Grasp sampling on a point cloud, constrained to approach directions near a reference (paper Sec. III-C).

The paper used a learned conditional sampler and let a person pick a grasp; here a geometric sampler proposes and
ranks grasps by itself. ``GraspSampler`` is the plug-in interface a learned sampler implements instead.

AntipodalSphereSampler: a berry is close to a sphere, so the region-of-interest points are fitted with one
(least squares); for a closing axis through its centre the two contacts are antipodal with normals along the axis by
construction. Candidates draw the approach direction inside a cone around the reference direction and the closing
axis perpendicular to it, reject any whose DIGIT fingers (at the pre-grasp opening) would contain points of other
objects, and score alignment with the reference plus clearance to the neighbours.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

# DIGIT finger volume in the grasp frame (from urdf/digit_fingers.urdf.xml): the housing runs from 46.6 mm behind
# the gel centre to 15.4 mm beyond it along the approach, is 22 mm wide and 18 mm deep behind a 3 mm gel.
FINGER_BEHIND_M = 0.0466
FINGER_BEYOND_M = 0.0154
FINGER_HALF_WIDTH_M = 0.011
FINGER_DEPTH_M = 0.021
MAX_OPENING_M = 0.08


@dataclass(frozen=True)
class Grasp:
    """A two-finger grasp: gel-centre midpoint, approach (hand +z, towards the object), closing axis (left gel to
    right gel, perpendicular to the approach), object width along the closing axis, pre-grasp opening, score."""

    center_m: np.ndarray
    approach: np.ndarray
    closing_axis: np.ndarray
    width_m: float
    opening_m: float
    score: float
    clearance_m: float

    def angle_to_deg(self, direction: np.ndarray) -> float:
        d = np.asarray(direction, float) / np.linalg.norm(direction)
        return math.degrees(math.acos(float(np.clip(np.dot(self.approach, d), -1.0, 1.0))))


class GraspSampler(Protocol):
    """What the pipeline needs of a sampler (a learned one included)."""

    def sample(
        self,
        target_points: np.ndarray,
        obstacle_points: np.ndarray,
        reference_approach: np.ndarray,
        rng: np.random.Generator,
    ) -> list[Grasp]:
        """Grasps on ``target_points`` (N x 3, world) not colliding with ``obstacle_points``, best first."""


def fit_sphere(points: np.ndarray) -> tuple[np.ndarray, float, float]:
    """Least-squares sphere through ``points``: (centre, radius, RMS radial residual)."""
    if len(points) < 4:
        raise ValueError(f"need at least 4 points to fit a sphere, got {len(points)}")
    a = np.hstack([2.0 * points, np.ones((len(points), 1))])
    b = np.sum(points**2, axis=1)
    sol, *_ = np.linalg.lstsq(a, b, rcond=None)
    centre = sol[:3]
    radius = math.sqrt(max(sol[3] + float(centre @ centre), 0.0))
    residual = float(np.sqrt(np.mean((np.linalg.norm(points - centre, axis=1) - radius) ** 2)))
    return centre, radius, residual


def _perpendicular_basis(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    helper = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(axis, helper)
    u /= np.linalg.norm(u)
    return u, np.cross(axis, u)


def sample_in_cone(axis: np.ndarray, half_angle_rad: float, rng: np.random.Generator) -> np.ndarray:
    """A unit vector uniformly distributed on the spherical cap of ``half_angle_rad`` around ``axis``."""
    axis = axis / np.linalg.norm(axis)
    cos_theta = 1.0 - rng.random() * (1.0 - math.cos(half_angle_rad))
    sin_theta = math.sqrt(max(0.0, 1.0 - cos_theta**2))
    phi = rng.random() * 2.0 * math.pi
    u, v = _perpendicular_basis(axis)
    return cos_theta * axis + sin_theta * (math.cos(phi) * u + math.sin(phi) * v)


@dataclass
class AntipodalSphereSampler:
    """Geometric antipodal sampler for near-spherical objects (berries); see the module docstring."""

    cone_half_angle_deg: float = 25.0
    n_candidates: int = 96
    clearance_m: float = 0.004  # free space each side between gel and berry at the pre-grasp opening
    max_fit_residual_m: float = 0.003
    # A grasp whose fingers come closer than this to an obstacle point is rejected: the camera sees only the near
    # side of the neighbours, so their hidden parts reach further than the cloud says (0: any free grasp).
    min_clearance_m: float = 0.0
    # Score = cos(angle to the reference) + clearance_weight_per_m * min(clearance, clearance_cap_m).
    clearance_weight_per_m: float = 20.0
    clearance_cap_m: float = 0.01

    def __post_init__(self) -> None:
        if not 0.0 < self.cone_half_angle_deg <= 90.0:
            raise ValueError(f"cone_half_angle_deg must be in (0, 90], got {self.cone_half_angle_deg}")
        if self.n_candidates < 1:
            raise ValueError(f"n_candidates must be >= 1, got {self.n_candidates}")
        for name in ("clearance_m", "min_clearance_m", "clearance_weight_per_m", "clearance_cap_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value}")

    def sample(
        self,
        target_points: np.ndarray,
        obstacle_points: np.ndarray,
        reference_approach: np.ndarray,
        rng: np.random.Generator,
    ) -> list[Grasp]:
        centre, radius, residual = fit_sphere(np.asarray(target_points, float))
        if residual > self.max_fit_residual_m:
            return []
        width = 2.0 * radius
        opening = width + 2.0 * self.clearance_m
        if opening > MAX_OPENING_M:
            return []
        reference = np.asarray(reference_approach, float) / np.linalg.norm(reference_approach)
        half_angle = math.radians(self.cone_half_angle_deg)
        obstacles = np.asarray(obstacle_points, float).reshape(-1, 3)
        grasps = []
        for _ in range(self.n_candidates):
            approach = sample_in_cone(reference, half_angle, rng)
            u, v = _perpendicular_basis(approach)
            phi = rng.random() * math.pi  # a closing axis and its opposite are the same grasp
            closing = math.cos(phi) * u + math.sin(phi) * v
            clearance = self._clearance(centre, approach, closing, opening, obstacles)
            if clearance <= 0.0 or clearance < self.min_clearance_m:
                continue
            alignment = float(np.dot(approach, reference))
            # Default: up to +0.2 for 10 mm of free space around the fingers.
            score = alignment + min(clearance, self.clearance_cap_m) * self.clearance_weight_per_m
            grasps.append(Grasp(centre, approach, closing, width, opening, score, clearance))
        grasps.sort(key=lambda g: g.score, reverse=True)
        return grasps

    @staticmethod
    def _clearance(
        centre: np.ndarray, approach: np.ndarray, closing: np.ndarray, opening: float, obstacles: np.ndarray
    ) -> float:
        """Smallest distance from an obstacle point to either finger's volume (<= 0: collision)."""
        if len(obstacles) == 0:
            return math.inf
        side = np.cross(approach, closing)
        rel = obstacles - centre
        x, y, z = rel @ closing, rel @ side, rel @ approach
        best = math.inf
        for sign in (-1.0, 1.0):
            lo = opening / 2.0
            # Distance outside the finger box (x across the gap, y across the finger, z along the approach).
            dx = np.maximum(np.maximum(lo - sign * x, sign * x - (lo + FINGER_DEPTH_M)), 0.0)
            dy = np.maximum(np.abs(y) - FINGER_HALF_WIDTH_M, 0.0)
            dz = np.maximum(np.maximum(-FINGER_BEHIND_M - z, z - FINGER_BEYOND_M), 0.0)
            dist = np.sqrt(dx**2 + dy**2 + dz**2)
            inside = (dx == 0) & (dy == 0) & (dz == 0)
            if np.any(inside):
                return 0.0
            best = min(best, float(dist.min()))
        return best
