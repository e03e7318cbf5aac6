"""``vt-gym bench vector``: how env steps per second scale with parallel envs (one process each).

Gymnasium's ``AsyncVectorEnv`` runs each env in its own process, as ``SubprocVecEnv`` does for Stable-Baselines3.
The workload is the exploring policy's (random Cartesian motion, gripper closing at full speed), envs reset
automatically when their episodes end. The figure is total env steps per wall second against one env in this
process; on the 2-core machine 2 envs should give close to 2x.
"""

from __future__ import annotations

import os
import platform
import time
from dataclasses import dataclass

import gymnasium as gym
import numpy as np

from vt_gym.policies.explore import RandomExploration


@dataclass
class VectorBenchRow:
    env_id: str
    tactile: bool
    n_envs: int
    steps_per_s: float  # env steps (summed over the envs) per wall second
    single_steps_per_s: float

    @property
    def speedup(self) -> float:
        return self.steps_per_s / self.single_steps_per_s


def _steps_per_s(env: gym.Env, n: int, steps: int, seed: int) -> float:
    """Env steps per second of ``env`` (one env, or a vector of ``n``) driven by one exploring policy per env."""
    policies = [RandomExploration(seed=seed + i) for i in range(n)]

    def actions() -> np.ndarray:
        batch = [p.predict(None)[0] for p in policies]
        return np.stack(batch) if n > 1 else batch[0]

    env.reset(seed=seed)
    env.step(actions())  # warm up (first frames, caches)
    t = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(actions())
        if n == 1 and (terminated or truncated):  # a vector env resets its envs itself
            env.reset()
    return n * steps / (time.perf_counter() - t)


def bench_vector(env_id: str, *, n_envs: int = 2, steps: int = 500, tactile: bool = True,
                 seed: int = 0) -> VectorBenchRow:
    """``steps`` vector steps of ``n_envs`` envs against ``steps`` steps of one env."""
    import vt_gym  # noqa: F401 - registers the ids

    if n_envs < 2:
        raise ValueError(f"n_envs must be at least 2 (it is compared with one env), got {n_envs}")
    single = gym.make(env_id, tactile_enabled=tactile)
    try:
        single_rate = _steps_per_s(single, 1, steps, seed)
    finally:
        single.close()
    vector = gym.vector.AsyncVectorEnv(
        [lambda: gym.make(env_id, tactile_enabled=tactile) for _ in range(n_envs)],
        autoreset_mode=gym.vector.AutoresetMode.NEXT_STEP,
    )
    try:
        rate = _steps_per_s(vector, n_envs, steps, seed)
    finally:
        vector.close()
    return VectorBenchRow(env_id, tactile, n_envs, rate, single_rate)


def format_vector_bench(rows: list[VectorBenchRow]) -> str:
    lines = [
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"Python {platform.python_version()}",
        "| env id | tactile | envs | env steps/s | one env's steps/s | speed-up |",
        "|---|---|---|---|---|---|",
    ]
    lines += [f"| {r.env_id} | {'on' if r.tactile else 'off'} | {r.n_envs} | {r.steps_per_s:.0f} | "
              f"{r.single_steps_per_s:.0f} | {r.speedup:.2f}x |" for r in rows]
    return "\n".join(lines)
