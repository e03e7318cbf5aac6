"""A scripted move of the hand through the physics: straight legs between waypoints at a constant speed, the hand's
orientation turning along each leg (slerp by the fraction of the leg done).

The bunch task uses it for every move between berries that is not the paper's algorithm (vt_gym.environment
.bunch_task), so transit costs simulated time and meets the scene's bodies as a real arm's would; the task turns the
step into the env's action units and the robot's IK follows (or refuses a pose it cannot reach: then the transit does
not arrive and the task reports it).
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import numpy as np

Quaternion = tuple[float, float, float, float]  # (x, y, z, w), PyBullet's order

ARRIVAL_TOLERANCE_M = 0.0005  # a leg ends when the commanded target is within this of its goal ...
SETTLE_STEP_M = 1e-5  # ... and the last one once the target is on it and the hand moves less than this per step
SETTLE_STEPS = 3  # (0.6 mm/s at 60 Hz) for this many steps: at rest, where its compliance puts it (a few mm of sag)
SETTLE_LIMIT_STEPS = 120  # at most 2 s of settling at 60 Hz, or the transit has timed out


def slerp(q0: Sequence[float], q1: Sequence[float], t: float) -> Quaternion:
    """Spherical linear interpolation of unit quaternions (x, y, z, w), the short way round."""
    a, b = np.asarray(q0, dtype=float), np.asarray(q1, dtype=float)
    dot = float(a @ b)
    if dot < 0.0:
        b, dot = -b, -dot
    if dot > 0.9995:  # nearly equal: linear, renormalised
        q = a + t * (b - a)
    else:
        theta = math.acos(dot)
        q = (math.sin((1.0 - t) * theta) * a + math.sin(t * theta) * b) / math.sin(theta)
    q = q / np.linalg.norm(q)
    return (float(q[0]), float(q[1]), float(q[2]), float(q[3]))


@dataclass(frozen=True)
class Waypoint:
    position_m: np.ndarray
    orientation: Quaternion


class Transit:
    """Drive a commanded end-effector target through ``waypoints`` at ``step_m`` per control step.

    ``step(target_m)`` gives the displacement of the target this step and the hand orientation to hold; ``done(
    hand_position_m)`` says when the last waypoint is reached and the hand has settled there.
    """

    def __init__(self, start_m: np.ndarray, start_orientation: Sequence[float], waypoints: Sequence[Waypoint],
                 step_m: float, label: str) -> None:
        if step_m <= 0.0:
            raise ValueError(f"step_m must be > 0, got {step_m}")
        self.label = label
        self.step_m = float(step_m)
        self._legs: list[tuple[np.ndarray, Quaternion, Waypoint]] = []
        position, orientation = np.asarray(start_m, dtype=float).copy(), tuple(float(v) for v in start_orientation)
        for waypoint in waypoints:
            self._legs.append((position, orientation, waypoint))  # type: ignore[arg-type]
            position, orientation = waypoint.position_m, waypoint.orientation
        self._leg = 0
        self._settled = 0
        self._last_hand_m: np.ndarray | None = None
        self.steps = 0
        self.length_m = sum(float(np.linalg.norm(w.position_m - s)) for s, _, w in self._legs)
        self.step_limit = int(math.ceil(self.length_m / self.step_m)) + len(self._legs) + SETTLE_LIMIT_STEPS

    @property
    def goal(self) -> Waypoint:
        return self._legs[-1][2]

    def step(self, target_m: np.ndarray) -> tuple[np.ndarray, Quaternion]:
        """This step's move of the target and the orientation for it."""
        self.steps += 1
        while self._leg < len(self._legs):
            start, start_q, waypoint = self._legs[self._leg]
            delta = waypoint.position_m - target_m
            dist = float(np.linalg.norm(delta))
            if dist > ARRIVAL_TOLERANCE_M or self._leg == len(self._legs) - 1:
                length = float(np.linalg.norm(waypoint.position_m - start))
                move = delta / dist * min(dist, self.step_m) if dist > 1e-12 else np.zeros(3)
                done = 1.0 if length < 1e-12 else min(1.0, 1.0 - (dist - float(np.linalg.norm(move))) / length)
                return move, slerp(start_q, waypoint.orientation, max(0.0, done))
            self._leg += 1
        return np.zeros(3), self.goal.orientation  # pragma: no cover - the last leg always returns above

    def done(self, hand_position_m: np.ndarray, target_m: np.ndarray) -> bool:
        """At the last waypoint: the target on it and the hand at rest for SETTLE_STEPS steps."""
        at_goal = self.at_goal(target_m)
        hand = np.asarray(hand_position_m, dtype=float)
        still = self._last_hand_m is not None and float(np.linalg.norm(hand - self._last_hand_m)) < SETTLE_STEP_M
        self._last_hand_m = hand.copy()
        self._settled = self._settled + 1 if at_goal and still else 0
        return self._settled >= SETTLE_STEPS

    def at_goal(self, target_m: np.ndarray) -> bool:
        """The commanded target is on the last waypoint."""
        return self._leg == len(self._legs) - 1 and float(np.linalg.norm(target_m - self.goal.position_m)) < 1e-9

    @property
    def timed_out(self) -> bool:
        """It has run longer than its legs and the settling allow: the arm did not get there (out of reach, blocked)."""
        return self.steps > self.step_limit


def commanded_poses(start_m: np.ndarray, start_orientation: Sequence[float], waypoints: Sequence[Waypoint],
                    step_m: float) -> Iterator[tuple[np.ndarray, Quaternion]]:
    """The end-effector targets (and orientations) a :class:`Transit` commands, step by step, if the arm follows every
    one, up to the last waypoint: what a plan checks the arm's IK against before the move is made."""
    transit = Transit(start_m, start_orientation, waypoints, step_m, "check")
    target = np.asarray(start_m, dtype=float).copy()
    for _ in range(transit.step_limit):
        move, orientation = transit.step(target)
        target = target + move
        yield target, orientation
        if transit.at_goal(target):
            return
