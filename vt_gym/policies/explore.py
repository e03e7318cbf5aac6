"""The exploring policy a training script starts with: random Cartesian motion and the gripper closing hard.

It is the workload of ``vt-gym bench env --policy explore``: what an RL algorithm's first million steps do to the
simulator (hard squeezes, crushed and dropped objects, episodes that end early and reset), as opposed to the gentle
paper controller. Its randomness is its own generator (seeded), never the env's ``np_random``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

MOTION_SCALE = 0.2  # Cartesian actions uniform in [-0.2, 0.2] of the env's full step (issue #14's workload)
GRIPPER_ACTION = -1.0  # close at the gripper's full speed, every step


class RandomExploration:
    """SB3-style predictor (``predict(obs, state, episode_start, deterministic) -> (action, state)``)."""

    def __init__(self, *, seed: int = 0, motion_scale: float = MOTION_SCALE) -> None:
        if not 0.0 <= motion_scale <= 1.0:
            raise ValueError(f"motion_scale must be in [0, 1] (a fraction of the env's step), got {motion_scale}")
        self.motion_scale = motion_scale
        self._rng = np.random.default_rng(seed)

    @classmethod
    def from_env(cls, env: Any, **overrides: Any) -> RandomExploration:
        return cls(**overrides)

    def reset(self) -> None:
        """Nothing to forget between episodes (the random stream goes on)."""

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None,
                deterministic: bool = False) -> tuple[np.ndarray, Any]:
        motion = self._rng.uniform(-self.motion_scale, self.motion_scale, size=3)
        return np.array([*motion, GRIPPER_ACTION], dtype=np.float32), state
