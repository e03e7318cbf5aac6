"""One PyBullet DIRECT client per env, never the global module state, so many envs can live in one process."""

from __future__ import annotations

from dataclasses import dataclass

import pybullet
import pybullet_data
from pybullet_utils.bullet_client import BulletClient

from vt_gym.bullet import bound  # noqa: F401 - re-exported: the sim modules bind their hot calls with it
from vt_gym.params import check_range
from vt_gym.sim.quiet import quiet_c_stdout


@dataclass(frozen=True)
class PhysicsConfig:
    """Time stepping of the world.

    time_step_s: physics step; the control step is ``substeps * time_step_s`` (dm_control's rule: an integer
    multiple, checked where the env is built).
    deformable: use PyBullet's deformable world (FEM soft bodies); slower, so only soft tasks ask for it.
    solver_iterations: Bullet's constraint solver iterations; 30 (PyBullet uses 50) keeps the grasps stable for
        less cost: contacts with the 9-joint arm dominate the step time.
    """

    time_step_s: float = 1.0 / 240.0
    substeps: int = 4
    deformable: bool = False
    gravity_m_s2: float = -9.81
    solver_iterations: int = 30

    def __post_init__(self) -> None:
        # Whole numbers may arrive as floats (TOML, JSON, a CLI --set): 15.0 is taken as 15, 2.5 is refused.
        check_range("time_step_s", self.time_step_s, 1e-5, 0.02)
        for name in ("substeps", "solver_iterations"):
            object.__setattr__(self, name, int(check_range(name, getattr(self, name), 1, 1000, integer=True)))
        check_range("gravity_m_s2", self.gravity_m_s2, -100.0, 100.0)
        if not isinstance(self.deformable, bool):
            raise ValueError(f"deformable must be true or false, got {self.deformable!r}")


def make_client(physics: PhysicsConfig) -> BulletClient:
    """A fresh headless world with gravity, a ground plane and the configured stepping."""
    with quiet_c_stdout():  # PyBullet prints "argv[0]=" on every connect
        client = BulletClient(connection_mode=pybullet.DIRECT)
    build_world(client, physics)
    return client


def build_world(client: BulletClient, physics: PhysicsConfig) -> int:
    """Reset ``client`` to an empty world with a ground plane; returns the plane's body id.

    A soft body cannot be restored by saveState/restoreState, so every reset rebuilds the scene from here.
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
