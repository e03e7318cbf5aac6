"""PyBullet rays along the gel normal, from inside the gel, past the sensor's own body.

Hits on the sensor's own body are skipped by restarting the ray past them; a restart behind the gel surface (pad,
housing: fixed in the gel frame) is remembered per fine sample, so later frames cast once instead of two or three
times.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vt_gym.sim.client import BoundClient
from vt_gym.tactile.depth.sampling import GelSamples

_MAX_RAYS_PER_BATCH = 16000  # PyBullet caps one rayTestBatch at 16384 rays
# How far past an own-body hit a ray restarts, per retry. Bullet's ray/convex test reports a hit at the ray start
# when the ray starts inside a box less than about a millimetre from its back face (the gel pad may be thin).
_RECAST_STEPS_M = (1e-4, 3e-4, 1e-3, 3e-3)
_LINK_CODE = 1 << 20  # (body, link) -> body * _LINK_CODE + link + 1, one integer for np.isin


@dataclass(frozen=True, eq=False)
class RayExclusions:
    """What the rays must not report: links measured from their shapes, soft bodies (measured from contacts)."""

    link_codes: np.ndarray
    bodies: np.ndarray

    @classmethod
    def of(cls, links: list[tuple[int, int]], bodies: list[int]) -> RayExclusions:
        return cls(np.array([b * _LINK_CODE + link + 1 for b, link in links], dtype=np.int64),
                   np.array(bodies, dtype=np.int64))

    def drop(self, ids: np.ndarray, links: np.ndarray) -> None:
        """Turn the excluded hits into misses (id -1), in place."""
        if self.link_codes.size or self.bodies.size:
            skip = np.isin(ids * _LINK_CODE + links + 1, self.link_codes) | np.isin(ids, self.bodies)
            ids[skip & (ids >= 0)] = -1


class RayCaster:
    """``rayTestBatch`` along gel +z for the sensor on ``gel_body``, counting the rays of the current frame."""

    def __init__(self, pb: BoundClient, gel_body: int, samples: GelSamples):
        self._pb = pb
        self.gel_body = gel_body
        self.samples = samples
        # Ray start per fine sample, learned; a learned start never leaves less than half the gel.
        self.start_z = np.full((len(samples.ys_m), len(samples.xs_m)), samples.z_from_m)
        self._max_start_z = -0.5 * samples.config.gel_thickness_m
        self.count = 0

    def cast_samples(
        self, origin: np.ndarray, rot: np.ndarray, fi: np.ndarray, fj: np.ndarray, z_to: float,
        exclusions: RayExclusions,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Rays at fine samples (fi, fj) from inside the gel to height z_to; hit body ids (-1: none) and heights z."""
        ids, _, z = self.cast_points(origin, rot, self.samples.xs_m[fj], self.samples.ys_m[fi],
                                     self.start_z[fi, fj].copy(), z_to, exclusions, learn=(fi, fj))
        return ids, z

    def cast_points(
        self,
        origin: np.ndarray,
        rot: np.ndarray,
        x: np.ndarray,
        y: np.ndarray,
        z_start: np.ndarray,
        z_to: float,
        exclusions: RayExclusions,
        learn: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Rays along gel +z at gel points (x, y) from heights ``z_start`` to ``z_to``: (body ids, links, z).

        ``learn``: the fine-sample indices of the points (-1: off the grid), whose own-body restart heights are
        remembered.
        """
        n = x.size
        ids = np.full(n, -1, dtype=np.int64)
        links = np.full(n, -1, dtype=np.int64)
        z = np.full(n, np.inf)
        base = origin + np.outer(x, rot[:, 0]) + np.outer(y, rot[:, 1])
        ez = rot[:, 2]
        todo = np.arange(n)
        for attempt in range(len(_RECAST_STEPS_M) + 1):
            if todo.size == 0:
                break
            zs = z_start[todo]
            fr = base[todo] + zs[:, None] * ez
            to = base[todo] + z_to * ez
            got_ids = np.empty(todo.size, dtype=np.int64)
            got_links = np.empty(todo.size, dtype=np.int64)
            frac = np.empty(todo.size)
            for s in range(0, todo.size, _MAX_RAYS_PER_BATCH):
                res = self._pb.rayTestBatch(fr[s:s + _MAX_RAYS_PER_BATCH], to[s:s + _MAX_RAYS_PER_BATCH],
                                            numThreads=1)
                got_ids[s:s + len(res)] = [r[0] for r in res]
                got_links[s:s + len(res)] = [r[1] for r in res]
                frac[s:s + len(res)] = [r[2] for r in res]
            self.count += todo.size
            zh = zs + frac * (z_to - zs)
            own = got_ids == self.gel_body
            keep = ~own
            ids[todo[keep]] = got_ids[keep]
            links[todo[keep]] = got_links[keep]
            z[todo[keep]] = zh[keep]
            if attempt == len(_RECAST_STEPS_M):
                break
            step = _RECAST_STEPS_M[attempt]
            if learn is not None:
                fi, fj = learn
                behind = own & (zh < 0.0) & (fi[todo] >= 0) & (fj[todo] >= 0)  # index -1: off the grid
                np.maximum.at(self.start_z, (fi[todo[behind]], fj[todo[behind]]),
                              np.minimum(zh[behind] + step, self._max_start_z))
            z_start[todo[own]] = zh[own] + step
            todo = todo[own & (zh + step < z_to)]
        exclusions.drop(ids, links)
        z[ids < 0] = np.inf
        return ids, links, z
