"""Bullet's own timers and the wall time of a scene's physics steps, for the benches that say where a step goes.

PyBullet's profile logging (``STATE_LOGGING_PROFILE_TIMINGS``) records the ``BT_PROFILE`` scopes of Bullet's source as a
Chrome trace (begin/end events in microseconds), which names the stages of a physics step that Python cannot see.
"""

from __future__ import annotations

import contextlib
import json
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pybullet

from vt_gym.sim.client import quiet_c_stdout

__all__ = ["PhysicsClock", "profile_timings"]


@contextlib.contextmanager
def profile_timings(client: Any) -> Iterator[list[dict[str, Any]]]:
    """Bullet's profile timings while the block runs; the list yielded is filled with the trace's events after it."""
    events: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory(prefix="vt_gym_profile_") as folder:
        path = Path(folder) / "trace.json"
        log = client.startStateLogging(pybullet.STATE_LOGGING_PROFILE_TIMINGS, str(path))
        try:
            yield events
        finally:
            with quiet_c_stdout():  # the server prints how many timings it writes
                client.stopStateLogging(log)
            for trace in sorted(Path(folder).glob("trace.json*")):  # one file per thread: trace.json_0.json
                data = json.loads(trace.read_text())
                events.extend(data["traceEvents"] if isinstance(data, dict) else data)


class PhysicsClock:
    """Wall time and count of a scene's ``stepSimulation`` calls from now on (the scene steps through the bound
    function it keeps in ``_step_simulation``; this wraps it)."""

    def __init__(self, scene: Any) -> None:
        self.seconds = 0.0
        self.calls = 0
        step = scene._step_simulation
        clock = time.perf_counter

        def timed() -> None:
            start = clock()
            step()
            self.seconds += clock() - start
            self.calls += 1

        scene._step_simulation = timed

    def restart(self) -> None:
        self.seconds, self.calls = 0.0, 0
