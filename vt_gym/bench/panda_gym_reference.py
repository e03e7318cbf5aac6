"""panda-gym's ``PandaPickAndPlace-v3`` under random actions, timed as ``vt-gym bench env`` times a task.

The speed target of issue 25 is a ratio measured in one run (these machines differ about 2x): the rigid tasks'
env steps per second under the exploring policy against panda-gym's pick-and-place, the env a user would otherwise
pick, under random actions without images. panda-gym is not a dependency of vt-gym: it runs in a subprocess of
an interpreter that has it (e.g. a scratch venv made with ``python3 -m venv /tmp/pg && /tmp/pg/bin/pip install
panda-gym``), and its steps, resets and wall times come back as JSON.
"""

from __future__ import annotations

import json
import subprocess

from vt_gym.reporting.data import reference_steps_per_s

REFERENCE_ENV_ID = "PandaPickAndPlace-v3"

# Run by the other interpreter: reset(seed), then random actions (the action space seeded), reset when an episode
# ends, env.step and env.reset timed apart, as bench_env does for a vt-gym task.
_SCRIPT = """
import json, sys, time
import gymnasium as gym
import panda_gym
env_id, steps, seed = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
env = gym.make(env_id)
env.reset(seed=seed)
env.action_space.seed(seed)
clock = time.perf_counter
step_s = reset_s = 0.0
resets = 0
for _ in range(steps):
    action = env.action_space.sample()
    t = clock()
    _, _, terminated, truncated, _ = env.step(action)
    step_s += clock() - t
    if terminated or truncated:
        t = clock()
        env.reset()
        reset_s += clock() - t
        resets += 1
env.close()
print(json.dumps({"env_id": env_id, "steps": steps, "step_s": step_s, "reset_s": reset_s, "resets": resets,
                  "panda_gym": getattr(panda_gym, "__version__", None)}))
"""


def bench_panda_gym(python: str, *, steps: int = 1500, seed: int = 0, env_id: str = REFERENCE_ENV_ID) -> dict:
    """Time ``steps`` random-action steps of panda-gym's ``env_id`` in the interpreter ``python``: its steps,
    resets, wall seconds in ``env.step`` and ``env.reset`` and env steps per second (resets included)."""
    if steps < 1:
        raise ValueError(f"steps must be a positive number of env steps, got {steps}")
    try:
        done = subprocess.run([python, "-c", _SCRIPT, env_id, str(steps), str(seed)], capture_output=True,
                              text=True, check=False)
    except OSError as error:
        raise RuntimeError(f"cannot run the panda-gym interpreter {python!r}: {error}") from None
    if done.returncode != 0:
        raise RuntimeError(f"panda-gym reference failed in {python!r} (is panda-gym installed there?):\n"
                           f"{done.stderr.strip()[-2000:]}")
    result = json.loads(done.stdout.strip().splitlines()[-1])
    result["control_steps_per_s"] = result["steps"] / (result["step_s"] + result["reset_s"])
    return result


def add_ratios(rows: list, runs: list[dict]) -> None:
    """Set each bench row's ``ratio_to_panda_gym``, its env steps per second over the reference's in ``runs`` (the
    runs just before and after the rows' task), and that reference speed (``panda_gym_steps_per_s``)."""
    reference = reference_steps_per_s(runs)
    for row in rows:
        row.panda_gym_steps_per_s = reference
        row.ratio_to_panda_gym = row.control_steps_per_s / reference


def format_ratios(rows: list, runs: list[dict]) -> str:
    """A Markdown table of the rows' steps per second against the reference's (issue 25 asks >= 1.5 for the
    rigid tasks under the exploring policy with both DIGITs)."""
    lines = [f"{REFERENCE_ENV_ID} (random actions, no images): "
             + ", ".join(f"{r['control_steps_per_s']:.0f}" for r in runs)
             + " steps/s (runs before, between and after the tasks)",
             "| env id | tactile | policy | env steps/s | panda-gym steps/s | ratio to panda-gym |",
             "|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r.env_id} | {'on' if r.tactile else 'off'} | {r.policy} | {r.control_steps_per_s:.0f} "
                     f"| {r.panda_gym_steps_per_s:.0f} | {r.ratio_to_panda_gym:.2f} |")
    return "\n".join(lines)
