"""``vt-gym bench env``: the speed of each task under a workload, resets included.

Each task runs real episodes, reset when they end, so the contacts that make physics and rendering expensive are
there and the resets an early-ending episode costs are counted. Three policies drive them:

* ``explore``: random Cartesian motion with the gripper closing at full speed (:class:`RandomExploration`), what a
  training script's first steps do: hard squeezes, crushed or dropped objects, episodes that end early.
* ``baseline``: the paper's controller (:class:`PaperController`), the policy the evaluation runs. It detects touch
  and slip in the DIGIT images, so it needs the renderer on.
* ``scripted``: an open-loop close-squeeze-pull grasp (:class:`ScriptedGrasp`); it ignores the images, so it also
  runs with the renderer off.

Measured in one process on one core (``vt-gym bench`` makes OpenCV single-threaded); the tactile renderer is either
off or on (both DIGITs at the task's resolution and frame rate). ``env.step``, ``env.reset`` and the policy's
``predict`` are timed apart; the real-time factor is simulated time over the env's wall time (steps and resets), and
``with policy`` adds the policy's time (what an evaluation episode costs).
"""

from __future__ import annotations

import platform
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym

POLICIES = ("explore", "baseline", "scripted")


@dataclass
class EnvBenchRow:
    env_id: str
    tactile: bool
    policy: str
    steps: int
    simulated_s: float
    step_s: float  # wall time in env.step
    reset_s: float  # wall time in env.reset after episodes that ended (not the first)
    policy_s: float  # wall time in the policy's predict and restart calls
    resets: int
    first_reset_s: float  # the first reset() of a new env (it builds what later resets reuse)
    runs: int = 1
    real_time_factor_min: float = 0.0  # over the runs (a shared VM's run-to-run spread is several percent)
    real_time_factor_max: float = 0.0
    ratio_to_panda_gym: float | None = None  # control_steps_per_s over panda-gym's (``--panda-gym``), same run
    panda_gym_steps_per_s: float | None = None  # the reference that ratio is to (the runs bracketing the row's task)
    env_kwargs: dict[str, Any] = field(default_factory=dict)  # gym.make's parameters of the configuration timed

    @property
    def env_s(self) -> float:
        return self.step_s + self.reset_s

    @property
    def ms_per_step(self) -> float:
        return 1e3 * self.step_s / self.steps

    @property
    def ms_per_reset(self) -> float | None:
        return 1e3 * self.reset_s / self.resets if self.resets else None

    @property
    def policy_ms_per_step(self) -> float:
        return 1e3 * self.policy_s / self.steps

    @property
    def control_steps_per_s(self) -> float:
        """Env steps per second of env wall time, resets included (what a training loop's collector sees)."""
        return self.steps / self.env_s

    @property
    def real_time_factor(self) -> float:
        return self.simulated_s / self.env_s

    @property
    def real_time_factor_with_policy(self) -> float:
        return self.simulated_s / (self.env_s + self.policy_s)


def bench_env_repeated(
    env_id: str, *, tactile: bool, seconds: float = 20.0, repeat: int = 1, policy: str = "explore",
    env_kwargs: Mapping[str, Any] | None = None,
) -> EnvBenchRow:
    """``bench_env`` ``repeat`` times (fresh env each): the run with the median real-time factor, and the spread."""
    _check_repeat(repeat)
    return _median_run([bench_env(env_id, tactile=tactile, seconds=seconds, policy=policy, env_kwargs=env_kwargs)
                        for _ in range(repeat)])


def bench_env_versus(
    env_id: str, *, tactile: bool, seconds: float = 20.0, repeat: int = 1, policy: str = "explore",
    env_kwargs: Mapping[str, Any] | None = None, versus_kwargs: Mapping[str, Any],
) -> tuple[EnvBenchRow, EnvBenchRow]:
    """Two configurations of one task timed in turn, ``repeat`` times each (``env_kwargs``, then ``env_kwargs`` with
    ``versus_kwargs``, then again): a shared VM's drift over minutes then weighs on both alike. The median run of
    each."""
    _check_repeat(repeat)
    base, other = dict(env_kwargs or {}), {**(env_kwargs or {}), **versus_kwargs}
    runs: tuple[list[EnvBenchRow], list[EnvBenchRow]] = ([], [])
    for _ in range(repeat):
        for kwargs, out in zip((base, other), runs):
            out.append(bench_env(env_id, tactile=tactile, seconds=seconds, policy=policy, env_kwargs=kwargs))
    return _median_run(runs[0]), _median_run(runs[1])


