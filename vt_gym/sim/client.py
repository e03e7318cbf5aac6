"""The one way in to PyBullet: every PyBullet client vt-gym makes comes from here (``direct_client``), one DIRECT
client per env (never the global module state, so many envs live in one process), with its world, its stepping
config, its public id (``client_id``) and its functions bound once for the hot loops.

Only vt_gym.sim and the DIGIT's geometry layer (vt_gym.tactile.geometry, vt_gym.tactile.depth) import pybullet; the
rest of the package takes the client type, ``BulletClient``, from here (the import-linter contracts in pyproject.toml).

``BulletClient`` resolves every attribute anew (with ``inspect``) and wraps it: a few microseconds per call, a
third of a control step when a step makes dozens of calls. ``bound``/``BoundClient`` bind the plain module function
to the client's id instead; they are the same functions, nothing about the simulation changes.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import os
import sys
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import pybullet
import pybullet_data
from pybullet_utils.bullet_client import BulletClient

from vt_gym.validation.params import Params, boolean, integer, number

__all__ = ["BoundClient", "BulletClient", "PhysicsConfig", "bound", "build_world", "client_id", "direct_client",
           "make_client", "quiet_c_stdout"]


@dataclass(frozen=True)
class PhysicsConfig(Params):
    """Time stepping of the world.

    time_step_s: physics step; the control step is ``substeps * time_step_s`` (dm_control's rule: an integer
    multiple, checked where the env is built).
    deformable: use PyBullet's deformable world (FEM soft bodies); slower, so only soft tasks ask for it.
    solver_iterations: Bullet's constraint solver iterations; 30 (PyBullet uses 50), chosen for speed when the arm
        was in the contact solve. Under a firm squeeze 30 do not converge: the two pads' overlaps of a plug differ
        several-fold at equal force, and a grasp past 15-40 N pushes the rough plug out of the fingers; 200 hold it
        at the hand's 70 N with the fingers within 1 % (``python -m vt_gym.bench.grip_force UnplugRoughConnector 0
        gripper_command=grasp solver_iterations=200``; docs/robot.md), for up to a third more step time on a
        rigid task (docs/performance.md).
    """

    time_step_s: float = number(1.0 / 240.0, 1e-5, 0.02)
    substeps: int = integer(4, 1, 1000)
    deformable: bool = boolean(False)
    gravity_m_s2: float = number(-9.81, -100.0, 100.0)
    solver_iterations: int = integer(30, 1, 1000)


def direct_client() -> BulletClient:
    """A new headless (DIRECT) PyBullet client with an empty world."""
    with quiet_c_stdout():  # PyBullet prints "argv[0]=" on every connect
        return BulletClient(connection_mode=pybullet.DIRECT)


def make_client(physics: PhysicsConfig) -> BulletClient:
    """A fresh headless world with gravity, a ground plane and the configured stepping."""
    client = direct_client()
    build_world(client, physics)
    return client


def client_id(client: BulletClient) -> int:
    """The PyBullet id of ``client``'s connection (``physicsClientId`` of the module functions).

    Read from what BulletClient documents it does, "inject the client id into Bullet functions": every function it
    hands out is bound to the id, so no private field of it is read.
    """
    return client.getConnectionInfo.keywords["physicsClientId"]


def build_world(client: BulletClient, physics: PhysicsConfig) -> int:
    """Reset ``client`` to an empty world with a ground plane; returns the plane's body id.

    An env does this once, at its first reset: later resets keep the world and its robot (vt_gym.sim.scene).
    """
    if physics.deformable:
        client.resetSimulation(pybullet.RESET_USE_DEFORMABLE_WORLD)
    else:
        client.resetSimulation()
    client.setAdditionalSearchPath(pybullet_data.getDataPath())
    client.setPhysicsEngineParameter(
        fixedTimeStep=physics.time_step_s,
        numSubSteps=1,
        numSolverIterations=physics.solver_iterations,
        deterministicOverlappingPairs=1,
    )
    client.setGravity(0.0, 0.0, physics.gravity_m_s2)
    return client.loadURDF("plane.urdf", useFixedBase=True)


def bound(client: BulletClient, name: str) -> Callable[..., Any]:
    """``client.<name>`` resolved once."""
    return functools.partial(getattr(pybullet, name), physicsClientId=client_id(client))


class BoundClient:
    """``client``'s PyBullet functions, each bound on first use and then a plain attribute."""

    def __init__(self, client: BulletClient):
        self._client_id = client_id(client)

    def __getattr__(self, name: str) -> Any:
        value = getattr(pybullet, name)
        if callable(value):
            value = functools.partial(value, physicsClientId=self._client_id)
        setattr(self, name, value)
        return value


@contextlib.contextmanager
def quiet_c_stdout() -> Iterator[None]:
    """Point file descriptor 1 at /dev/null for the duration (Python's own sys.stdout is flushed first)."""
    fd = 1
    try:
        sys.stdout.flush()
        saved = os.dup(fd)
    except (AttributeError, OSError, ValueError):
        yield
        return
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), fd)
            yield
    finally:
        with contextlib.suppress(OSError, AttributeError):
            ctypes.CDLL(None).fflush(None)  # C stdio buffers the text; flush it while fd 1 still goes nowhere
        os.dup2(saved, fd)
        os.close(saved)
