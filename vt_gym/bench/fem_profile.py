"""Where an FEM task's physics step goes: Bullet's own timers around a held fruit (``vt-gym bench fem``).

The detach tasks' control step is dominated by ``stepSimulation`` once the pads touch the fruit. PyBullet's profile
logging (``STATE_LOGGING_PROFILE_TIMINGS``, the ``BT_PROFILE`` scopes of Bullet's source) says which of Bullet's
stages takes that time; this bench reads it in a few windows of each workload (the paper's controller gripping,
pulling and carrying; the exploring policy squeezing at random) and, in the window just before each profiled one,
times the unprofiled ``stepSimulation`` and ``env.step``, so that the profiler's own overhead stays out of the
milliseconds per step.

Usage: ``python -m vt_gym.bench.fem_profile TASK SEED [KEY=VALUE ...]`` (env kwargs, as ``vt-gym evaluate
--set``) prints one task's profile; ``vt-gym bench fem [--label L --env-kwarg K=V ...] --out
benchmarks/fem_profile.json`` measures the fruits under one configuration into the bench file beside the others.
"""

from __future__ import annotations

import collections
import re
import sys
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import vt_gym  # noqa: F401 - registers the env ids
from vt_gym.bench.grip_trace import pad_contacts
from vt_gym.bench.labelled import merge_labelled
from vt_gym.bench.task_args import run_measurement
from vt_gym.policies import PaperController, RandomExploration
from vt_gym.reporting.speed_tables import fem_profile_summary
from vt_gym.sim.profiling import PhysicsClock, profile_timings

FRUIT_TASKS = ("vt_gym/DetachTomato-v0", "vt_gym/DetachWhiteGrape-v0", "vt_gym/DetachBlackGrape-v0")
WINDOW_STEPS = 10  # control steps per window: 240 substeps at 1/1440 s, a trace of about 100 000 timer events
# Where the windows start (s of simulated time): the baseline's grip builds over its first tightenings and pulls the
# fruit off its stem at 25-40 s; the exploring policy closes the gripper hard within its first second.
WINDOW_STARTS_S = {"baseline": (15.0, 25.0, 35.0), "explore": (2.5, 5.0, 7.5)}
# Bullet 3.2.7's btDeformableBodySolver builds its conjugate-residual solver with this iteration cap
# (source: bullet3 src/BulletSoftBody/btDeformableBodySolver.cpp, kMaxConjugateGradientIterations)
CR_ITERATION_CAP = 300
STEP_SCOPE = "internalSingleStepSimulation"
CR_SCOPE = "CRSolve"


@dataclass
class StageTimes:
    """What a profile trace says of its physics substeps: each stage's inclusive time and the CR solves' sizes."""

    substeps: int = 0
    step_us: float = 0.0
    stages_us: dict[str, float] = field(default_factory=lambda: collections.defaultdict(float))
    cr_iterations: list[int] = field(default_factory=list)

    def per_substep_ms(self, us: float) -> float:
        return us / 1e3 / self.substeps if self.substeps else float("nan")


def scope_name(event_name: str) -> str:
    """A trace event's scope: PyBullet appends a running number to every event's name."""
    return re.sub(r"\d+$", "", event_name)


@dataclass
class Scope:
    """One timed scope of a trace: its name, start and end (microseconds) and the scopes it contains."""

    name: str
    start_us: float
    end_us: float
    children: list[Scope] = field(default_factory=list)

    @property
    def duration_us(self) -> float:
        return self.end_us - self.start_us

    def walk(self) -> Iterator[Scope]:
        yield self
        for child in self.children:
            yield from child.walk()


# PyBullet nudges a scope's start by a thousandth of a microsecond to order equal timestamps
NUDGE_US = 0.01


def scope_tree(events: Sequence[Mapping[str, Any]]) -> list[Scope]:
    """The outermost scopes of a PyBullet profile trace, each with its nested scopes.

    PyBullet writes every scope as a ``B``/``E`` pair when the scope closes, so a scope's pair follows those of all
    the scopes it contains: each new pair adopts the pairs just before it that lie inside its interval."""
    closed: list[Scope] = []
    start: tuple[str, float] | None = None
    for event in events:
        if event["ph"] == "B":
            start = (scope_name(event["name"]), float(event["ts"]))
        elif event["ph"] == "E" and start is not None:
            scope = Scope(start[0], start[1], float(event["ts"]))
            start = None
            inner: list[Scope] = []
            while closed and closed[-1].start_us >= scope.start_us - NUDGE_US and \
                    closed[-1].end_us <= scope.end_us + NUDGE_US:
                inner.append(closed.pop())
            scope.children = inner[::-1]
            closed.append(scope)
    return closed


