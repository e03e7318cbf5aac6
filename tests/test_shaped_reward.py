"""The opt-in shaping terms of RewardSpec: the contact and grip bonuses are paid once, at their events."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

import vt_gym  # noqa: F401

ENV_ID = "vt_gym/LiftGlass-v0"


def _episode(**kwargs) -> tuple[list[float], list[list[str]]]:
    """Close at full speed for 14 steps (through contact), hold, then lift for 40 steps: rewards and event names."""
    env = gym.make(ENV_ID, tactile_enabled=False, **kwargs)
    try:
        env.reset(seed=2)
        rewards, events = [], []
        for k in range(60):
            action = np.zeros(4, np.float32)
            if k < 11:
                action[3] = -1.0
            elif k >= 20:
                action[2] = 1.0
            _, reward, terminated, truncated, info = env.step(action)
            rewards.append(reward)
            events.append([e["name"] for e in info["events"]])
            if terminated or truncated:
                break
        return rewards, events
    finally:
        env.close()


def test_contact_and_grip_bonuses_are_paid_once_at_their_events():
    plain, events = _episode()
    shaped, shaped_events = _episode(reward_contact_bonus=1.5, reward_grip_bonus=0.25)
    assert events == shaped_events  # the reward changes nothing else
    difference = np.array(shaped) - np.array(plain)
    expected = np.array([1.5 * ("contact" in e) + 0.25 * ("grip" in e) for e in events])
    np.testing.assert_allclose(difference, expected, atol=1e-9)
    assert sum("contact" in e for e in events) == 1 and sum("grip" in e for e in events) == 1
