"""Grip-and-release trials on the FEM tasks: does a physics step stay stable? (``python -m vt_gym.bench.grip_release``)

Each trial closes on the fruit, squeezes a further 1-4 mm past contact, holds 0.25 s, pulls up at 5 mm/s (for
``pull_s``, or until the pedicel lets go and 10 steps more) and opens at the closing speed (25-100 % of the
maximum), then waits 0.67 s. 16 trials per fruit (every squeeze with every speed), seeds 0-15, DIGITs off. The count
of trials whose simulation goes unstable decides whether a coarser FEM step may be used (README, Known limits).

Usage: ``python -m vt_gym.bench.grip_release TIME_STEP_S SUBSTEPS [TRIALS_PER_TASK] [PULL_S] [KEY=VALUE ...]``
(KEY=VALUE: gym.make parameters of every trial, e.g. ``gripper_command=grasp``). Seeds past 15 repeat the 16
(squeeze, speed) combinations with other pre-grasp jitter and masses.
"""

from __future__ import annotations

import sys
import time
from typing import Any

import gymnasium as gym
import numpy as np

from vt_gym.evaluation.rollout import Recorder, Rollout
from vt_gym.validation.assignments import parse_assignments

TASKS = ("vt_gym/DetachWhiteGrape-v0", "vt_gym/DetachBlackGrape-v0", "vt_gym/DetachTomato-v0")
SPEEDS = (0.25, 0.5, 0.75, 1.0)
TRIAL_MAX_STEPS = 900  # a trial's bound (15 s at 60 Hz); an unstable simulation ends it earlier
DEFAULT_PULL_STEPS = 30  # 0.5 s at 60 Hz


class GripReleaseTrial(Recorder):
    """One trial's script as a policy: close, squeeze, hold, pull, open, wait (the module docstring). It reads the
    ``info`` of each step (a recorder of its own rollout) and says when it is done (``finished``)."""

    def __init__(self, seed: int, pull_steps: int) -> None:
        self.squeeze_m = (1 + seed % 4) * 1e-3
        self.speed = SPEEDS[(seed // 4) % 4]
        self.pull_steps = pull_steps
        self.phase, self.start, self.target, self.k = "close", 0, None, 0
        self.info: dict[str, Any] = {}

    def after_reset(self, obs: Any, info: dict[str, Any]) -> None:
        self.info = info

    def after_step(self, obs: Any, reward: float, terminated: bool, truncated: bool, info: dict[str, Any]) -> None:
        self.info = info

    def finished(self) -> bool:
        """The last wait is over (checked before each step)."""
        return self.phase == "open" and self.k - self.start > 40

    def predict(self, obs: Any, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        k, info, speed = self.k, self.info, self.speed
        if self.phase == "close":
            action = [0.0, 0.0, 0.0, -speed]
            if self.target is None and min(info["finger_normal_forces_n"]) > 0.05:
                self.target = float(obs["gripper_width_target"][0]) - self.squeeze_m
            if self.target is not None and obs["gripper_width_target"][0] <= self.target:
                self.phase, self.start = "hold", k
        elif self.phase == "hold":
            action = [0.0, 0.0, 0.0, 0.0]
            if k - self.start > 15:
                self.phase, self.start = "pull", k
        elif self.phase == "pull":
            action = [0.0, 0.0, 0.05, 0.0]  # 0.05 x 0.1 m/s
            if k - self.start > self.pull_steps or (info["object"].get("detached") and k - self.start > 10):
                self.phase, self.start = "open", k
        else:
            action = [0.0, 0.0, 0.0, speed]
        self.k += 1
        return np.array(action, dtype=np.float32), state


def trial(env: gym.Env, seed: int, pull_steps: int) -> tuple[bool, bool, str]:
    """(unstable, detached, cause) of one trial; the squeeze and speed follow from ``seed``. At most
    ``TRIAL_MAX_STEPS`` steps; an episode that ends (an unstable simulation ends it) ends the trial."""
    script = GripReleaseTrial(seed, pull_steps)
    info = Rollout(env, script, recorders=[script]).episode(seed, max_steps=TRIAL_MAX_STEPS, stop=script.finished).info
    return bool(info["unstable"]), bool(info["object"].get("detached")), info["unstable_cause"]


def main(argv: list[str]) -> None:
    import vt_gym  # noqa: F401 - registers the ids

    positional = [a for a in argv if "=" not in a]
    env_kwargs = parse_assignments([a for a in argv if "=" in a], "KEY=VALUE")
    dt, substeps = float(positional[0]), int(positional[1])
    per_task = int(positional[2]) if len(positional) > 2 else 16
    pull_steps = int(round(float(positional[3]) * 60)) if len(positional) > 3 else DEFAULT_PULL_STEPS
    t0, unstable, detached, total = time.perf_counter(), [], 0, 0
    for task in TASKS:
        env = gym.make(task, **{**env_kwargs, "tactile_enabled": False, "time_step_s": dt, "substeps": substeps})
        task_unstable = 0
        for seed in range(per_task):
            bad, off, cause = trial(env, seed, pull_steps)
            total += 1
            detached += off
            if bad:
                task_unstable += 1
                unstable.append(f"{task} seed {seed}: {cause}")
        env.close()
        print(f"  {task}: {task_unstable} of {per_task} unstable")
    kwargs = "".join(f", {k}={v}" for k, v in env_kwargs.items())
    print(f"time step {dt:.6f} s x {substeps}, pull {pull_steps} steps{kwargs}: {len(unstable)} of {total} unstable, "
          f"{detached} detached, {time.perf_counter() - t0:.0f} s wall")
    for line in unstable:
        print("  ", line)


if __name__ == "__main__":
    main(sys.argv[1:])
