"""Register one Gymnasium id per task spec in envs/ (``vt_gym/<Name>-v0``) on ``import vt_gym``."""

from __future__ import annotations

import gymnasium as gym

from vt_gym.tasks import load_task, task_files

ENTRY_POINT = "vt_gym.env:TactileManipulationEnv"
# Task kinds with their own env class (same spaces; see the module of each).
ENTRY_POINTS_BY_KIND = {"pick_from_bunch": "vt_gym.bunch_env:PickFromBunchEnv"}


def register_all() -> list[str]:
    """Register every spec in envs/ (idempotent); returns the ids in a stable order."""
    ids = []
    for path in task_files():
        spec = load_task(path)
        if spec.id not in gym.registry:
            gym.register(
                id=spec.id,
                entry_point=ENTRY_POINTS_BY_KIND.get(spec.kind, ENTRY_POINT),
                kwargs={"task": path.stem},
                max_episode_steps=spec.max_episode_steps,
                disable_env_checker=False,
            )
        ids.append(spec.id)
    return ids
