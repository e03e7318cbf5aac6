"""Grasping pipeline of the paper's Sec. III-C: RGB-D point cloud, region of interest, grasp sampling."""

from vt_gym.grasping.camera import CameraIntrinsics, DepthCamera, RgbdFrame
from vt_gym.grasping.pipeline import GraspPlan, hand_orientations, plan_grasp, region_of_interest
from vt_gym.grasping.sampler import AntipodalSphereSampler, Grasp, GraspSampler

__all__ = [
    "AntipodalSphereSampler",
    "CameraIntrinsics",
    "DepthCamera",
    "Grasp",
    "GraspPlan",
    "GraspSampler",
    "RgbdFrame",
    "hand_orientations",
    "plan_grasp",
    "region_of_interest",
]
