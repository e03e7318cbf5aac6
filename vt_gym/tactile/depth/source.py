"""The one interface every kind of indentation measurement implements, and the keys of the caches they share."""

from __future__ import annotations

import enum
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

Part = tuple[int, int, np.ndarray]  # (i0, j0, raw indentation (m) of the fine samples [i0:, j0:])


def max_combined(parts: Sequence[Part], i0: int, j0: int, i1: int, j1: int) -> np.ndarray:
    """The parts max-combined into the window of samples [i0, i1) x [j0, j1), zero where none reaches (each part
    lies inside the window)."""
    out = np.zeros((i1 - i0, j1 - j0), dtype=np.float32)
    for pi, pj, g in parts:
        dst = out[pi - i0:pi - i0 + g.shape[0], pj - j0:pj - j0 + g.shape[1]]
        np.maximum(dst, g, out=dst)
    return out


@dataclass(frozen=True)
class Imprint:
    """An indentation part and the bodies that made it (the patch lists which bodies touch the gel)."""

    part: Part
    bodies: tuple[int, ...]


class DepthSource(Protocol):
    """One way of measuring what presses into the gel: exact shapes, a height field, rays or soft contacts."""

    def imprint(self, origin: np.ndarray, rot: np.ndarray) -> Imprint | None:
        """The raw indentation now, the gel frame at world ``origin`` with axes ``rot``; None without contact."""
        ...


@runtime_checkable
class OneBodySource(Protocol):
    """A depth source that measures one rigid body (the per-frame mesh rays measure several at once)."""

    body: int


class SourceKind(enum.Enum):
    """What a cached indentation or height field was measured from."""

    LINK_SHAPES = enum.auto()  # one link's analytic shapes, intersected exactly every frame
    BODY_SHAPES = enum.auto()  # a rigid body's analytic shapes, through one height field
    BODY_RAYS = enum.auto()  # a rigid body's mesh links, through one height field of rays


@dataclass(frozen=True)
class SourceKey:
    """Cache key of one source: its body, its kind and (LINK_SHAPES only) its link."""

    body: int
    kind: SourceKind
    link: int = -1
