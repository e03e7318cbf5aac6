"""Grip-and-release trials on the FEM tasks: does a physics step stay stable? (``python -m vt_gym.bench.grip_release``)

Each trial closes on the fruit, squeezes a further 1-4 mm past contact, holds 0.25 s, pulls up at 5 mm/s (for
``pull_s``, or until the pedicel lets go and 10 steps more) and opens at the closing speed (25-100 % of the
maximum), then waits 0.67 s. 16 trials per fruit (every squeeze with every speed), seeds 0-15, DIGITs off. The count
of trials whose simulation goes unstable decides whether a coarser FEM step may be used (README, Known limits).

Usage: ``python -m vt_gym.bench.grip_release TIME_STEP_S SUBSTEPS [TRIALS_PER_TASK] [PULL_S]``
"""

from __future__ import annotations

import sys
import time

import gymnasium as gym
import numpy as np

TASKS = ("vt_gym/DetachWhiteGrape-v0", "vt_gym/DetachBlackGrape-v0", "vt_gym/DetachTomato-v0")
SPEEDS = (0.25, 0.5, 0.75, 1.0)


def trial(env: gym.Env, seed: int, pull_steps: int) -> tuple[bool, bool, str]:
    """(unstable, detached, cause) of one trial; the squeeze and speed follow from ``seed``."""
    squeeze_m = (1 + seed % 4) * 1e-3
    speed = SPEEDS[(seed // 4) % 4]
    obs, info = env.reset(seed=seed)
    phase, start, target = "close", 0, None
    for k in range(900):
        if phase == "close":
            action = [0.0, 0.0, 0.0, -speed]
            if target is None and min(info["finger_normal_forces_n"]) > 0.05:
                target = float(obs["gripper_width_target"][0]) - squeeze_m
            if target is not None and obs["gripper_width_target"][0] <= target:
                phase, start = "hold", k
        elif phase == "hold":
            action = [0.0, 0.0, 0.0, 0.0]
            if k - start > 15:
                phase, start = "pull", k
        elif phase == "pull":
            action = [0.0, 0.0, 0.05, 0.0]  # 0.05 x 0.1 m/s
            if k - start > pull_steps or (info["object"].get("detached") and k - start > 10):
                phase, start = "open", k
        else:
            action = [0.0, 0.0, 0.0, speed]
            if k - start > 40:
                break
        obs, _, terminated, truncated, info = env.step(np.array(action, dtype=np.float32))
        if info["unstable"] or terminated or truncated:
            break
    return bool(info["unstable"]), bool(info["object"].get("detached")), info["unstable_cause"]


def main(argv: list[str]) -> None:
    import vt_gym  # noqa: F401 - registers the ids

    dt, substeps = float(argv[0]), int(argv[1])
    per_task = int(argv[2]) if len(argv) > 2 else 16
    pull_steps = int(round(float(argv[3]) * 60)) if len(argv) > 3 else 30
    t0, unstable, detached, total = time.perf_counter(), [], 0, 0
    for task in TASKS:
        env = gym.make(task, tactile_enabled=False, time_step_s=dt, substeps=substeps)
        for seed in range(per_task):
            bad, off, cause = trial(env, seed, pull_steps)
            total += 1
            detached += off
            if bad:
                unstable.append(f"{task} seed {seed}: {cause}")
        env.close()
    print(f"time step {dt:.6f} s x {substeps}, pull {pull_steps} steps: {len(unstable)} of {total} unstable, "
          f"{detached} detached, {time.perf_counter() - t0:.0f} s wall")
    for line in unstable:
        print("  ", line)


if __name__ == "__main__":
    main(sys.argv[1:])
