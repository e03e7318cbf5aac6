"""``vt-gym bench env``: control steps per second, real-time factor and reset time of each task.

Each task runs real episodes, restarted when they end, so the contacts that make physics and rendering expensive
are there. Two policies drive them:

* ``scripted``: an open-loop grasp (close, squeeze, pull; :class:`~vt_gym.policies.ScriptedGrasp`). It ignores the
  images, so it also runs with the renderer off (physics and control only). With its fixed squeeze the rough plug
  slides through the grip for most of the episode: every frame is a new imprint, the renderer's worst case.
* ``baseline``: the paper's controller (:class:`~vt_gym.policies.PaperController`), the policy the evaluation runs.
  It detects touch and slip in the DIGIT images, so it needs the renderer on.

Measured in one process on one core (``vt-gym bench`` makes OpenCV single-threaded); the tactile renderer is either
off or on (both DIGIT sensors at the task's frame rate). Only ``env.step`` is timed, not the policy.
"""

from __future__ import annotations

import platform
import time
from dataclasses import dataclass
from typing import Any

import gymnasium as gym

POLICIES = ("scripted", "baseline")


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
    policy: str = "scripted"


def default_policy(tactile: bool) -> str:
    """The baseline where it can run (it needs the images), else the scripted grasp."""
    return "baseline" if tactile else "scripted"


def bench_env_repeated(
    env_id: str, *, tactile: bool, seconds: float = 20.0, repeat: int = 1, policy: str = "scripted"
) -> EnvBenchRow:
    """``bench_env`` ``repeat`` times (fresh env each): the run with the median real-time factor, and the spread."""
    if repeat < 1:
        raise ValueError(f"repeat must be a positive number of runs, got {repeat}")
    rows = sorted((bench_env(env_id, tactile=tactile, seconds=seconds, policy=policy) for _ in range(repeat)),
                  key=lambda r: r.real_time_factor)
    median = rows[len(rows) // 2]
    median.runs = repeat
    median.real_time_factor_min = rows[0].real_time_factor
    median.real_time_factor_max = rows[-1].real_time_factor
    return median


def bench_env(
    env_id: str, *, tactile: bool, seconds: float = 20.0, seed: int = 0, policy: str = "scripted"
) -> EnvBenchRow:
    """Run ``seconds`` of simulated time of episodes of ``policy`` (one of POLICIES) and time ``env.step``."""
    import vt_gym  # noqa: F401 - registers the ids
    from vt_gym.policies import notify_subtask_start  # the next berry of the bunch, as in the evaluation

    if policy not in POLICIES:
        raise ValueError(f"policy must be one of {POLICIES}, got {policy!r}")
    if policy == "baseline" and not tactile:
        raise ValueError("policy 'baseline' needs tactile=True: the paper's controller detects touch and slip in "
                         "the DIGIT images")
    env = gym.make(env_id, tactile_enabled=tactile)
    try:
        t0 = time.perf_counter()
        obs, info = env.reset(seed=seed)
        reset_s = time.perf_counter() - t0
        agent = _make_policy(policy, env)
        notify_subtask_start(agent, info)
        steps_needed = int(round(seconds / env.unwrapped.control_dt))
        wall = 0.0
        for _ in range(steps_needed):
            action, _ = agent.predict(obs)
            t = time.perf_counter()
            obs, _, terminated, truncated, info = env.step(action)
            wall += time.perf_counter() - t
            notify_subtask_start(agent, info)
            if terminated or truncated:
                obs, info = env.reset()
                agent.reset()
                notify_subtask_start(agent, info)
        simulated = steps_needed * env.unwrapped.control_dt
        rtf = simulated / wall
        return EnvBenchRow(env_id, tactile, steps_needed / wall, rtf, reset_s, simulated, 1, rtf, rtf, policy)
    finally:
        env.close()


def _make_policy(name: str, env: gym.Env) -> Any:
    from vt_gym.policies import PaperController, ScriptedGrasp

    return (PaperController if name == "baseline" else ScriptedGrasp).from_env(env)


def format_env_bench(rows: list[EnvBenchRow]) -> str:
    lines = [
        f"machine: {platform.processor() or platform.machine()}, Python {platform.python_version()}",
        "| env id | tactile | policy | control steps/s | real-time factor | (min-max over runs) | reset (s) |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        spread = f"{r.real_time_factor_min:.1f}-{r.real_time_factor_max:.1f} ({r.runs} runs)" if r.runs > 1 else "-"
        lines.append(
            f"| {r.env_id} | {'on' if r.tactile else 'off'} | {r.policy} | {r.control_steps_per_s:.0f} | "
            f"{r.real_time_factor:.1f} | {spread} | {r.reset_s:.3f} |"
        )
    return "\n".join(lines)
