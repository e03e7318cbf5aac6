"""The command line of the one-task bench scripts: ``TASK SEED [KEY=VALUE ...]``."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from vt_gym.evaluation.selection import normalize_env_id
from vt_gym.validation.assignments import parse_assignments


def task_seed_kwargs(argv: list[str]) -> tuple[str, int, dict[str, Any]] | None:
    """(env id, seed, env kwargs) of ``TASK SEED [KEY=VALUE ...]`` (TASK an env id or a short name such as
    ``DetachTomato``); None without the two positional arguments (the caller prints its usage). An unknown task is a
    ValueError listing the registered ids; a malformed assignment exits with its message."""
    if len(argv) < 2:
        return None
    return normalize_env_id(argv[0]), int(argv[1]), parse_assignments(argv[2:], "KEY=VALUE")


def run_measurement(argv: list[str], usage: str, measure: Callable[..., Any], report: Callable[[Any], str]) -> int:
    """The ``main`` of a one-task script that measures and prints: ``report(measure(env_id, seed, kwargs))``, or the
    ``usage`` (its docstring) and exit status 2 without ``TASK SEED``."""
    args = task_seed_kwargs(argv)
    if args is None:
        print(usage)
        return 2
    print(report(measure(*args)))
    return 0
