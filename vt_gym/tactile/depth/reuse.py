"""Reuse of a source's last indentation while it has not moved relative to the gel, and of its height field while
it has moved a little (a held object, most frames)."""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from vt_gym.sim.client import BoundClient
from vt_gym.tactile.depth.frames import in_gel, link_pose
from vt_gym.tactile.depth.height_field import HeightField
from vt_gym.tactile.depth.source import Imprint, Part, SourceKey

# A source whose pose relative to the gel changed by less than this since the last frame reuses its indentation:
# 1 um changes the imprint by at most 0.5 grey level at the renderer's 500 levels/mm, far below the std-7 noise;
# the error is bounded (the comparison is with the pose the cached result was computed at).
REUSE_TOLERANCE_M = 1e-6
REUSE_TOLERANCE_RAD = 8e-5  # 1 um at the 12 mm half-width of the gel, as the position tolerance


class _Measured(NamedTuple):
    rel_pos: np.ndarray  # the pose (in the gel frame) the part was measured at
    rel_rot: np.ndarray
    part: Part | None
    scale: float


class PartCache:
    """Last indentation and height field per source (see SourceKey)."""

    def __init__(self) -> None:
        self.parts: dict[SourceKey, _Measured] = {}
        self.fields: dict[SourceKey, HeightField] = {}  # see height_field.py

    def clear(self) -> None:
        self.parts.clear()
        self.fields.clear()

    def reused(self, key: SourceKey, rel_pos: np.ndarray, rel_rot: np.ndarray,
               scale: float) -> tuple[Part | None] | None:
        """The last result of ``key`` while it has not moved relative to the gel (a held object, most frames)."""
        cached = self.parts.get(key)
        if cached is None or cached.scale != scale:
            return None
        # Plain-float maxima: two NumPy calls instead of six on a path every frame of a held object takes.
        if (max(map(abs, (cached.rel_pos - rel_pos).tolist())) <= REUSE_TOLERANCE_M
                and max(map(abs, (cached.rel_rot - rel_rot).ravel().tolist())) <= REUSE_TOLERANCE_RAD):
            return (cached.part,)
        return None

    def store(self, key: SourceKey, rel_pos: np.ndarray, rel_rot: np.ndarray, part: Part | None,
              scale: float) -> None:
        self.parts[key] = _Measured(rel_pos, rel_rot, part, scale)

    def body_field_imprint(
        self, pb: BoundClient, key: SourceKey, origin: np.ndarray, rot: np.ndarray, scale: float,
        build: Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray], HeightField],
    ) -> Imprint | None:
        """A rigid body's indentation from its height field: reused while the body has not moved, moved with it
        while the field covers the move, ``build(origin, rot, rel_pos, rel_rot)`` anew otherwise (``rel_pos``,
        ``rel_rot``: the body's base pose in the gel frame, which the field moves with)."""
        rel_pos, rel_rot = in_gel(origin, rot, *link_pose(pb, key.body, -1))
        reused = self.reused(key, rel_pos, rel_rot, scale)
        if reused is not None:
            part = reused[0]
        else:
            field = self.fields.get(key)
            valid, part = field.depth(rel_pos, rel_rot) if field is not None else (False, None)
            if not valid:
                field = build(origin, rot, rel_pos, rel_rot)
                self.fields[key] = field
                part = field.depth(rel_pos, rel_rot)[1]
            if part is not None and scale != 1.0:
                part = (part[0], part[1], part[2] * np.float32(scale))
            self.store(key, rel_pos, rel_rot, part, scale)
        return None if part is None else Imprint(part, (key.body,))