def read_trace(roots: Sequence[Scope]) -> StageTimes:
    """Stage times of a PyBullet profile trace's scopes (``scope_tree``; microseconds): every direct child of a
    physics substep (``internalSingleStepSimulation``) with its inclusive time, and per ``CRSolve`` its iterations
    (the ``multiply`` calls inside it less the two before its loop: A x0 and A p0)."""
    times = StageTimes()
    for root in roots:
        for scope in root.walk():
            if scope.name == STEP_SCOPE:
                times.substeps += 1
                times.step_us += scope.duration_us
                for child in scope.children:
                    times.stages_us[child.name] += child.duration_us
            elif scope.name == CR_SCOPE:
                multiplies = sum(inner.name == "multiply" for inner in scope.walk())
                times.cr_iterations.append(max(0, multiplies - 2))
    return times


def nested_time_us(roots: Sequence[Scope], scope_name_: str) -> float:
    """The inclusive time of every outermost scope named ``scope_name_`` among a trace's scopes (microseconds)."""

    def outermost(scope: Scope) -> float:
        if scope.name == scope_name_:
            return scope.duration_us
        return sum(outermost(child) for child in scope.children)

    return sum(outermost(root) for root in roots)


def _policy(name: str, env: gym.Env, seed: int) -> tuple[Callable[[Any], np.ndarray], Callable[[], None]]:
    if name == "baseline":
        controller = PaperController.from_env(env)
        return (lambda obs: controller.predict(obs)[0]), controller.reset
    explorer = RandomExploration(seed=seed)
    return (lambda obs: explorer.predict(obs)[0]), explorer.reset


class _Episodes:
    """A policy's episodes on one env: steps, and resets with the next seed (``explore``) or an end (``baseline``)."""

    def __init__(self, env: gym.Env, policy: str, seed: int) -> None:
        self.env, self.policy, self.seed = env, policy, seed
        self.act, self.reset_policy = _policy(policy, env, seed)
        self.obs, _ = env.reset(seed=seed)
        self.reset_policy()
        self.steps = self.resets = 0
        self.ended_at_s: float | None = None

    def step(self) -> bool:
        """One control step; True if it ended the episode."""
        self.obs, _, terminated, truncated, _ = self.env.step(self.act(self.obs))
        self.steps += 1
        return bool(terminated or truncated)

    def after_end(self, dt: float) -> None:
        """The baseline's one episode is over; the exploring policy starts the next."""
        if self.policy == "baseline":
            self.ended_at_s = self.steps * dt
            return
        self.seed += 1
        self.resets += 1
        self.obs, _ = self.env.reset(seed=self.seed)
        self.reset_policy()


