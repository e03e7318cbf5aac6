"""How a runner tells a policy about the task's subtasks (the same for the evaluation, the bench and users' loops)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any


def notify_subtask_start(policy: Any, info: Mapping[str, Any]) -> None:
    """Call ``policy.restart(motion_direction=...)`` for each ``subtask_start`` event in ``info``, if it has one.

    A policy without ``restart`` (an SB3 model) reads the same events from ``info`` or ignores them.
    """
    restart = getattr(policy, "restart", None)
    if restart is None:
        return
    for event in info.get("events", ()):
        if event["name"] == "subtask_start":
            restart(motion_direction=info.get("motion_direction"))
