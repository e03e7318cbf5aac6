"""Compile the compiled (numba) kernels into their on-disk cache ahead of the first real episode.

The DIGIT renderer, the change detector and the FEM fruit kernels are numba functions cached on disk
(``cache=True``): the first process that calls one compiles it, about 20 s of CPU for all of them, and every later
process loads it in milliseconds. ``vt-gym warmup`` (run by ``make`` after installing) takes that cost once: a few
short exploring steps on a ridged plug, an egg and a grape with both observation kinds reach every kernel of the
default path (the elastic-layer gel), and a DIGIT frame with the opt-in optics and the earlier per-point gel the
ones of theirs.
"""

from __future__ import annotations

import time

import gymnasium as gym

import vt_gym  # noqa: F401 - registers the env ids
from vt_gym.policies.explore import RandomExploration

# The tasks whose objects reach every depth source: box ridges (rough plug), a convex hull (egg), an FEM body (grape).
WARMUP_TASKS = ("vt_gym/UnplugRoughConnector-v0", "vt_gym/LiftEgg-v0", "vt_gym/DetachWhiteGrape-v0")
WARMUP_STEPS = 40
# The opt-in paths (slopes optics on the real capture, the per-point gel), one short run each.
OPT_IN_KWARGS = ({"gel_model": "per_point_spring", "tactile_profile": "tacto_digit"},)


def warm_up(steps: int = WARMUP_STEPS) -> float:
    """Run the warm-up episodes; returns the CPU seconds spent (about 20 when nothing was cached, 2-3 when all was)."""
    start = time.process_time()
    runs = [(env_id, {"observation": "both"}) for env_id in WARMUP_TASKS]
    runs += [(WARMUP_TASKS[0], kwargs) for kwargs in OPT_IN_KWARGS]
    for env_id, kwargs in runs:
        env = gym.make(env_id, **kwargs)
        try:
            obs, _ = env.reset(seed=0)
            policy = RandomExploration(seed=0)
            for _ in range(steps):
                action, _ = policy.predict(obs)
                obs, *_ = env.step(action)
        finally:
            env.close()
    return time.process_time() - start
