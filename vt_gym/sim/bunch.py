"""A small table-grape bunch for the paper's integrated pipeline (Sec. III-C, IV-B): berries on pedicels, one rachis.

Layout (bunch frame: ``f`` = ``front_direction``, the horizontal unit vector from the bunch towards the approaching
gripper; ``u`` = z x f, along the row; z up):

* the rachis: a vertical main axis rising from ``position_m`` and a horizontal lateral along ``u`` through it, and
  each berry's pedicel: static cylinders that the camera sees and the hand collides with (the berries do not: a
  pedicel starts inside its berry's mesh, and the stem spring is the berry's attachment). A picked berry's pedicel
  stays on the bunch;
* a front row of ``n_front`` berries hanging from the lateral on horizontal pedicels pointing back at it (-f), side by
  side along ``u``, each touching its neighbours within the soft contact margin. These are real NeoHookean FEM soft
  bodies (``BunchBerry``, a ``SoftFruit``): the targets are taken from them and every one of them is the touching
  neighbour of another. Pulling a front berry horizontally away from the bunch (+f) loads its pedicel axially, as the
  paper's robot did ("move horizontally in the opposite direction with respect to the bunch");
* a back row of ``n_back`` berries behind the lateral (pedicels pointing +f). They touch no front berry (the lateral
  and two pedicels lie between the rows), so they are static rigid spheres: cheap, and still obstacles in the point
  cloud.

Seeded variation (the env's ``np_random``): every berry's radius is drawn in ``berry_radius_m +- berry_radius_spread_m``
and its centre is offset by up to ``placement_noise_m`` along f and z (not along the row, so neighbours never start
interpenetrating: the row spacing follows the drawn radii).

The berry mesh is axis-aligned (vt_gym.sim.tetmesh), so ``front_direction`` must be a horizontal world axis (+-x or
+-y): the berry's elongation then lies along its pedicel as on a real berry.

Targets and events: ``begin_target(i)`` makes front berry ``i`` the one the gripper acts on (``grasped_body``,
``grasp_point``, the grip passed to ``on_physics_step``); the other attached FEM berries are updated with no grip
force (every NEIGHBOUR_UPDATE_STEPS physics steps), so their pedicel load, detachment and compression are tracked too.
Damage of any berry ends the episode: the target or a neighbour bursting (compression strain beyond ``burst_strain``
along the closing axis or any world axis), a neighbour torn off its pedicel, any FEM body going unstable.
``target_carried()`` is the target's own test (detached, held between the gels, ``success_distance_m`` from where it
hung); ``release_target()`` then takes it out of the scene (the berry dropped into a basket) and the task's pipeline
chooses the next one (vt_gym.environment.bunch_task).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
import pybullet

from vt_gym.sim.client import BulletClient
from vt_gym.sim.fruits import VARIETIES, WORLD_LIMIT_M, SoftFruit
from vt_gym.sim.fruits.fruit import quat_z_to
from vt_gym.sim.objects_base import GripState, ObjectStatus
from vt_gym.validation.params import Params, build_dataclass, choice, integer, number, vector

FRUIT_DENSITY_KG_M3 = 1020.0  # fruit flesh, 1.0-1.06 g/cm^3 (source of the single-grape masses: fruits/varieties.py)
BACK_BERRY_RGBA = (0.22, 0.08, 0.28, 1.0)  # black grape colour, as the soft berries are rendered by default
_HORIZONTAL_AXES = ((1.0, 0.0, 0.0), (-1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, -1.0, 0.0))
_AXES = np.eye(3)
# The berries the gripper is not holding are read (mesh, pedicel load, damage, stability) every this many physics
# steps, the target every step: their bookkeeping was 45 % of a control step when done every step with three
# neighbours (measured, cProfile), and with no grip on them nothing they do needs a finer clock (6 x 1/1440 s = 4 ms).
NEIGHBOUR_UPDATE_STEPS = 6

# FEM parameters passed through to every soft berry (None: the variety's default, sources in vt_gym.sim.fruits),
# validated by vt_gym.sim.fruits.SoftFruitParams.
_FEM_KEYS = (
    "young_modulus_pa", "poisson_ratio", "damping_s", "friction", "collision_margin_m", "detach_force_n",
    "stem_stiffness_n_m", "burst_strain", "stick_band_m_s", "grip_pole_rings", "grip_ring_drop_m",
)


@dataclass
class GrapeBunchParams(Params):
    """GrapeBunch's own keyword parameters with their allowed ranges (SI units; meanings in GrapeBunch's docstring)."""

    variety: str = choice("black_grape", ("white_grape", "black_grape"))
    n_front: int = integer(4, 2, 6)
    n_back: int = integer(3, 0, 6)
    n_targets: int = integer(3, 1, 6)
    position_m: tuple[float, float, float] = vector((0.0, 0.0, 0.3), 3, -WORLD_LIMIT_M, WORLD_LIMIT_M)
    front_direction: tuple[float, float, float] = vector((0.0, -1.0, 0.0), 3)
    berry_radius_m: float = number(0.010, 0.005, 0.02)
    berry_radius_spread_m: float = number(0.0005, 0.0, 0.003)
    berry_elongation: float = number(1.1, 1.0, 1.5)
    berry_gap_m: float = number(0.0005, 0.0, 0.01)
    placement_noise_m: float = number(0.001, 0.0, 0.003)
    pedicel_length_m: float = number(0.006, 0.003, 0.02)
    pedicel_radius_m: float = number(0.0008, 0.0002, 0.003)
    lateral_radius_m: float = number(0.0025, 0.001, 0.006)
    rachis_radius_m: float = number(0.003, 0.001, 0.01)
    rachis_length_m: float = number(0.06, 0.01, 0.3)
    success_distance_m: float = number(0.03, 0.005, 0.1)
    drop_distance_m: float = number(0.03, 0.005, 0.5)

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.n_targets > self.n_front:
            raise ValueError(f"n_targets must be <= n_front = {self.n_front} (targets are front-row berries), "
                             f"got {self.n_targets}")
        if self.berry_radius_spread_m >= self.berry_radius_m / 2.0:
            raise ValueError(f"berry_radius_spread_m must be < berry_radius_m / 2 = {self.berry_radius_m / 2.0}, "
                             f"got {self.berry_radius_spread_m}")
        if not any(np.allclose(self.front_direction, axis) for axis in _HORIZONTAL_AXES):
            raise ValueError(f"front_direction must be a horizontal world axis {list(_HORIZONTAL_AXES)} (the berry "
                             f"mesh is axis-aligned), got {self.front_direction}")


class BunchBerry(SoftFruit):
    """A SoftFruit whose pedicel runs to the bunch's lateral; the bunch draws the rachis, so no branch of its own.
    Its pedicel collides with the hand (the bunch keeps it clear of the berries)."""

    pedicel_collides = True
    # With grip_pole_rings the berry is ringed around its vertical (world z) poles: the bunch's grasps close within
    # 13 degrees of vertical (seeds 0-3 of the shipped sampler), across a berry whose pedicel is horizontal.
    grip_ring_axis = 2

    def _add_branch(self, client: BulletClient, stem_point_m: np.ndarray) -> None:
        self.branch_id = -1  # the bunch's rachis is drawn once for all berries

    def strain_any_axis(self) -> float:
        """Largest compression strain of the mesh along a world axis: a squeeze or push from any side."""
        nodes = self.nodes_m()
        if len(nodes) == 0:
            return 0.0
        extent = np.ptp(nodes, axis=0)
        rest = np.array([self.rest_diameter_along(a) for a in _AXES])
        return float(np.max(1.0 - extent / rest))


@dataclass(frozen=True)
class BerrySlot:
    """Where one berry hangs: centre (m, world), semi-axes per world axis (m), unit pedicel direction, soft or rigid."""

    centre_m: np.ndarray
    semi_axes_m: tuple[float, float, float]
    stem_direction: np.ndarray
    pedicel_length_m: float
    soft: bool


class GrapeBunch:
    """A bunch of table grapes; see the module docstring. Keyword parameters only, SI units.

    variety: the SoftFruit variety whose FEM defaults the berries take ("black_grape": the paper's bunch was black).
    n_front: soft berries in the front row (the candidates for picking); n_back: rigid berries behind the lateral;
    n_targets: berries an episode must pick, <= n_front (paper: three consecutive grapes).
    position_m: where the lateral crosses the main rachis (world, m). front_direction: horizontal world axis from the
    bunch towards the gripper, also the direction a berry is pulled off. berry_radius_m, berry_radius_spread_m: mean
    equatorial radius and the uniform spread of each berry's; berry_elongation: semi-axis along the pedicel over the
    radius (table grapes are a little oblong). berry_gap_m: free space between neighbouring berries beyond the two
    soft contact margins (0: touching). placement_noise_m: uniform offset of each centre along f and z.
    pedicel_length_m, pedicel_radius_m, lateral_radius_m, rachis_radius_m, rachis_length_m: marker sizes.
    young_modulus_pa, poisson_ratio, damping_s, friction, collision_margin_m, detach_force_n, stem_stiffness_n_m,
    burst_strain, stick_band_m_s: FEM berry parameters (None: the variety's, see vt_gym.sim.fruits.VARIETIES);
    grip_pole_rings, grip_ring_drop_m: the soft berries' meshes ringed around their vertical poles, where the
    sampled grasps close (BunchBerry.grip_ring_axis; SoftFruit's meaning otherwise; default unringed). Berry
    masses follow from the drawn size at FRUIT_DENSITY_KG_M3. success_distance_m, drop_distance_m: as for SoftFruit, per
    target.
    """

    PARAMETER_NAMES: tuple[str, ...] = (*(f.name for f in fields(GrapeBunchParams)), *_FEM_KEYS)
    restorable = False  # soft berries, and a layout drawn from the rng: every episode spawns a new bunch

    def __init__(self, **kwargs: Any) -> None:
        params = build_dataclass(GrapeBunchParams, kwargs, "GrapeBunch", passed_on=_FEM_KEYS)
        self.fem_params = {k: kwargs[k] for k in _FEM_KEYS if kwargs.get(k) is not None}  # None: the variety's
        for f in fields(params):
            setattr(self, f.name, getattr(params, f.name))
        self.position_m = np.asarray(params.position_m)
        front = self.front_direction = np.asarray(params.front_direction)
        self.row_direction = np.cross([0.0, 0.0, 1.0], front)
        preset = VARIETIES[self.variety]
        self.collision_margin_m = float(self.fem_params.get("collision_margin_m", 0.001))
        self.burst_strain = float(self.fem_params.get("burst_strain", preset.burst_strain))
        # Validates every FEM parameter now (SoftFruit names the bad key), not at the first reset; ringed meshes at the
        # smallest and the largest berry the layout can draw.
        spread = self.berry_radius_spread_m if self.fem_params.get("grip_pole_rings") else 0.0
        for r in sorted({self.berry_radius_m - spread, self.berry_radius_m + spread}):
            semi = tuple(round(float(v), 9) for v in self._berry_semi_axes_m(r))  # rounded: the error quotes them
            self._make_berry(BerrySlot(self.position_m, semi, -front, 0.005, True))
        self.berries: list[BunchBerry] = []
        self.slots: list[BerrySlot] = []
        self.back_ids: list[int] = []
        self.marker_ids: list[int] = []
        self._client: BulletClient | None = None
        self._target: int | None = None
        self._removed: set[int] = set()
        self._physics_steps = 0

    # ------------------------------------------------------------------------------------------------- layout
    def _berry_semi_axes_m(self, radius_m: float) -> np.ndarray:
        """A berry's semi-axes per world axis (m): ``berry_elongation`` times its radius along the pedicel (f)."""
        return np.where(np.abs(self.front_direction) > 0.5, radius_m * self.berry_elongation, radius_m)

    def layout(self, rng: np.random.Generator) -> list[BerrySlot]:
        """The berries' slots for one episode: front row (soft) first, then back row (rigid)."""
        f, u, z = self.front_direction, self.row_direction, np.array([0.0, 0.0, 1.0])
        margin_gap = 2.0 * self.collision_margin_m + self.berry_gap_m
        slots: list[BerrySlot] = []
        for n, side, soft in ((self.n_front, 1.0, True), (self.n_back, -1.0, False)):
            if n == 0:
                continue
            radii = self.berry_radius_m + rng.uniform(-self.berry_radius_spread_m, self.berry_radius_spread_m, n)
            along = np.concatenate([[0.0], np.cumsum(radii[:-1] + radii[1:] + margin_gap)])
            along -= (along[0] + along[-1]) / 2.0
            if not soft:
                along += (radii.mean() + margin_gap / 2.0) * (n % 2 == (self.n_front % 2))  # staggered behind gaps
            noise = rng.uniform(-self.placement_noise_m, self.placement_noise_m, (n, 2))
            for k in range(n):
                r = float(radii[k])
                stem_semi = r * self.berry_elongation
                reach = self.lateral_radius_m + self.pedicel_length_m + stem_semi
                centre = self.position_m + u * along[k] + f * (side * reach + noise[k, 0]) + z * noise[k, 1]
                semi = self._berry_semi_axes_m(r)
                pedicel = reach - stem_semi + side * noise[k, 0] - self.lateral_radius_m
                slots.append(BerrySlot(centre, tuple(float(v) for v in semi), -side * f, max(pedicel, 0.001), soft))
        return slots

    def _make_berry(self, slot: BerrySlot) -> BunchBerry:
        a, b, c = slot.semi_axes_m
        mass_kg = FRUIT_DENSITY_KG_M3 * 4.0 / 3.0 * math.pi * a * b * c
        return BunchBerry(
            variety=self.variety, semi_axes_m=slot.semi_axes_m, mass_kg=mass_kg,
            position_m=tuple(slot.centre_m), stem_direction=tuple(slot.stem_direction),
            pedicel_length_m=slot.pedicel_length_m, pedicel_radius_m=self.pedicel_radius_m,
            success_distance_m=self.success_distance_m, drop_distance_m=self.drop_distance_m, **self.fem_params)

    # ------------------------------------------------------------------------------------------------- spawn
    def spawn(self, client: BulletClient, rng: np.random.Generator) -> None:
        """Build the rachis, the soft front row on collidable pedicels and the rigid back row in a deformable world."""
        self._client = client
        self._target, self._removed = None, set()
        self.slots = self.layout(rng)
        self.berries, self.back_ids, self.marker_ids = [], [], []
        self.basket_id = -1
        for slot in self.slots:
            if slot.soft:
                berry = self._make_berry(slot)
                berry.spawn(client, rng)
                self.berries.append(berry)
            else:
                r = float(min(slot.semi_axes_m))
                col = client.createCollisionShape(pybullet.GEOM_SPHERE, radius=r)
                vis = client.createVisualShape(pybullet.GEOM_SPHERE, radius=r, rgbaColor=list(BACK_BERRY_RGBA))
                self.back_ids.append(client.createMultiBody(0.0, col, vis, basePosition=slot.centre_m.tolist()))
                stem = slot.centre_m + slot.stem_direction * (r + slot.pedicel_length_m / 2.0)
                self._marker(client, stem, slot.stem_direction, self.pedicel_radius_m, slot.pedicel_length_m,
                             (0.45, 0.6, 0.25, 1.0), collide=True)
        row = [s.centre_m @ self.row_direction for s in self.slots]
        lateral_len = float(max(row) - min(row)) + 4.0 * self.berry_radius_m
        centre = self.position_m + self.row_direction * float((max(row) + min(row)) / 2.0 - self.position_m
                                                              @ self.row_direction)
        self._marker(client, centre, self.row_direction, self.lateral_radius_m, lateral_len, (0.4, 0.3, 0.2, 1.0),
                     collide=True)
        top = self.position_m + np.array([0.0, 0.0, self.rachis_length_m / 2.0])
        self._marker(client, top, np.array([0.0, 0.0, 1.0]), self.rachis_radius_m, self.rachis_length_m,
                     (0.4, 0.3, 0.2, 1.0), collide=True)
        for body in (*self.marker_ids, *(b.pedicel_id for b in self.berries)):
            self._collide_with_robot_only(client, body)
        self.begin_target(0)

    def _marker(self, client: BulletClient, centre: np.ndarray, axis: np.ndarray, radius: float, length: float,
                rgba: tuple[float, ...], collide: bool = False) -> int:
        vis = client.createVisualShape(pybullet.GEOM_CYLINDER, radius=radius, length=length, rgbaColor=list(rgba))
        col = client.createCollisionShape(pybullet.GEOM_CYLINDER, radius=radius, height=length) if collide else -1
        body = client.createMultiBody(baseMass=0.0, baseCollisionShapeIndex=col, baseVisualShapeIndex=vis,
                                      basePosition=centre.tolist(), baseOrientation=quat_z_to(axis))
        self.marker_ids.append(body)
        return body

    def _collide_with_robot_only(self, client: BulletClient, body: int) -> None:
        """No contact between ``body`` and any berry (a pedicel starts inside its berry; the FEM berries' contact with
        static cylinders next to them would only add solver work): what it can touch is the hand."""
        for berry in self.berries:
            client.setCollisionFilterPair(body, berry.body_id, -1, -1, 0)

    def add_basket(self, centre_m: np.ndarray, half_extents_m: tuple[float, float, float]) -> int:
        """The task's basket, where picked berries are released (removed with the bunch). Visual only: a released
        berry leaves the world (its fall is not simulated), and a tray with a collider under the bunch was touched by
        the hand's body on a low approach (seed 1's first berry, which that contact pushed into its neighbour)."""
        client = self._client
        assert client is not None
        vis = client.createVisualShape(pybullet.GEOM_BOX, halfExtents=list(half_extents_m),
                                       rgbaColor=[0.6, 0.45, 0.25, 1.0])
        self.basket_id = client.createMultiBody(baseMass=0.0, baseCollisionShapeIndex=-1, baseVisualShapeIndex=vis,
                                                basePosition=np.asarray(centre_m, dtype=float).tolist())
        return self.basket_id

    def mark_rest(self) -> None:
        for berry in self.berries:
            berry.mark_rest()

    def parameter_value(self, name: str) -> Any:
        """A keyword parameter's value: the bunch's own, else the FEM value passed on to its berries (None: the
        variety's)."""
        value = getattr(self, name, None)
        return value if value is not None else self.fem_params.get(name)

    def despawn(self) -> None:
        """Remove every berry still on the bunch, the back row and the rachis markers from the world."""
        if self._client is None:
            return
        for i, berry in enumerate(self.berries):
            if i not in self._removed:  # a released berry left the world already ...
                berry.despawn()
            else:  # ... its pedicel stayed on the bunch
                self._client.removeBody(berry.pedicel_id)
        for body in (*self.back_ids, *self.marker_ids, *([self.basket_id] if self.basket_id >= 0 else [])):
            self._client.removeBody(body)
        self.basket_id = -1
        self.berries, self.back_ids, self.marker_ids = [], [], []
        self._client, self._target = None, None

    # ------------------------------------------------------------------------------------------------- targets
    def attached_indices(self) -> list[int]:
        """Front berries still on the bunch (not removed, not detached), in row order."""
        return [i for i, b in enumerate(self.berries) if i not in self._removed and not b.detached]

    def begin_target(self, index: int) -> None:
        """Make front berry ``index`` the gripper's target."""
        if index in self._removed or not 0 <= index < len(self.berries):
            raise ValueError(f"berry {index} is not on the bunch (attached: {self.attached_indices()})")
        self._target = index

    @property
    def target_index(self) -> int:
        assert self._target is not None
        return self._target

    @property
    def target(self) -> BunchBerry:
        return self.berries[self.target_index]

    @property
    def picked(self) -> int:
        """Berries picked so far: removed ones plus the current target if it has succeeded."""
        return len(self._removed) + int(self.target_carried())

    def target_carried(self) -> bool:
        """The current target is off its stem and held ``success_distance_m`` from where it hung."""
        return self._target is not None and self.target.carried and not self.target.unstable

    def release_target(self) -> None:
        """Take the picked berry out of the world (dropped into the basket; its pedicel stays on the bunch); a new
        target must be begun next."""
        assert self._client is not None and self._target is not None
        berry = self.target
        self._client.removeBody(berry.body_id)
        self._removed.add(self._target)
        self._target = None

    def soft_body_ids(self) -> list[int]:
        return [self.berries[i].body_id for i in range(len(self.berries)) if i not in self._removed]

    def obstacle_body_ids(self) -> list[int]:
        """Everything of the bunch a finger must keep clear of, except the target berry itself."""
        ids = [self.berries[i].body_id for i in range(len(self.berries))
               if i not in self._removed and i != self._target]
        pedicels = [b.pedicel_id for b in self.berries]  # a picked berry's pedicel stays on the bunch
        return ids + self.back_ids + pedicels + self.marker_ids

    def pull_direction(self) -> np.ndarray:
        """Horizontal, away from the bunch: the direction the target is pulled off its pedicel."""
        return self.front_direction.copy()

    # ------------------------------------------------------------------------------------------------- SceneObject
    @property
    def uses_pad_touches(self) -> bool:
        """Whether the target berry holds its nodes on the pads (its ``stick_band_m_s``); False between targets."""
        return self._target is not None and self.berries[self._target].uses_pad_touches

    def grasped_body(self) -> int:
        """The target berry (-1 between targets)."""
        return -1 if self._target is None else self.berries[self._target].body_id

    def grasp_point(self) -> np.ndarray:
        if self._target is None:
            return self.position_m.copy()
        return self.target.grasp_point()

    def material_pose(self) -> None:
        """None: the berries are FEM bodies (see ``material_nodes_m``)."""
        return None

    def material_nodes_m(self) -> np.ndarray | None:
        """The target berry's nodes at the last physics substep (None between targets)."""
        return None if self._target is None else self.target.material_nodes_m()

    def on_physics_step(self, grip: GripState, dt: float) -> None:
        """The target feels the grip; every other soft berry on the bunch is updated with no grip force."""
        self._physics_steps += 1
        neighbours_due = self._physics_steps % NEIGHBOUR_UPDATE_STEPS == 0
        idle = None
        for i, berry in enumerate(self.berries):
            if i in self._removed:
                continue
            if i == self._target:
                berry.on_physics_step(grip, dt)
            elif neighbours_due:
                if idle is None:
                    idle = GripState(np.zeros(2), grip.closing_axis, grip.finger_positions)
                berry.on_physics_step(idle, dt * NEIGHBOUR_UPDATE_STEPS)

    def _damage(self) -> tuple[bool, str, bool, str]:
        """(damaged, cause, unstable, cause) over every soft berry still in the scene."""
        for i, berry in enumerate(self.berries):
            if i in self._removed:
                continue
            name = "target" if i == self._target else "neighbour"
            if berry.unstable:
                return False, "", True, f"{name} berry {i}: {berry.unstable_cause}"
            if berry.damaged:
                return True, f"{name} berry {i}: {berry.damage_cause}", False, ""
            strain = berry.strain_any_axis()
            if strain > self.burst_strain:
                berry.damaged = True
                berry.damage_cause = f"burst: compression strain {strain:.3f} > limit {self.burst_strain:.3f}"
                return True, f"{name} berry {i}: {berry.damage_cause}", False, ""
            if i != self._target and berry.detached:
                return True, f"neighbour berry {i}: torn off its pedicel", False, ""
        return False, "", False, ""

    def status(self) -> ObjectStatus:
        damaged, cause, unstable, _ = self._damage()
        target = self.target if self._target is not None else None
        ts = target.status() if target is not None else ObjectStatus()
        neighbours = [b for i, b in enumerate(self.berries) if i not in self._removed and i != self._target]
        extra = dict(ts.extra)
        extra.update({
            "target_index": float(self._target if self._target is not None else -1),
            "picked": float(self.picked),
            "attached": float(len(self.attached_indices())),
            "neighbour_peak_strain": max((b.strain_any_axis() for b in neighbours), default=0.0),
        })
        return ObjectStatus(
            carried=self.target_carried(),
            damaged=damaged,
            damage_cause=cause,
            dropped=ts.dropped,
            unstable=unstable,
            squeeze_force_n=ts.squeeze_force_n,
            peak_squeeze_force_n=ts.peak_squeeze_force_n,
            compression_strain=ts.compression_strain,
            extra=extra,
        )

    @property
    def unstable_cause(self) -> str:
        return self._damage()[3]
