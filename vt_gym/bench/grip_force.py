"""``python -m vt_gym.bench.grip_force TASK SEED [KEY=VALUE ...]``: how hard the gripper can squeeze the task's object.

From the pre-grasp pose the gripper closes at a fifth of its full speed and keeps narrowing its command: under a
``move`` until the command reaches the end of the stroke, under a ``grasp`` until the force it asks for reaches the
hand's limit (or after 10 s). Then it holds for 1 s. The grip is each finger's normal force on the object averaged over
the last 0.5 s; the object still counts as held if both pads touch and press with at least 0.5 N. This is issue 26's
"grip force reachable" figure, e.g. ``UnplugRoughConnector 0 gripper_command=grasp`` against ``UnplugRoughConnector 0``.
``vt-gym bench grip`` measures several tasks under one configuration into a bench file (benchmarks/grip.json,
docs/robot.md's table).
"""

from __future__ import annotations

import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from vt_gym.bench.grip_trace import pad_contacts
from vt_gym.bench.labelled import merge_labelled
from vt_gym.bench.task_args import run_measurement
from vt_gym.reporting.grip_tables import overlaps_mm

CLOSING_ACTION = -0.2  # a fifth of the hand's 50 mm/s: 10 mm/s, fast but without an impact
CLOSING_LIMIT_S = 10.0
HOLD_S, AVERAGE_S = 1.0, 0.5
HELD_FORCE_N = 0.5  # both fingers still press on the object with at least this much at the end


def _closing_done(info: dict[str, Any], grasp_mode: bool, max_force_n: float) -> bool:
    if grasp_mode:
        return info["gripper_grasp_force_n"] >= max_force_n
    return info["gripper_width_target_m"] <= 0.0


def pad_overlaps_m(scene: Any) -> list[float | None]:
    """Per pad (left, right): the mean penetration of its contact points with the grasped object (m) at the last
    physics substep, None where it touches nothing. With the pad force it gives the pad's effective stiffness."""
    hand, body = scene.robot.body_id, scene.object.grasped_body()
    out: list[float | None] = []
    for pad in scene.pad_links():
        depths = [-p[8] for p in scene.client.getContactPoints(bodyA=hand, bodyB=body, linkIndexA=pad)]
        out.append(float(np.mean(depths)) if depths else None)
    return out


def _end_cause(info: dict[str, Any], truncated: bool) -> str:
    for cause in ("unstable", "damaged", "dropped", "success"):
        if info.get(cause):
            return cause
    return "truncated" if truncated else "terminated"


def measure_grip(env_id: str, seed: int, env_kwargs: dict[str, Any]) -> dict[str, Any]:
    """Close, squeeze to the limit, hold; the grip per finger (N), the width, and whether the object is held."""
    env = gym.make(env_id, **{"tactile_enabled": False, **env_kwargs})
    try:
        _, info = env.reset(seed=seed)
        u = env.unwrapped
        dt = u.control_dt
        params = u.scene.robot.params
        grasp_mode, max_force_n = params.gripper_command == "grasp", params.max_finger_force_n
        ended, steps = "", 0
        close = np.array([0.0, 0.0, 0.0, CLOSING_ACTION], np.float32)
        while not _closing_done(info, grasp_mode, max_force_n) and steps * dt < CLOSING_LIMIT_S:
            _, _, terminated, truncated, info = env.step(close)
            steps += 1
            if terminated or truncated:
                ended = _end_cause(info, truncated)
                break
        forces = []
        hold_steps = int(round(HOLD_S / dt))
        for step in range(hold_steps if not ended else 0):
            _, _, terminated, truncated, info = env.step(np.zeros(4, np.float32))
            if step >= hold_steps - int(round(AVERAGE_S / dt)):
                forces.append(info["finger_normal_forces_n"])
            if terminated or truncated:
                ended = _end_cause(info, truncated)
                break
        grip = np.mean(forces, axis=0) if forces else np.zeros(2)
        points = [n for n, _ in pad_contacts(u.scene)]
        overlaps = pad_overlaps_m(u.scene)
        return {
            "env_id": env_id, "seed": seed, "env_kwargs": env_kwargs, "closing_s": steps * dt,
            "grip_n": [float(g) for g in grip], "grasp_force_n": float(info["gripper_grasp_force_n"]),
            "width_m": float(info["gripper_width_m"]), "width_command_m": float(info["gripper_width_target_m"]),
            "held": bool(len(forces) and grip.min() > HELD_FORCE_N and min(points) > 0),
            "pad_contact_points": points, "pad_overlap_m": overlaps, "damaged": bool(info["damaged"]),
            "ended": ended,
        }
    finally:
        env.close()


def bench_grip(label: str, tasks: Sequence[str], seed: int, env_kwargs: Mapping[str, Any],
               out: Path | None = None) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """``vt-gym bench grip``: each task's grip under one configuration (``label``), merged into the rows of ``out``
    (those of the same label replaced); returns (rows, workload) for the bench file."""
    new = []
    for env_id in tasks:
        new.append({"label": label, **measure_grip(env_id, seed, dict(env_kwargs))})
        print(format_grip(new[-1]), file=sys.stderr)
    rows, labels = merge_labelled(new, label, out)
    workload = {"configurations": labels, "closing_action": CLOSING_ACTION, "closing_limit_s": CLOSING_LIMIT_S,
                "hold_s": HOLD_S, "average_s": AVERAGE_S, "held_force_n": HELD_FORCE_N}
    return rows, workload


def format_grip(result: dict[str, Any]) -> str:
    left, right = result["grip_n"]
    ratio = max(left, right) / min(left, right) if min(left, right) > 0 else float("inf")
    kwargs = " ".join(f"{k}={v}" for k, v in result["env_kwargs"].items()) or "(defaults)"
    return (f"{result['env_id']} seed {result['seed']} {kwargs}: grip {left:.1f} / {right:.1f} N (fingers x{ratio:.2f} "
            f"apart), grasp force {result['grasp_force_n']:.1f} N, width {1e3 * result['width_m']:.2f} mm "
            f"(command {1e3 * result['width_command_m']:.2f} mm) after {result['closing_s']:.1f} s of closing; "
            f"contact points {result['pad_contact_points']}, mean overlap {overlaps_mm(result['pad_overlap_m'])} mm; "
            + ("held" if result["held"] else "NOT held") + (", damaged" if result["damaged"] else "")
            + (f", episode ended ({result['ended']})" if result["ended"] else ""))


def main(argv: list[str]) -> int:
    return run_measurement(argv, __doc__ or "", measure_grip, format_grip)


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