def profile_policy(env_id: str, seed: int, policy: str, env_kwargs: Mapping[str, Any] | None = None,
                   starts_s: Sequence[float] | None = None, window_steps: int = WINDOW_STEPS) -> dict[str, Any]:
    """Run ``policy`` (``baseline`` or ``explore``) from ``reset(seed)``; at each start an unprofiled window, then a
    profiled one, of ``window_steps`` control steps. Resets are outside both the timing and the profile. The
    baseline's one episode ending before a window is reported (``ended_at_s``) and ends the windows."""
    env = gym.make(env_id, tactile_enabled=True, **dict(env_kwargs or {}))
    try:
        base = env.unwrapped
        dt = base.control_dt
        episodes = _Episodes(env, policy, seed)
        physics = PhysicsClock(base.scene)
        clock = time.perf_counter
        windows = []
        for start_s in starts_s or WINDOW_STARTS_S[policy]:
            while episodes.steps < round(start_s / dt) and episodes.ended_at_s is None:
                if episodes.step():
                    episodes.after_end(dt)
            if episodes.ended_at_s is not None:
                break
            step_s, physics_s, substeps, timed_steps = 0.0, 0.0, 0, 0
            while timed_steps < window_steps and episodes.ended_at_s is None:
                physics.restart()
                wall = clock()
                ended = episodes.step()
                step_s += clock() - wall
                physics_s += physics.seconds
                substeps += physics.calls
                timed_steps += 1
                if ended:
                    episodes.after_end(dt)
            events: list[dict[str, Any]] = []
            done = 0
            while done < window_steps and episodes.ended_at_s is None:
                with profile_timings(base.scene.client) as segment:
                    ended = False
                    while done < window_steps and not ended:
                        ended = episodes.step()
                        done += 1
                events.extend(segment)
                if ended:
                    episodes.after_end(dt)
            roots = scope_tree(events)  # built once: a window's trace is about 100 000 events
            stages = read_trace(roots)
            windows.append({
                "start_s": start_s,
                "env_step_ms": 1e3 * step_s / timed_steps,
                "physics_ms_per_control_step": 1e3 * physics_s / timed_steps,
                "substeps_timed": substeps,
                "profiled_steps": done,
                "profiled_substeps": stages.substeps,
                "profiled_step_ms_per_substep": stages.per_substep_ms(stages.step_us),
                "stages_ms_per_substep": {k: stages.per_substep_ms(v) for k, v in sorted(stages.stages_us.items())},
                "cr_ms_per_substep": stages.per_substep_ms(nested_time_us(roots, CR_SCOPE)),
                "collision_ms_per_substep": stages.per_substep_ms(
                    nested_time_us(roots, "btSoftRigidCollisionAlgorithm::processCollision")),
                "cr_solves": len(stages.cr_iterations),
                "cr_iterations_mean": float(np.mean(stages.cr_iterations)) if stages.cr_iterations else 0.0,
                "cr_solves_at_cap": sum(n >= CR_ITERATION_CAP for n in stages.cr_iterations),
                "pad_contact_points": [n for n, _ in pad_contacts(base.scene)],
            })
        return {"env_id": env_id, "seed": seed, "policy": policy, "control_dt_s": dt,
                "substeps_per_control_step": base.scene.physics.substeps, "resets": episodes.resets,
                "ended_at_s": episodes.ended_at_s, "windows": windows}
    finally:
        env.close()


def measure_profile(env_id: str, seed: int, env_kwargs: dict[str, Any] | None = None) -> list[dict[str, Any]]:
    """Both workloads' profile windows of one task."""
    return [profile_policy(env_id, seed, policy, env_kwargs) for policy in ("baseline", "explore")]


def bench_fem(label: str, tasks: Sequence[str], seed: int, env_kwargs: Mapping[str, Any],
              out: Path | None = None) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """``vt-gym bench fem``: each task's profile under one configuration (``label``), merged into the rows of ``out``
    (those of the same label replaced); returns (rows, workload) for the bench file."""
    new = []
    for env_id in tasks:
        for result in measure_profile(env_id, seed, dict(env_kwargs)):
            new.append({"label": label, "env_kwargs": dict(env_kwargs), **result})
            print(format_profile([new[-1]]), file=sys.stderr)
    rows, labels = merge_labelled(new, label, out)
    workload = {"configurations": labels, "window_steps": WINDOW_STEPS,
                "window_starts_s": {k: list(v) for k, v in WINDOW_STARTS_S.items()},
                "policies": {"baseline": "the paper's controller (one episode)",
                             "explore": "RandomExploration, episodes reset with the next seed"},
                "tactile": "on", "cr_iteration_cap": CR_ITERATION_CAP}
    return rows, workload


def format_profile(rows: Sequence[Mapping[str, Any]]) -> str:
    lines = []
    for row in rows:
        s = fem_profile_summary(row)
        head = f"{row['env_id']} {row['policy']} seed {row['seed']}"
        if not s:
            lines.append(f"{head}: no window (episode ended at {row['ended_at_s']} s)")
            continue
        lines.append(
            f"{head}: env.step {s['env_step_ms']:.1f} ms, stepSimulation {s['physics_ms_per_control_step']:.1f} ms "
            f"per control step; profiled substep {s['profiled_step_ms_per_substep']:.3f} ms, CR solve "
            f"{s['cr_ms_per_substep']:.3f} ms ({100 * s['cr_share']:.0f} %, {s['cr_iterations_mean']:.0f} iterations, "
            f"{100 * s['cr_solves_at_cap_share']:.0f} % at the cap), soft-rigid collision "
            f"{s['collision_ms_per_substep']:.3f} ms; contact points per pad {s['pad_contact_points_mean']:.1f}")
    return "\n".join(lines)


def main(argv: list[str]) -> int:
    return run_measurement(argv, __doc__ or "", measure_profile, format_profile)


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
