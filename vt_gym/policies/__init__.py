"""Policies that drive vt_gym envs through SB3's ``predict`` protocol (rule-based and learned alike)."""

from vt_gym.policies.explore import RandomExploration
from vt_gym.policies.paper_controller import (
    ControllerState,
    PaperController,
    load_defaults,
)
from vt_gym.policies.protocol import notify_subtask_start
from vt_gym.policies.scripted import ScriptedGrasp

__all__ = [
    "ControllerState", "PaperController", "RandomExploration", "ScriptedGrasp", "load_defaults", "notify_subtask_start",
]
