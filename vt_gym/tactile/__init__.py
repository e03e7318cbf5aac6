"""Simulated DIGIT vision-based tactile sensor: contact geometry (PyBullet) kept apart from the optics."""

from vt_gym.tactile.config import DigitConfig
from vt_gym.tactile.sensor import DigitSensor, TactileFrame

__all__ = ["DigitConfig", "DigitSensor", "TactileFrame"]
