"""PyBullet functions bound to one client once, for the hot loops.

``BulletClient`` resolves every attribute anew (with ``inspect``) and wraps it: a few microseconds per call, a
third of a control step when a step makes dozens of calls. These helpers bind the plain module function to the
client's id instead. They are the same functions: nothing about the simulation changes.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import pybullet
from pybullet_utils.bullet_client import BulletClient


def bound(client: BulletClient, name: str) -> Callable[..., Any]:
    """``client.<name>`` resolved once."""
    return functools.partial(getattr(pybullet, name), physicsClientId=client._client)


class BoundClient:
    """``client``'s PyBullet functions, each bound on first use and then a plain attribute."""

    def __init__(self, client: BulletClient):
        self._client_id = client._client

    def __getattr__(self, name: str) -> Any:
        value = getattr(pybullet, name)
        if callable(value):
            value = functools.partial(value, physicsClientId=self._client_id)
        setattr(self, name, value)
        return value
