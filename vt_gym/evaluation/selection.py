"""Which tasks to run and with which env kwargs, checked in the parent before any worker starts.

Accepts ``vt_gym/LiftEgg-v0``, ``LiftEgg-v0`` or ``LiftEgg``. Ids from the default list (Table I and the grape
bunch) that are not registered yet are skipped with a warning; an id the user named explicitly must exist.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym

from vt_gym.evaluation.paper import DEFAULT_ENV_IDS

GYM_MAKE_KWARGS = ("max_episode_steps",)  # handled by gym.make itself, not by the env
# gym.make kwargs that are not task spec parameters: gym.make's own and the env's options (domain randomisation)
NON_SPEC_KWARGS = (*GYM_MAKE_KWARGS, "randomize")


def task_spec_of(env_id: str) -> Any:
    """The TaskSpec (``envs/<task>.toml``, no overrides) a registered vt-gym id is made from."""
    from vt_gym.specs.task_spec import load_task

    return load_task(gym.spec(env_id).kwargs["task"])


def short_name(env_id: str) -> str:
    """``vt_gym/LiftEgg-v0`` -> ``LiftEgg``: the name tables, plots and file names use."""
    return env_id.split("/")[-1].removesuffix("-v0")


def registered_ids() -> list[str]:
    import vt_gym

    return list(vt_gym.ENV_IDS)


def normalize_env_id(name: str) -> str:
    """The full id for a short name; raises ValueError listing the registered ids if there is none."""
    ids = registered_ids()
    candidates = [name, f"vt_gym/{name}", f"vt_gym/{name}-v0"]
    for c in candidates:
        if c in ids:
            return c
    raise ValueError(f"unknown task {name!r}; registered tasks: {ids}")


def select_env_ids(env_ids: Sequence[str] | None) -> tuple[list[str], list[str]]:
    """(ids to run, default ids skipped because they are not registered yet)."""
    if env_ids is None:
        ids = registered_ids()
        run = [i for i in DEFAULT_ENV_IDS if i in ids]
        skipped = [i for i in DEFAULT_ENV_IDS if i not in ids]
        if skipped:
            warnings.warn(f"skipping default task(s) not registered in this build: {skipped}", stacklevel=3)
        if not run:
            raise ValueError(f"none of the default tasks {list(DEFAULT_ENV_IDS)} is registered")
        return run, skipped
    if isinstance(env_ids, str):
        env_ids = [env_ids]
    if not env_ids:
        raise ValueError(f"env_ids is empty; registered tasks: {registered_ids()}")
    out: list[str] = []
    for name in env_ids:
        full = normalize_env_id(name)
        if full not in out:
            out.append(full)
    return out, []


def check_env_kwargs(env_id: str, env_kwargs: Mapping[str, Any]) -> None:
    """Raise the env's own error (naming the key and the allowed names) now rather than in every worker."""
    from vt_gym.specs.task_spec import load_task

    task_kwargs = {k: v for k, v in env_kwargs.items() if k not in NON_SPEC_KWARGS}
    steps = env_kwargs.get("max_episode_steps")
    if steps is not None and (not isinstance(steps, int) or isinstance(steps, bool) or steps < 1):
        raise ValueError(f"max_episode_steps must be a positive integer, got {steps!r}")
    spec = gym.spec(env_id)
    task = (spec.kwargs or {}).get("task")
    if task is None:  # not one of ours: let gym.make validate in the worker
        return
    try:
        spec = load_task(task).with_overrides(**task_kwargs)
    except TypeError as exc:  # unknown key: add the gym.make-level names to the allowed list
        raise ValueError(f"{exc}; or one of {list(NON_SPEC_KWARGS)}") from None
    from vt_gym.environment.randomization import Randomization

    try:
        Randomization.create(spec, env_kwargs.get("randomize"))
    except TypeError as exc:
        raise ValueError(str(exc)) from None
