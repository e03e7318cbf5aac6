"""The DIGIT frames of short seeded exploring episodes on the rigid tasks stay bit-identical to the committed ones.

The exploring policy (random motion, the gripper closing at full speed, episodes that end and reset) drives each
rigid task with both DIGITs at their default 320x240; every frame's RGB image, depth image, contact flag and
touching bodies go into one SHA-256 per task and gel model. The per-point expectations were computed by the code
before the frame path was optimised (commit a6cb35d), the elastic layer's (the default since it became one) by the
code that made it the default, so a speed-up that changes any bit of any frame fails here.
"""

from __future__ import annotations

import hashlib
import sys

import gymnasium as gym
import pytest
from support import RIGID_IDS, bit_identical_here

import vt_gym  # noqa: F401
from vt_gym.evaluation.rollout import Recorder, Rollout
from vt_gym.policies import RandomExploration

STEPS = 90  # 1.5 s of control at 60 Hz: the glass and the egg end and reset within it, the plugs are pressed

EXPECTED_SHA256 = {"elastic_layer": {
    "vt_gym/UnplugRoughConnector-v0": "1b343207e0e13718101eaa6fcdf45cf9a947d7b3c9c9b19de03a856bf0dea10d",
    "vt_gym/UnplugSmoothConnector-v0": "e88d11cf403c215519abf55296111c251a7b1c8c5e4d30bea6f4384745c5e32d",
    "vt_gym/LiftEgg-v0": "9c3b44165826b533d322a39166cecf07ca7f67273b51ef37255085e4dc6285fb",
    "vt_gym/LiftGlass-v0": "6dedeb3a69b97561d416a34bc8eaab79ec0b985b3ddee0e4ba5b4a1de9d0c098",
}, "per_point_spring": {
    "vt_gym/UnplugRoughConnector-v0": "5245b10575134c9f9aa9f494e75c4a51284e15601fbe53ce40465fcd14070252",
    "vt_gym/UnplugSmoothConnector-v0": "a69c840dfa16668934ce22f61fcd6191c8ae9b898d19c2b88f7d126febae87d2",
    "vt_gym/LiftEgg-v0": "b0acadeb98ce9d692e0db1fe66654c9ed1f907ad1c3caed014f067f62477217c",
    "vt_gym/LiftGlass-v0": "2ec56b1a057af7f3dfd3850357fef49d5f529c0d31892348005842138f5fc3d5",
}}


class _FrameDigest(Recorder):
    def __init__(self, env: gym.Env) -> None:
        self.env = env.unwrapped  # its sensors are looked up each time (a reset may build them anew)
        self.digest = hashlib.sha256()

    def _add(self) -> None:
        for sensor in self.env.sensors:
            frame = sensor.last_frame
            self.digest.update(frame.rgb.tobytes())
            self.digest.update(frame.depth.tobytes())
            self.digest.update(repr((frame.contact, frame.bodies)).encode())

    def after_reset(self, obs, info) -> None:
        self._add()

    def after_step(self, obs, reward, terminated, truncated, info) -> None:
        self._add()


def explore_frames_sha256(env_id: str, gel_model: str, steps: int = STEPS, seed: int = 0) -> str:
    """SHA-256 of every DIGIT frame of ``steps`` exploring steps from ``reset(seed)``, resets included."""
    env = gym.make(env_id, gel_model=gel_model)
    try:
        rollout = Rollout(env, RandomExploration(seed=seed))
        recorder = _FrameDigest(env)
        rollout.recorders = [recorder]
        rollout.reset(seed)
        rollout.run_steps(steps)
        return recorder.digest.hexdigest()
    finally:
        env.close()


@bit_identical_here
@pytest.mark.parametrize("gel_model", sorted(EXPECTED_SHA256))
@pytest.mark.parametrize("env_id", RIGID_IDS)
def test_exploring_frames_are_bit_identical_to_the_committed_ones(env_id: str, gel_model: str) -> None:
    assert explore_frames_sha256(env_id, gel_model) == EXPECTED_SHA256[gel_model][env_id]


if __name__ == "__main__":  # PYTHONPATH=. python tests/test_explore_frames.py [GEL_MODEL]: this code's digests
    model = sys.argv[1] if len(sys.argv) > 1 else "elastic_layer"
    for env_id in RIGID_IDS:
        print(f'    "{env_id}": "{explore_frames_sha256(env_id, model)}",')
