"""Static friction for an FEM fruit's nodes on the gel pads: Karnopp's stick band, applied to PyBullet's contact.

PyBullet's deformable contact has no memory of where a node stuck: each step it matches the node's velocity to the
pad's and keeps what is left over, so a held fruit creeps at a speed proportional to the physics step (measured in
docs/notes/fruit-model.md). Karnopp's friction model
(D. Karnopp, "Computer simulation of stick-slip friction in mechanical dynamic systems", J. Dyn. Sys., Meas.,
Control 107(1), 1985) treats a contact whose relative speed is inside a small band as stuck. Here that is done
where PyBullet leaves it: a node that moved over its pad by less than ``band_m_s * dt`` in the last step is put
back, along the pad, where it stuck (its normal coordinate stays the simulation's), so it moves with the pad. A node
that moved further slides (Bullet's Coulomb friction decided it) and sticks again where it slows down. Whether a
contact can hold stays Bullet's decision: a node that friction cannot hold accelerates out of the band within a few
steps. The correction is at most ``band_m_s * dt`` per node per step, so its unbalanced force is at most
``node_mass * band_m_s / dt``, which no reading of the hand includes.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from vt_gym.sim.objects_base import PadTouch


class PadStiction:
    """Holds stuck contact nodes where they stuck, in their pad's frame (see the module docstring)."""

    def __init__(self, band_m_s: float):
        if not band_m_s > 0.0 or not math.isfinite(band_m_s):
            raise ValueError(f"band_m_s must be a positive finite speed (m/s), got {band_m_s!r}")
        self.band_m_s = band_m_s
        # per pad and node: whether it is stuck, and where (pad frame, m); sized at the first apply
        self._stuck = np.zeros((2, 0), dtype=np.bool_)
        self._stuck_at_m = np.zeros((2, 0, 3))

    def reset(self) -> None:
        """Forget every stuck node (a new fruit, a new episode)."""
        self._stuck[:] = False

    def stuck_nodes(self) -> tuple[int, int]:
        """How many nodes each pad holds stuck after the last ``apply``."""
        return int(self._stuck[0].sum()), int(self._stuck[1].sum())

    def apply(self, nodes_m: np.ndarray, pads: tuple[PadTouch, PadTouch], dt: float) -> bool:
        """Put every node that stuck at the last step back where it stuck; True if a node of ``nodes_m`` moved.

        ``nodes_m`` (N, 3, float64, C order) is changed in place. A contact is taken as the node nearest its point;
        a node no longer in contact with a pad is forgotten by that pad.
        """
        n_nodes = nodes_m.shape[0]
        if self._stuck.shape[1] != n_nodes:
            self._stuck = np.zeros((2, n_nodes), dtype=np.bool_)
            self._stuck_at_m = np.zeros((2, n_nodes, 3))
        limit = self.band_m_s * dt
        moved = False
        for side, pad in enumerate(pads):
            stuck = self._stuck[side]
            if not pad.points:
                stuck[:] = False
                continue
            points = np.array([point for point, _ in pad.points])
            normals = np.array([normal for _, normal in pad.points])
            moved |= hold_stuck_nodes(nodes_m, points, normals, np.array(pad.position_m), np.array(pad.rotation),
                                      stuck, self._stuck_at_m[side], limit)
        return moved


@numba.njit(cache=True, nogil=True)
def hold_stuck_nodes(nodes: np.ndarray, points: np.ndarray, normals: np.ndarray, origin: np.ndarray,
                     rotation: np.ndarray, stuck: np.ndarray, stuck_at: np.ndarray, limit_m: float) -> bool:
    """One pad's pass: each contact's nearest node, in the pad frame (x_local = R^T (x - origin), R row-major in
    ``rotation``), put back along the pad to where it stuck if it moved less than ``limit_m``; ``stuck`` and
    ``stuck_at`` are updated to the nodes touched now."""
    n = nodes.shape[0]
    touched = np.zeros(n, dtype=np.bool_)
    moved = False
    for c in range(points.shape[0]):
        best, best_sq = 0, math.inf
        for i in range(n):
            dx, dy, dz = nodes[i, 0] - points[c, 0], nodes[i, 1] - points[c, 1], nodes[i, 2] - points[c, 2]
            d_sq = dx * dx + dy * dy + dz * dz
            if d_sq < best_sq:
                best, best_sq = i, d_sq
        if touched[best]:
            continue
        touched[best] = True
        rx, ry, rz = nodes[best, 0] - origin[0], nodes[best, 1] - origin[1], nodes[best, 2] - origin[2]
        local = np.empty(3)
        for k in range(3):  # column k of R: R^T row k
            local[k] = rotation[k] * rx + rotation[3 + k] * ry + rotation[6 + k] * rz
        if stuck[best]:
            nl = np.empty(3)
            for k in range(3):
                nl[k] = rotation[k] * normals[c, 0] + rotation[3 + k] * normals[c, 1] + rotation[6 + k] * normals[c, 2]
            off = local - stuck_at[best]
            along_normal = off[0] * nl[0] + off[1] * nl[1] + off[2] * nl[2]
            along = off - along_normal * nl
            if math.sqrt(along[0] * along[0] + along[1] * along[1] + along[2] * along[2]) < limit_m:
                local -= along
                for k in range(3):  # x = origin + R local
                    nodes[best, k] = origin[k] + (rotation[3 * k] * local[0] + rotation[3 * k + 1] * local[1]
                                                  + rotation[3 * k + 2] * local[2])
                moved = True
        stuck_at[best] = local
    for i in range(n):
        stuck[i] = touched[i]
    return moved