def _check_repeat(repeat: int) -> None:
    if repeat < 1:
        raise ValueError(f"repeat must be a positive number of runs, got {repeat}")


def _median_run(rows: list[EnvBenchRow]) -> EnvBenchRow:
    """The run with the median real-time factor, carrying the spread of all."""
    rows = sorted(rows, key=lambda r: r.real_time_factor)
    median = rows[len(rows) // 2]
    median.runs = len(rows)
    median.real_time_factor_min = rows[0].real_time_factor
    median.real_time_factor_max = rows[-1].real_time_factor
    return median


def bench_env(
    env_id: str, *, tactile: bool, seconds: float = 20.0, seed: int = 0, policy: str = "explore",
    env_kwargs: Mapping[str, Any] | None = None,
) -> EnvBenchRow:
    """Run ``seconds`` of simulated time of episodes of ``policy`` (one of POLICIES); time env and policy apart.
    ``env_kwargs``: gym.make's parameters of the configuration timed (e.g. ``gripper_command="grasp"``)."""
    import vt_gym  # noqa: F401 - registers the ids
    from vt_gym.evaluation.rollout import Rollout, RolloutTiming

    if policy not in POLICIES:
        raise ValueError(f"policy must be one of {POLICIES}, got {policy!r}")
    if policy == "baseline" and not tactile:
        raise ValueError("policy 'baseline' needs tactile=True: the paper's controller detects touch and slip in "
                         "the DIGIT images")
    clock = time.perf_counter
    t0 = clock()
    env = gym.make(env_id, **{**(env_kwargs or {}), "tactile_enabled": tactile})
    make_s = clock() - t0
    try:
        # built from the spec alone (the env's step limits and task motion), the same policy before the first reset
        agent = _make_policy(policy, env, seed)
        rollout = Rollout(env, agent, clock=clock)
        rollout.reset(seed)  # the next berry of the bunch is told to the policy, as in the evaluation
        first_reset_s = make_s + rollout.timing.reset_s
        rollout.timing = RolloutTiming()  # the first reset (and its policy call) is not part of the workload
        steps = int(round(seconds / env.unwrapped.control_dt))
        rollout.run_steps(steps)
        t = rollout.timing
        simulated = steps * env.unwrapped.control_dt
        row = EnvBenchRow(env_id, tactile, policy, steps, simulated, t.step_s, t.reset_s, t.policy_s, t.resets,
                          first_reset_s, env_kwargs=dict(env_kwargs or {}))
        row.real_time_factor_min = row.real_time_factor_max = row.real_time_factor
        return row
    finally:
        env.close()


def _make_policy(name: str, env: gym.Env, seed: int) -> Any:
    from vt_gym.policies import PaperController, RandomExploration, ScriptedGrasp

    if name == "explore":
        return RandomExploration(seed=seed)
    return (PaperController if name == "baseline" else ScriptedGrasp).from_env(env)


def format_env_bench(rows: list[EnvBenchRow]) -> str:
    lines = [
        f"machine: {platform.processor() or platform.machine()}, Python {platform.python_version()}",
        "| env id | tactile | policy | ms/step | resets | ms/reset | env steps/s | RTF | (min-max over runs) | "
        "policy ms/step | RTF with policy | first reset (s) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        spread = f"{r.real_time_factor_min:.1f}-{r.real_time_factor_max:.1f} ({r.runs} runs)" if r.runs > 1 else "-"
        per_reset = "-" if r.ms_per_reset is None else f"{r.ms_per_reset:.1f}"
        kwargs = "".join(f" {k}={v}" for k, v in r.env_kwargs.items())
        lines.append(
            f"| {r.env_id}{kwargs} | {'on' if r.tactile else 'off'} | {r.policy} | {r.ms_per_step:.2f} | {r.resets} | "
            f"{per_reset} | {r.control_steps_per_s:.0f} | {r.real_time_factor:.1f} | {spread} | "
            f"{r.policy_ms_per_step:.2f} | {r.real_time_factor_with_policy:.1f} | {r.first_reset_s:.3f} |"
        )
    return "\n".join(lines)
