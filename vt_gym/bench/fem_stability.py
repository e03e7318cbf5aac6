"""Where an FEM fruit's mesh inverts, for how long, and what follows (``python -m vt_gym.bench.fem_stability``).

The env ends a fruit's episode at the first physics step with an inverted tetrahedron (``unstable``, latched): the
right call for a blow-up, but it cannot tell a blow-up from an element that turns inside out for one step and comes
back. This diagnostic lets the inversion go on (a non-finite, runaway or grown mesh still ends the run) and prints,
per run, the runs of consecutive inverted physics steps, when the fruit came off its stem and how the run ended. It
answered whether forgiving a one-step inversion would make the ringed meshes stable (docs/notes/fruit-model.md,
"a ring around the grip poles"): it would not.

Usage: ``python -m vt_gym.bench.fem_stability {baseline|grip} TASK SEED [SEED ...] [KEY=VALUE ...]``. ``baseline``
runs the paper's controller for an episode, ``grip`` one grip-and-release trial per seed (vt_gym.bench.grip_release,
its 0.5 s pull, DIGITs off), both at the task's physics step. KEY=VALUE: gym.make parameters, e.g.
``time_step_s=0.001388888888888889 substeps=12`` (the ringed meshes at 1/720 s).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym

from vt_gym.bench.grip_release import DEFAULT_PULL_STEPS, TRIAL_MAX_STEPS, GripReleaseTrial
from vt_gym.evaluation.rollout import Recorder, Rollout
from vt_gym.policies import PaperController
from vt_gym.sim.fruits.fruit import SoftFruit
from vt_gym.sim.fruits.kernels import INVERTED_CODE
from vt_gym.validation.assignments import parse_assignments

WORKLOADS = ("baseline", "grip")


@dataclass
class StabilityTrace:
    """Physics steps counted from the reset: every run of consecutive inverted steps, and the first step that began
    with the fruit off its stem."""

    fruit: SoftFruit
    physics_steps: int = 0
    runs: list[tuple[int, int]] = field(default_factory=list)  # (first inverted step, length in steps)
    detached_at_step: int | None = None
    _run_start: int | None = None

    def record(self, code: int) -> None:
        """The fruit's stability code of one physics step (SoftFruit.trace_stability)."""
        step = self.physics_steps
        self.physics_steps += 1
        if self.detached_at_step is None and self.fruit.detached:
            self.detached_at_step = step
        if code == INVERTED_CODE:
            if self._run_start is None:
                self._run_start = step
            return
        self.close_run(step)

    def close_run(self, step: int) -> None:
        """End the current inverted run at ``step`` (the first step not inverted, or the end of the run)."""
        if self._run_start is not None:
            self.runs.append((self._run_start, step - self._run_start))
            self._run_start = None


class _TraceInstaller(Recorder):
    """Installs a fresh trace on the env's fruit at every reset (the fruit is spawned anew each episode)."""

    def __init__(self, env: gym.Env) -> None:
        self.env = env
        self.trace: StabilityTrace | None = None

    def after_reset(self, obs: Any, info: dict[str, Any]) -> None:
        fruit = self.env.unwrapped.scene.object
        if not isinstance(fruit, SoftFruit):
            raise ValueError(f"{self.env.spec.id if self.env.spec else 'this env'} holds no single FEM fruit "
                             f"(a {type(fruit).__name__}); fem_stability traces the detach tasks")
        self.trace = StabilityTrace(fruit)
        fruit.trace_stability(self.trace.record)


def run(workload: str, task: str, seed: int,
        env_kwargs: dict[str, Any]) -> tuple[StabilityTrace, dict[str, Any], float]:
    """One traced run: (trace, the last step's info, physics step in s)."""
    if workload not in WORKLOADS:
        raise ValueError(f"workload must be one of {WORKLOADS}, got {workload!r}")
    env_id = task if "/" in task else f"vt_gym/{task}-v0"
    if workload == "grip":
        env_kwargs = {**env_kwargs, "tactile_enabled": False}
    env = gym.make(env_id, **env_kwargs)
    try:
        installer = _TraceInstaller(env)
        if workload == "grip":
            script = GripReleaseTrial(seed, DEFAULT_PULL_STEPS)
            summary = Rollout(env, script, recorders=[script, installer]).episode(
                seed, max_steps=TRIAL_MAX_STEPS, stop=script.finished)
        else:
            summary = Rollout(env, PaperController.from_env(env), recorders=[installer]).episode(seed)
        trace = installer.trace
        assert trace is not None
        trace.close_run(trace.physics_steps)
        trace.fruit.trace_stability(None)
        return trace, summary.info, float(env.unwrapped.scene.physics.time_step_s)
    finally:
        env.close()


def describe(seed: int, trace: StabilityTrace, info: dict[str, Any], dt: float) -> str:
    """One line: the inverted runs (start in s, length in physics steps), the detachment and the end."""
    runs = trace.runs
    longest = max((length for _, length in runs), default=0)
    shown = ", ".join(f"{start * dt:.2f} s x{length}" for start, length in runs[:6]) + (" ..." if len(runs) > 6 else "")
    detached = "not detached" if trace.detached_at_step is None else f"detached at {trace.detached_at_step * dt:.2f} s"
    ended = info.get("unstable_cause") if info.get("unstable") else (
        "stable to a success" if info.get("success") else "stable to the end")
    strain = float(info.get("object", {}).get("peak_compression_strain", float("nan")))
    return (f"seed {seed}: {sum(length for _, length in runs)} inverted physics steps in {len(runs)} runs, longest "
            f"{longest}{' (' + shown + ')' if runs else ''}; {detached}; peak compression strain {strain:.3f}; "
            f"{ended} at {trace.physics_steps * dt:.2f} s")


def main(argv: list[str]) -> None:
    import vt_gym  # noqa: F401 - registers the ids

    positional = [a for a in argv if "=" not in a]
    if len(positional) < 3:
        raise SystemExit(__doc__)
    workload, task, seeds = positional[0], positional[1], [int(s) for s in positional[2:]]
    env_kwargs = parse_assignments([a for a in argv if "=" in a], "KEY=VALUE")
    for seed in seeds:
        trace, info, dt = run(workload, task, seed, env_kwargs)
        print(describe(seed, trace, info, dt), flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
