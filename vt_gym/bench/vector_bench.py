"""``vt-gym bench vector``: how env steps per second scale with parallel envs (one process each).

Three vector envs: Gymnasium's ``AsyncVectorEnv`` and Stable-Baselines3's ``SubprocVecEnv`` (every env in a worker
process) and vt-gym's ``HybridVecEnv`` (env 0 in this process, the others in pinned workers with shared-memory
observations; vt_gym.evaluation.hybrid_vec_env). The workload is the exploring policy's (random Cartesian motion,
gripper closing at full speed); envs reset automatically when their episodes end. The figure is total env steps per
wall second against one env in this process; on the 2-core machine 2 envs should give close to 2x.
"""

from __future__ import annotations

import functools
import os
import platform
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from vt_gym.policies.explore import RandomExploration

VECTOR_KINDS = ("AsyncVectorEnv", "SubprocVecEnv", "HybridVecEnv")


@dataclass
class VectorBenchRow:
    env_id: str
    tactile: bool
    n_envs: int
    steps_per_s: float  # env steps (summed over the envs) per wall second
    single_steps_per_s: float
    kind: str = "AsyncVectorEnv"
    tactile_size: tuple[int, int] = (320, 240)

    @property
    def speedup(self) -> float:
        return self.steps_per_s / self.single_steps_per_s


def _steps_per_s(env: Any, n: int, steps: int, seed: int, warmup_steps: int) -> float:
    """Env steps per second of ``env`` (one env, a Gymnasium vector env or an SB3 VecEnv of ``n``) driven by one
    exploring policy per env, after ``warmup_steps`` untimed steps (a spawned worker loads its compiled kernels on
    its first contacts, about a second once per process)."""
    policies = [RandomExploration(seed=seed + i) for i in range(n)]
    sb3 = not isinstance(env, (gym.Env, gym.vector.VectorEnv))

    def actions() -> np.ndarray:
        batch = [p.predict(None)[0] for p in policies]
        return np.stack(batch) if n > 1 else batch[0]

    if sb3:
        env.seed(seed)
        env.reset()
    else:
        env.reset(seed=seed)
    def run(count: int) -> None:
        for _ in range(count):
            out = env.step(actions())
            if n == 1 and (out[2] or out[3]):  # a vector env resets its envs itself
                env.reset()

    run(warmup_steps)
    t = time.perf_counter()
    run(steps)
    return n * steps / (time.perf_counter() - t)


def _make_env(env_id: str, tactile: bool, tactile_size: tuple[int, int]) -> gym.Env:
    """Module-level (picklable) env factory: worker processes started by 'spawn' must register the ids."""
    import vt_gym  # noqa: F401 - registers the ids

    width, height = tactile_size
    return gym.make(env_id, tactile_enabled=tactile, tactile_width=width, tactile_height=height)


def _vector(kind: str, env_fn: Callable[[], gym.Env], n_envs: int) -> Any:
    if kind == "AsyncVectorEnv":
        return gym.vector.AsyncVectorEnv([env_fn] * n_envs, autoreset_mode=gym.vector.AutoresetMode.NEXT_STEP)
    if kind == "SubprocVecEnv":
        from stable_baselines3.common.vec_env import SubprocVecEnv

        return SubprocVecEnv([env_fn] * n_envs, start_method="spawn")
    if kind == "HybridVecEnv":
        from vt_gym.evaluation.hybrid_vec_env import HybridVecEnv

        return HybridVecEnv([env_fn] * n_envs, start_method="spawn")
    raise ValueError(f"kind must be one of {', '.join(VECTOR_KINDS)}, got {kind!r}")


def bench_vector(env_id: str, *, n_envs: int = 2, steps: int = 1500, tactile: bool = True, seed: int = 0,
                 kinds: tuple[str, ...] = VECTOR_KINDS, tactile_size: tuple[int, int] = (320, 240),
                 warmup_steps: int = 300) -> list[VectorBenchRow]:
    """``steps`` vector steps of ``n_envs`` envs in each vector env of ``kinds``, against ``steps`` steps of one env
    in this process, each after ``warmup_steps`` untimed steps."""
    if n_envs < 2:
        raise ValueError(f"n_envs must be at least 2 (it is compared with one env), got {n_envs}")
    unknown = [k for k in kinds if k not in VECTOR_KINDS]
    if unknown:
        raise ValueError(f"kinds must be among {', '.join(VECTOR_KINDS)}, got {unknown}")
    env_fn = functools.partial(_make_env, env_id, tactile, tactile_size)
    single = env_fn()
    try:
        single_rate = _steps_per_s(single, 1, steps, seed, warmup_steps)
    finally:
        single.close()
    rows = []
    for kind in kinds:
        vector = _vector(kind, env_fn, n_envs)
        try:
            rate = _steps_per_s(vector, n_envs, steps, seed, warmup_steps)
        finally:
            vector.close()
        rows.append(VectorBenchRow(env_id, tactile, n_envs, rate, single_rate, kind, tactile_size))
    return rows


def format_vector_bench(rows: list[VectorBenchRow]) -> str:
    lines = [
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"Python {platform.python_version()}",
        "| env id | DIGITs | vector env | envs | env steps/s | one env's steps/s | speed-up |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        digits = f"{r.tactile_size[0]}x{r.tactile_size[1]}" if r.tactile else "off"
        lines.append(f"| {r.env_id} | {digits} | {r.kind} | {r.n_envs} | {r.steps_per_s:.0f} | "
                     f"{r.single_steps_per_s:.0f} | {r.speedup:.2f}x |")
    return "\n".join(lines)
