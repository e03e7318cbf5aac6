"""``vt-gym bench env``: control steps per second, real-time factor and reset time of each task.

Each task runs a real scripted episode (close, squeeze, pull) so the contacts that make physics expensive are
there. Measured in one process on one core; the tactile renderer is either off (physics and control only) or on
(both DIGIT sensors at the task's frame rate).
"""

from __future__ import annotations

import platform
import time
from dataclasses import dataclass

import gymnasium as gym


@dataclass
class EnvBenchRow:
    env_id: str
    tactile: bool
    control_steps_per_s: float
    real_time_factor: float
    reset_s: float
    simulated_s: float
    runs: int = 1
    real_time_factor_min: float = 0.0  # over the runs (a shared VM's run-to-run spread is several percent)
    real_time_factor_max: float = 0.0


def bench_env_repeated(env_id: str, *, tactile: bool, seconds: float = 20.0, repeat: int = 1) -> EnvBenchRow:
    """``bench_env`` ``repeat`` times (fresh env each): the run with the median real-time factor, and the spread."""
    if repeat < 1:
        raise ValueError(f"repeat must be a positive number of runs, got {repeat}")
    rows = sorted((bench_env(env_id, tactile=tactile, seconds=seconds) for _ in range(repeat)),
                  key=lambda r: r.real_time_factor)
    median = rows[len(rows) // 2]
    median.runs = repeat
    median.real_time_factor_min = rows[0].real_time_factor
    median.real_time_factor_max = rows[-1].real_time_factor
    return median


def bench_env(env_id: str, *, tactile: bool, seconds: float = 20.0, seed: int = 0) -> EnvBenchRow:
    """Run ``seconds`` of simulated time of a scripted episode (restarting it if it ends) and time it."""
    import vt_gym  # noqa: F401 - registers the ids
    from vt_gym.policies import ScriptedGrasp

    env = gym.make(env_id, tactile_enabled=tactile)
    try:
        t0 = time.perf_counter()
        obs, _ = env.reset(seed=seed)
        reset_s = time.perf_counter() - t0
        policy = ScriptedGrasp.from_env(env)
        steps_needed = int(round(seconds / env.unwrapped.control_dt))
        wall = 0.0
        for _ in range(steps_needed):
            action, _ = policy.predict(obs)
            t = time.perf_counter()
            obs, _, terminated, truncated, _ = env.step(action)
            wall += time.perf_counter() - t
            if terminated or truncated:
                obs, _ = env.reset()
                policy.reset()
        simulated = steps_needed * env.unwrapped.control_dt
        rtf = simulated / wall
        return EnvBenchRow(env_id, tactile, steps_needed / wall, rtf, reset_s, simulated, 1, rtf, rtf)
    finally:
        env.close()


def format_env_bench(rows: list[EnvBenchRow]) -> str:
    lines = [
        f"machine: {platform.processor() or platform.machine()}, Python {platform.python_version()}",
        "| env id | tactile | control steps/s | real-time factor | (min-max over runs) | reset (s) |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        spread = f"{r.real_time_factor_min:.1f}-{r.real_time_factor_max:.1f} ({r.runs} runs)" if r.runs > 1 else "-"
        lines.append(
            f"| {r.env_id} | {'on' if r.tactile else 'off'} | {r.control_steps_per_s:.0f} | "
            f"{r.real_time_factor:.1f} | {spread} | {r.reset_s:.3f} |"
        )
    return "\n".join(lines)
