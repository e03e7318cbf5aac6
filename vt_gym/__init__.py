"""vt-gym: Gymnasium tasks for a Franka Panda with two DIGIT vision-based tactile sensors, in PyBullet.

``import vt_gym`` registers the env ids listed in ``ENV_IDS`` (one per task spec in envs/).
"""

from vt_gym.environment.registration import register_all

__version__ = "0.1.0"

ENV_IDS: list[str] = register_all()

__all__ = ["ENV_IDS", "__version__"]
