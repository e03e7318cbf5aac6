"""How a grip builds up: the paper's controller on one task, with each pad's contact points and force at every
tightening (``python -m vt_gym.bench.grip_trace``).

The compression Table I reports is the fingers' travel after the touch, and the physics' pad gives through Bullet's
spring per contact point: this trace shows, per tightening, how many contact points each pad has, the normal force
they carry and the measured width against the controller's width target (docs/gel.md uses it for the rough
connector). On an FEM fruit each line also gives how far the fruit has turned about its stem axis since the first
step: a mesh pinched at a node snaps about the hinge its two stem anchors make (docs/notes/fruit-model.md).

Usage: ``python -m vt_gym.bench.grip_trace TASK SEED [KEY=VALUE ...]`` (env kwargs, as ``vt-gym evaluate --set``);
one line per tightening and every 10 s of simulated time, then the episode's outcome.
"""

from __future__ import annotations

import sys
from typing import Any

import gymnasium as gym
import numpy as np

import vt_gym  # noqa: F401 - registers the env ids
from vt_gym.bench.task_args import task_seed_kwargs
from vt_gym.evaluation.rollout import Recorder, Rollout
from vt_gym.policies import PaperController

PERIOD_S = 10.0


def pad_contacts(scene: Any) -> list[tuple[int, float]]:
    """Per pad (left, right): its contact points and their total normal force (N) at the last physics substep."""
    hand = scene.robot.body_id
    rows = []
    for pad in scene.pad_links():
        points = scene.client.getContactPoints(bodyA=hand, linkIndexA=pad)
        rows.append((len(points), sum(p[9] for p in points)))
    return rows


def turn_about_axis_deg(rest_m: np.ndarray, nodes_m: np.ndarray, axis: np.ndarray) -> float:
    """The rotation (degrees, right-handed about ``axis``) that best maps the rest nodes onto ``nodes_m`` about their
    centroids, from the nodes' components across the axis (the 2-D Procrustes angle)."""
    a = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    before, after = rest_m - rest_m.mean(axis=0), nodes_m - nodes_m.mean(axis=0)
    before, after = before - np.outer(before @ a, a), after - np.outer(after @ a, a)
    sine = float(np.sum(np.cross(before, after) @ a))
    cosine = float(np.sum(before * after))
    return float(np.degrees(np.arctan2(sine, cosine)))


class GripTrace(Recorder):
    """Prints one line per closing or tightening, at the step its width target stops falling (the controller lowers
    it at the closing speed, a little every step), and every ``PERIOD_S``: time, width, target, per pad (contact
    points, N)."""

    def __init__(self, env: gym.Env) -> None:
        self.env = env.unwrapped
        self.steps = 0
        self.target_m: float | None = None
        self.falling = False  # the width target fell at the last step
        self.rest_nodes_m: np.ndarray | None = None  # an FEM fruit's nodes at the first step

    def _turn(self) -> str:
        """An FEM fruit's turn about its stem axis since the first step, or nothing for a rigid object."""
        if self.rest_nodes_m is None:
            return ""
        obj = self.env.scene.object
        return f"  turn about stem {turn_about_axis_deg(self.rest_nodes_m, obj.nodes_m(), obj.stem_direction):5.1f} deg"

    def after_step(self, obs: Any, reward: float, terminated: bool, truncated: bool, info: dict[str, Any]) -> None:
        self.steps += 1
        width, target = float(obs["gripper_width"][0]), float(obs["gripper_width_target"][0])
        falling = self.target_m is not None and target < self.target_m
        tightened, self.falling = self.falling and not falling, falling
        obj = self.env.scene.object
        if self.steps == 1 and hasattr(obj, "nodes_m") and hasattr(obj, "stem_direction"):  # an FEM fruit
            self.rest_nodes_m = obj.nodes_m()
        period = round(PERIOD_S / self.env.control_dt)
        if tightened or self.steps % period == 0 or terminated or truncated:
            pads = "  ".join(f"{n:3d} points {f:6.2f} N" for n, f in pad_contacts(self.env.scene))
            ended = "  (closing ended)" if tightened else ""
            print(f"t {self.steps * self.env.control_dt:7.2f} s  width {width * 1e3:6.3f} mm  target "
                  f"{target * 1e3:6.3f} mm  left/right: {pads}{self._turn()}{ended}")
        self.target_m = target


def main(argv: list[str]) -> int:
    args = task_seed_kwargs(argv)
    if args is None:
        print(__doc__)
        return 2
    env_id, seed, env_kwargs = args
    env = gym.make(env_id, **env_kwargs)
    try:
        trace = GripTrace(env)
        rollout = Rollout(env, PaperController.from_env(env), recorders=[trace])
        summary = rollout.episode(seed)
        print(f"{env_id} seed {seed}: {summary.steps} steps, success {summary.info.get('success')}")
    finally:
        env.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
