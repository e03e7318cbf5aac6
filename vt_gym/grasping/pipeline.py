"""The paper's grasp pipeline without a person (Sec. III-C): RGB-D capture -> world point cloud -> region of interest
around the target -> sampled grasps near a reference approach -> the best one, as a hand pose for the robot's IK.

The paper's user cropped the cloud to the berry and picked one of the sampled grasps by hand; here the region of
interest is a ball around the target's segment (PyBullet's segmentation stands for a berry detector) and the sampler's
own score, among the grasps the arm can reach, decides.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from vt_gym.grasping.rgbd import RgbdCamera, RgbdFrame
from vt_gym.grasping.sampler import Grasp, GraspSampler


@dataclass
class GraspPlan:
    """One pass of the pipeline: what the camera saw of the target and around it, the grasps, the chosen one.

    target_points / obstacle_points: N x 3 world points (m) of the target berry and of everything else in the ROI.
    grasps: the sampler's collision-free grasps, best first. chosen: the grasp the robot goes to (None: none fits).
    orientation: hand quaternion (x, y, z, w) for ``chosen``. rejected_unreachable: better grasps passed over, in
    neither hand rotation reachable at both ends with a transit the arm follows.
    """

    target_points: np.ndarray
    obstacle_points: np.ndarray
    reference_approach: np.ndarray
    grasps: list[Grasp]
    roi_centre_m: np.ndarray
    chosen: Grasp | None = None
    orientation: tuple[float, float, float, float] | None = None
    rejected_unreachable: int = 0
    camera_eye_m: np.ndarray = field(default_factory=lambda: np.zeros(3))


    def as_dict(self) -> dict[str, Any]:
        """Plain lists (JSON- and pickle-friendly) for plots and reports; grasps best first."""
        return {
            "target_points": self.target_points.tolist(),
            "obstacle_points": self.obstacle_points.tolist(),
            "reference_approach": self.reference_approach.tolist(),
            "roi_centre_m": np.asarray(self.roi_centre_m).tolist(),
            "camera_eye_m": np.asarray(self.camera_eye_m).tolist(),
            "grasps": [_grasp_dict(g) for g in self.grasps],
            "chosen": None if self.chosen is None else _grasp_dict(self.chosen),
            "rejected_unreachable": self.rejected_unreachable,
        }


def _grasp_dict(g: Grasp) -> dict[str, Any]:
    return {"center_m": g.center_m.tolist(), "approach": g.approach.tolist(), "closing_axis": g.closing_axis.tolist(),
            "width_m": g.width_m, "opening_m": g.opening_m, "score": g.score, "clearance_m": g.clearance_m}


def region_of_interest(
    frame: RgbdFrame, target_body: int, obstacle_bodies: list[int], radius_m: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(target points, obstacle points, ROI centre): the ball of ``radius_m`` around the target segment's centroid.

    Obstacles are points of ``obstacle_bodies`` inside the ball (the robot and the floor are not obstacles).
    """
    target = frame.cloud(frame.segmentation == target_body)
    if len(target) == 0:
        raise RuntimeError(f"the camera does not see the target body {target_body}")
    centre = target.mean(axis=0)
    others = frame.cloud(np.isin(frame.segmentation, obstacle_bodies))
    near = np.linalg.norm(others - centre, axis=1) <= radius_m
    return target.astype(float), others[near].astype(float), centre


def hand_orientations(grasp: Grasp) -> list[tuple[float, float, float, float]]:
    """The two hand quaternions (x, y, z, w) that realise ``grasp``: hand +z along the approach, the gels' closing axis
    along hand -y (left gel to right gel, as the DIGIT fingers are mounted), and the same turned 180 deg about the
    approach (a two-finger grasp is symmetric; the IK may reach only one of them)."""
    out = []
    for sign in (1.0, -1.0):
        z = grasp.approach / np.linalg.norm(grasp.approach)
        y = -sign * grasp.closing_axis
        y = y - (y @ z) * z
        y = y / np.linalg.norm(y)
        x = np.cross(y, z)
        out.append(matrix_to_quaternion(np.stack([x, y, z], axis=1)))
    return out


def matrix_to_quaternion(m: np.ndarray) -> tuple[float, float, float, float]:
    """Rotation matrix -> unit quaternion (x, y, z, w), PyBullet's order (Shepperd's method, stable for any angle)."""
    trace = float(np.trace(m))
    if trace > 0.0:
        s = 2.0 * math.sqrt(trace + 1.0)
        q = (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, 0.25 * s
    else:
        i = int(np.argmax(np.diag(m)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(max(1.0 + m[i, i] - m[j, j] - m[k, k], 1e-12))
        v = [0.0, 0.0, 0.0]
        v[i] = 0.25 * s
        v[j] = (m[j, i] + m[i, j]) / s
        v[k] = (m[k, i] + m[i, k]) / s
        q = (*v, (m[k, j] - m[j, k]) / s)
    norm = math.sqrt(sum(c * c for c in q))
    return tuple(float(c / norm) for c in q)  # type: ignore[return-value]


def plan_grasp(
    camera: RgbdCamera,
    target_body: int,
    obstacle_bodies: list[int],
    reference_approach: np.ndarray,
    sampler: GraspSampler,
    rng: np.random.Generator,
    *,
    roi_radius_m: float,
) -> GraspPlan:
    """Capture, crop and sample; the caller picks ``chosen`` among ``grasps`` (best first) by reachability."""
    frame = camera.capture()
    target, obstacles, centre = region_of_interest(frame, target_body, obstacle_bodies, roi_radius_m)
    reference = np.asarray(reference_approach, float) / np.linalg.norm(reference_approach)
    grasps = sampler.sample(target, obstacles, reference, rng)
    return GraspPlan(target, obstacles, reference, grasps, centre, camera_eye_m=camera.eye_m.copy())
