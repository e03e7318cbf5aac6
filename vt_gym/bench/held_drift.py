"""How fast a fruit off its stem creeps in the grip: held still, then carried (``python -m vt_gym.bench.held_drift``).

Issue 26 asks that a held fruit stay where it is relative to the hand (<= 0.02 mm/s, still and carried at 1 mm/s).
The paper's controller grips the fruit and pulls until the pedicel lets go; from that step on the hand holds its
pose and its width target for ``hold_s``, then carries the fruit straight up at 1 mm/s for ``carry_s``. The fruit's
position is the centroid of its FEM nodes in the hand's frame (TCP origin, hand axes: y the fingers' closing
direction, z towards the fingertips, so a negative z drift is a creep towards the palm); each phase's drift is the
least-squares slope of that position over the phase, so a steady creep reads as its speed and a settling jolt at the
phase's start weighs little. The episode's success distance is raised so that the carry does not end it.

Usage: ``python -m vt_gym.bench.held_drift TASK SEED [KEY=VALUE ...]`` (env kwargs, as ``vt-gym evaluate --set``).
``vt-gym bench drift`` measures the three fruits under one configuration into a bench file (benchmarks/drift.json,
one labelled configuration beside the others; docs/limits.md shows it).
"""

from __future__ import annotations

import math
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import vt_gym  # noqa: F401 - registers the env ids
from vt_gym.bench.grip_trace import pad_contacts
from vt_gym.bench.labelled import merge_labelled
from vt_gym.bench.task_args import run_measurement
from vt_gym.policies import PaperController

HOLD_S = 10.0
CARRY_S = 10.0
CARRY_SPEED_M_S = 0.001  # the paper's manipulation speed (paper Sec. IV: the tasks move at 1 mm/s)
PULL_HORIZON_S = 150.0  # the detach tasks' own horizon: a fruit still on its stem by then is reported as such
# success_distance_m while measuring: far beyond where the carry takes the fruit (CARRY_S at 1 mm/s is 1 cm)
FAR_M = 1.0
FRUIT_TASKS = ("vt_gym/DetachTomato-v0", "vt_gym/DetachWhiteGrape-v0", "vt_gym/DetachBlackGrape-v0")


def _hand_frame(env: Any) -> tuple[np.ndarray, np.ndarray]:
    """(TCP position, rotation hand -> world) now."""
    robot = env.scene.robot
    client = env.scene.client
    _, orientation = client.getBasePositionAndOrientation(robot.body_id)
    rotation = np.array(client.getMatrixFromQuaternion(orientation)).reshape(3, 3)
    return robot.ee_position_m(), rotation


def fruit_in_hand_m(env: Any) -> np.ndarray:
    """The fruit's node centroid in the hand's frame (m)."""
    tcp, rotation = _hand_frame(env)
    return rotation.T @ (env.scene.object.nodes_m().mean(axis=0) - tcp)


def drift_m_s(times_s: list[float], positions_m: list[np.ndarray]) -> np.ndarray:
    """Least-squares slope (m/s) of each coordinate over the phase; NaN with fewer than two samples."""
    if len(times_s) < 2:
        return np.full(3, math.nan)
    t = np.asarray(times_s) - times_s[0]
    p = np.asarray(positions_m)
    design = np.stack([t, np.ones_like(t)], axis=1)
    slope, *_ = np.linalg.lstsq(design, p, rcond=None)
    return slope[0]


def measure_drift(env_id: str, seed: int, env_kwargs: dict[str, Any] | None = None, *, hold_s: float = HOLD_S,
                  carry_s: float = CARRY_S) -> dict[str, Any]:
    """Grip, pull until detached, hold, carry: each phase's drift in the hand's frame, and the pads' contact
    points when the hold starts."""
    kwargs = {"success_distance_m": FAR_M, **(env_kwargs or {})}
    env = gym.make(env_id, **kwargs)
    try:
        base = env.unwrapped
        dt = base.control_dt
        controller = PaperController.from_env(env)
        obs, info = env.reset(seed=seed)
        steps = 0
        while not info["object"].get("detached"):
            action, _ = controller.predict(obs)
            obs, _, terminated, truncated, info = env.step(action)
            steps += 1
            if terminated or truncated or steps * dt >= PULL_HORIZON_S:
                return {"env_id": env_id, "seed": seed, "detached": False, "pull_s": steps * dt,
                        "end": info.get("damage_cause") or ("unstable" if info.get("unstable") else "horizon")}
        points = [n for n, _ in pad_contacts(base.scene)]
        result: dict[str, Any] = {"env_id": env_id, "seed": seed, "detached": True, "pull_s": steps * dt,
                                  "pad_contact_points": points, "phases": {}}
        lift = CARRY_SPEED_M_S * dt / base.max_ee_step_m
        for name, duration, action in (("still", hold_s, (0.0, 0.0, 0.0, 0.0)),
                                       ("carried", carry_s, (0.0, 0.0, lift, 0.0))):
            times, positions = [], []
            for k in range(round(duration / dt)):
                obs, _, terminated, truncated, info = env.step(np.array(action, dtype=np.float32))
                times.append(k * dt)
                positions.append(fruit_in_hand_m(base))
                if terminated or truncated:
                    break
            rate = drift_m_s(times, positions)
            result["phases"][name] = {"seconds": len(times) * dt, "drift_m_s": rate.tolist(),
                                      "speed_m_s": float(np.linalg.norm(rate)),
                                      "ended": bool(terminated or truncated), "held": bool(info["object"].get("held"))}
            if terminated or truncated:
                break
        return result
    finally:
        env.close()


def bench_drift(label: str, tasks: Sequence[str], seed: int, env_kwargs: Mapping[str, Any],
                out: Path | None = None) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """``vt-gym bench drift``: each task's held drift under one configuration (``label``), merged into the rows of
    ``out`` (those of the same label replaced); returns (rows, workload) for the bench file."""
    new = []
    for env_id in tasks:
        new.append({"label": label, "env_kwargs": dict(env_kwargs), **measure_drift(env_id, seed, dict(env_kwargs))})
        print(format_drift(new[-1]), file=sys.stderr)
    rows, labels = merge_labelled(new, label, out)
    workload = {"configurations": labels, "hold_s": HOLD_S, "carry_s": CARRY_S, "carry_speed_m_s": CARRY_SPEED_M_S,
                "policy": "the paper's controller until the fruit is detached"}
    return rows, workload


def format_drift(result: dict[str, Any]) -> str:
    head = f"{result['env_id']} seed {result['seed']}:"
    if not result["detached"]:
        return f"{head} not detached after {result['pull_s']:.1f} s ({result['end']})"
    lines = [f"{head} detached after {result['pull_s']:.1f} s, contact points per pad {result['pad_contact_points']}"]
    for name, phase in result["phases"].items():
        x, y, z = (1e3 * v for v in phase["drift_m_s"])
        lines.append(f"  {name:8s} {phase['seconds']:5.1f} s: drift {1e3 * phase['speed_m_s']:.3f} mm/s "
                     f"(hand x {x:+.3f}, y {y:+.3f}, z {z:+.3f})" + ("" if phase["held"] else ", dropped")
                     + (", episode ended" if phase["ended"] else ""))
    return "\n".join(lines)


def main(argv: list[str]) -> int:
    return run_measurement(argv, __doc__ or "", measure_drift, format_drift)


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
