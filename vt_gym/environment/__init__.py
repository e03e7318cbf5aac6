"""The Gymnasium env and the Task layer: spec -> scene -> task -> sensors -> observation (see the README's
architecture section)."""

from vt_gym.environment.env import TactileManipulationEnv, make_task
from vt_gym.environment.grasp_events import GraspEventTracker, SubtaskRecord
from vt_gym.environment.task import StepResult, Task

__all__ = ["GraspEventTracker", "StepResult", "SubtaskRecord", "Task", "TactileManipulationEnv", "make_task"]
