"""A soft fruit (tomato, table grape) on its stem: a NeoHookean FEM body that deforms, bursts and detaches.

The fruit is PyBullet's ``loadSoftBody`` of a 27-node tetrahedral ellipsoid (``useNeoHookean=1``, Lame parameters
corrected for Bullet's stable Neo-Hookean: vt_gym.sim.fruits.fem), held to the world by soft anchors on its stem and
centre nodes; the pedicel is a spring (the anchors are moved kinematically every physics step), the stem's tension is
computed from the FEM's own stress, and the fruit detaches when it exceeds ``detach_force_n``. Compression across
the grip, read from the simulation mesh every physics step, bursts (or bruises) it; NaN, a runaway or inverted mesh
set ``status().unstable`` and never raise. Why it is built this way, and its measured limits (time step, cost,
friction, gravity compensation, the collision margin), are in docs/notes/fruit-model.md.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
import pybullet

from vt_gym.assets import asset_path
from vt_gym.sim.client import BulletClient, bound, quiet_c_stdout
from vt_gym.sim.fruits.fem import AnchorReaction, lame_for_bullet
from vt_gym.sim.fruits.kernels import INVERTED_CODE, node_centre, relax_stem, stability_code
from vt_gym.sim.fruits.mesh_cache import mesh_for
from vt_gym.sim.fruits.stiction import PadStiction
from vt_gym.sim.fruits.varieties import VARIETIES, WORLD_LIMIT_M
from vt_gym.sim.fruits.vertex_rows import vertex_rows
from vt_gym.sim.objects_base import GripState, ObjectStatus
from vt_gym.sim.tetmesh import GRIP_RING_DROP_M, TetMesh
from vt_gym.validation.params import Params, boolean, build_dataclass, choice, number, text, vector

# Karnopp's stick band for the nodes on the gel pads (vt_gym.sim.fruits.stiction): a node that moved over its pad
# slower than this stays where it stuck. Fitted to the held fruits' creep: four times the fastest creep measured, a
# node sliding at 0.13 mm/s (docs/notes/fruit-model.md), and half the paper's manipulation speed (1 mm/s, Sec. IV),
# so a fruit the hand pulls through its grip slides. 0: PyBullet's friction alone.
STICK_BAND_M_S = 0.0005


@dataclass
class SoftFruitParams(Params):
    """SoftFruit's keyword parameters with their allowed ranges (SI units; meanings in SoftFruit's docstring).

    None: the variety's default (VARIETIES); bruise_strain None: no bruising.
    """

    variety: str = choice("white_grape", tuple(VARIETIES))
    mesh_file: str | None = text(None, path=True)
    semi_axes_m: tuple[float, float, float] | None = vector(None, 3, 0.003, 0.15)
    mass_kg: float | None = number(None, 1e-4, 2.0)
    young_modulus_pa: float | None = number(None, 1e3, 1e7)
    poisson_ratio: float | None = number(None, 0.0, 0.49)  # 0.5 is incompressible: Bullet's lambda diverges
    damping_s: float | None = number(None, 0.0, 0.1)
    friction: float | None = number(None, 0.0, 2.0)
    collision_margin_m: float = number(0.001, 1e-4, 5e-3)
    stick_band_m_s: float = number(STICK_BAND_M_S, 0.0, 0.01)
    detach_force_n: float | None = number(None, 0.01, 100.0)
    stem_stiffness_n_m: float | None = number(None, 10.0, 1e6)
    burst_strain: float | None = number(None, 0.01, 0.9)
    bruise_strain: float | None = number(None, 0.0, 0.9, low_open=True)
    position_m: tuple[float, float, float] = vector((0.0, 0.0, 0.15), 3, -WORLD_LIMIT_M, WORLD_LIMIT_M)
    stem_direction: tuple[float, float, float] = vector((0.0, 0.0, -1.0), 3, unit=True)
    pedicel_length_m: float = number(0.010, 0.001, 0.1)
    pedicel_radius_m: float = number(0.0008, 0.0002, 0.01)
    branch_radius_m: float = number(0.004, 0.001, 0.05)
    branch_length_m: float = number(0.08, 0.01, 1.0)
    success_distance_m: float = number(0.03, 0.001, 1.0)
    drop_distance_m: float = number(0.03, 0.005, 2.0)
    position_noise_m: float = number(0.0, 0.0, 0.05)
    mesh_turn_deg: float = number(0.0, -180.0, 180.0)
    grip_pole_rings: bool = boolean(False)
    # choice of range: the shipped meshes ring without a degenerate element from 0.3 mm (the tomato) to 2.5 mm (the
    # grapes, whose pole neighbours lie about 3 mm below the pole)
    grip_ring_drop_m: float = number(GRIP_RING_DROP_M, 0.0003, 0.0025)

    def __post_init__(self) -> None:
        super().__post_init__()
        burst = VARIETIES[self.variety].burst_strain if self.burst_strain is None else self.burst_strain
        if self.bruise_strain is not None and not self.bruise_strain < burst:
            raise ValueError(f"bruise_strain must be None or a number in (0, burst_strain={burst}), "
                             f"got {self.bruise_strain!r}")
        if self.grip_pole_rings and self.mesh_turn_deg != 0.0:
            raise ValueError(f"grip_pole_rings needs mesh_turn_deg = 0 (the rings are around the mesh's own y axis, "
                             f"the detach tasks' closing axis), got mesh_turn_deg={self.mesh_turn_deg!r}")
# Unstable if a node leaves this radius around the rest centre or the bounding box grows beyond this factor.
_UNSTABLE_DISTANCE_M = 0.5
_UNSTABLE_BOX_GROWTH = 3.0
# "Held": both gels press (normal force above this) or the fruit is measurably squeezed along the closing axis.
_HELD_FORCE_N = 1e-3
_HELD_STRAIN = 0.005


# Codes of stability_code's verdict (0: stable), and what ``status().unstable_cause`` says for each.
_UNSTABLE_CAUSES = (
    "",
    "non-finite node positions",
    f"the mesh reached more than {_UNSTABLE_DISTANCE_M} m from its rest centre",
    f"bounding box grew more than {_UNSTABLE_BOX_GROWTH}x",
    "an inverted tetrahedron",
)


class SoftFruit:
    """A tomato or table grape on its stem; the model: the module docstring and docs/notes/fruit-model.md.

    All parameters are keyword-only, SI units; ``None`` means "the variety's default" (VARIETIES, sources there).

    variety: "tomato", "white_grape" or "black_grape".
    mesh_file: tetrahedral .vtk; a bare file name is looked up in urdf/fruits/ (default: the variety's file).
    semi_axes_m: ellipsoid semi-axes (x, y, z); the mesh is rescaled if they differ from the file's.
    mass_kg, young_modulus_pa, poisson_ratio, damping_s (NeoHookean stiffness-proportional damping time),
    friction (fruit side; Bullet multiplies it by the touching body's lateral friction).
    collision_margin_m: soft-contact margin, 1 mm (PyBullet deformable examples use 1-6 mm; small for a 2 cm berry).
    stick_band_m_s: static friction on the gel pads: a node that moved over its pad slower than this in a physics step
    is put back where it stuck (vt_gym.sim.fruits.stiction; 0: PyBullet's contact friction alone).
    detach_force_n: stem tension at which the fruit comes off.
    stem_stiffness_n_m: stiffness of the pedicel: the anchored stem and core nodes are moved as one by the force the
    fruit pulls them with divided by this stiffness, so the held fruit follows the gripper a little before it detaches.
    burst_strain: compression strain across the grip at which the fruit bursts; bruise_strain: optional lower one at
    which it is marked damaged ("bruise") without bursting.
    position_m: fruit centre at rest, world frame (default: the workspace centre, 15 cm up; the task spec sets it).
    stem_direction: unit vector from the fruit centre towards its stem; the paper pulls up, so the stem points
    down (0, 0, -1) and the branch holding it is below. pedicel_length_m, pedicel_radius_m, branch_radius_m,
    branch_length_m: size of the (static, collision-free) pedicel and branch markers, a grape pedicel being 5-15 mm
    long and 1-2 mm thick (estimate).
    success_distance_m: how far the detached, held fruit must be from its rest centre for success (the task's motion).
    drop_distance_m: how far below its rest centre a detached, not held fruit counts as dropped.
    position_noise_m: uniform noise on the spawn position per axis, drawn from the env's rng (0: deterministic).
    mesh_turn_deg: turn of the tetrahedral mesh about the stem axis at spawn, degrees (0: the file's axes, which put a
    mesh node on a closing axis along x or y). The faceted mesh pinched at a node is in an unstable pose: the two stem
    anchors make a hinge along the stem, and as the hand pulls, the fruit snaps about it until an edge faces each pad
    (docs/notes/fruit-model.md); a turn by half the equator's node spacing starts it in that pose.
    grip_pole_rings: the mesh refined around its two nodes on the y axis (the detach tasks' closing axis; a
    subclass's ``grip_ring_axis`` may name another), so each
    pad presses a pole and a ring of 8 nodes around it (vt_gym.sim.tetmesh.grip_mesh; needs mesh_turn_deg 0); off
    by default here, on in the detach tasks' specs. Measured against the coarse mesh in docs/notes/fruit-model.md
    ("a ring around the grip poles"): 8-9 contact points per pad instead of 1-4; at 1/720 s a few grip-and-release
    trials go unstable, at 1/1440 s (the tasks' step) none does, and a control step costs 3-6 times as much.
    grip_ring_drop_m: with grip_pole_rings, where the ring lies: the surface this far below the pole's tangent plane
    (vt_gym.sim.tetmesh.GRIP_RING_DROP_M, 0.5 mm, fitted to the held fruits' drift). A deeper ring makes larger,
    better-shaped elements at the pole (fewer of Bullet's solver iterations, docs/performance.md) and touches the
    pads later.
    """

    pedicel_collides = False  # the single fruits' pedicels are visual only (nothing reaches them)
    # The mesh axis (0 x, 1 y, 2 z, before mesh_turn_deg) whose two pole nodes grip_pole_rings rings: the detach
    # tasks close along y.
    grip_ring_axis = 1

    # The keyword parameters (the env offers them as gym.make overrides; vt_gym.specs.task_spec reads this).
    PARAMETER_NAMES: tuple[str, ...] = tuple(f.name for f in fields(SoftFruitParams))
    # restoreState does not restore soft bodies: every episode despawns the last fruit and spawns a new one.
    restorable = False

    def __init__(self, **kwargs: Any) -> None:
        params = build_dataclass(SoftFruitParams, kwargs, "SoftFruit")
        preset = asdict(VARIETIES[params.variety])
        for name in self.PARAMETER_NAMES:  # every parameter becomes an attribute, None resolved to the variety's
            value = getattr(params, name)
            setattr(self, name, preset.get(name) if value is None else value)
        mesh_file = Path(self.mesh_file)
        if not mesh_file.is_absolute() and not mesh_file.is_file():
            try:
                mesh_file = asset_path("urdf", "fruits", str(mesh_file))  # a bare name means a shipped mesh
            except FileNotFoundError:
                raise ValueError(f"mesh_file {str(mesh_file)!r} is neither a file nor a mesh in urdf/fruits/") from None
        self.mesh_file: Path = mesh_file
        self.position_m = np.asarray(self.position_m)
        self.stem_direction = np.asarray(self.stem_direction)
        if not self.mesh_file.is_file():
            raise ValueError(f"mesh_file {str(self.mesh_file)!r} does not exist")
        if self.grip_pole_rings:  # refined (and cached) now, so that a mesh without pole nodes fails at gym.make
            try:
                self._mesh_for_spawn()
            except ValueError as error:
                raise ValueError(f"grip_pole_rings: mesh_file {str(self.mesh_file)!r} at semi_axes_m="
                                 f"{tuple(float(v) for v in self.semi_axes_m)} cannot be ringed at grip_ring_drop_m="
                                 f"{self.grip_ring_drop_m!r}: {error}; another grip_ring_drop_m in [0.0003, "
                                 f"0.0025] m, or grip_pole_rings=False (unringed), avoids it") from None
        self._stiction = PadStiction(self.stick_band_m_s) if self.stick_band_m_s > 0.0 else None
        self.uses_pad_touches = self._stiction is not None
        self.body_id: int = -1
        self.pedicel_id: int = -1  # the marker bodies, once spawned
        self.branch_id: int = -1
        self._client: BulletClient | None = None
        self._stability_trace: Callable[[int], None] | None = None
        self._reset_state()

    def _reset_state(self) -> None:
        self.detached = False
        self.damaged = False
        self.damage_cause = ""
        self.unstable = False
        self.unstable_cause = ""
        self.carried = False
        self.dropped = False
        self.held = False
        self.squeeze_force_n = 0.0
        self.peak_squeeze_force_n = 0.0
        self.stem_tension_n = 0.0
        self.peak_stem_tension_n = 0.0
        self.compression_strain = 0.0
        self.peak_compression_strain = 0.0
        self.deformation_m = 0.0
        self._closing_axis = np.array([0.0, 1.0, 0.0])
        self._closing_axis_in = self._closing_axis.copy()
        self._closing_axis_obj: object = None
        self._fingers_obj: object = None
        self._gel_span: tuple[float, ...] | None = None
        self._rest_extent_m = 2.0 * self.semi_axes_m[1]  # until spawn measures the mesh
        self._nodes_m: np.ndarray | None = None
        self._anchor_ids: list[int] = []
        if self._stiction is not None:
            self._stiction.reset()

    # ----------------------------------------------------------------------------------------------------- spawn
    def spawn(self, client: BulletClient, rng: np.random.Generator) -> None:
        """Load the fruit, anchor its stem and core to the world, add the pedicel and branch markers.

        Call after the world was reset with RESET_USE_DEFORMABLE_WORLD (soft bodies are not restored by
        restoreState, so every episode spawns a new fruit).
        """
        self._client = client
        self._reset_state()
        time_step_s = float(client.getPhysicsEngineParameters()["fixedTimeStep"])
        if self.damping_s < 0.5 * time_step_s:
            raise ValueError(f"damping_s must be >= time_step/2 = {0.5 * time_step_s:.5f} s for a stable FEM "
                             f"(Bullet integrates elasticity explicitly), got {self.damping_s}")
        centre = self.position_m.copy()
        if self.position_noise_m > 0.0:
            centre = centre + rng.uniform(-self.position_noise_m, self.position_noise_m, size=3)
        vtk_path, mesh = self._mesh_for_spawn()
        mu, lam = lame_for_bullet(self.young_modulus_pa, self.poisson_ratio)
        with quiet_c_stdout():
            # The explicit zero mass-spring keeps episodes reproducible. PyBullet's server reads the spring
            # stiffnesses of every loadSoftBody command (no flag guards them) and adds a spring force if they are > 0,
            # but pybullet fills them in only with useMassSpring=1; otherwise they are the bytes an earlier command
            # left in the client's command buffer. After a first episode those are the arm's velocity gains (the Kd
            # of dofs 9 and 10 of setJointMotorControlArray share their place), so every fruit a later reset spawned
            # had a 1 N/m spring and the episode differed from the same seed's first (tests/test_determinism.py).
            self.body_id = client.loadSoftBody(
                str(vtk_path), basePosition=centre.tolist(), baseOrientation=self._mesh_turn_xyzw(), mass=self.mass_kg,
                useNeoHookean=1, NeoHookeanMu=mu, NeoHookeanLambda=lam, NeoHookeanDamping=self.damping_s,
                useSelfCollision=0, useFaceContact=0, frictionCoeff=self.friction,
                collisionMargin=self.collision_margin_m, useMassSpring=1, springElasticStiffness=0.0,
                springDampingStiffness=0.0, useBendingSprings=0, springBendingStiffness=0.0,
                springDampingAllDirections=0)
        if self.body_id < 0:
            raise RuntimeError(f"loadSoftBody failed for {vtk_path}; is the world a deformable one?")
        # Bound once: on_physics_step reads the mesh every physics step, and BulletClient's attribute lookup costs
        # several microseconds a call.
        self._get_mesh = functools.partial(bound(client, "getMeshData"), self.body_id,
                                           flags=pybullet.MESH_DATA_SIMULATION_MESH)
        self._reset_mesh = functools.partial(bound(client, "resetMeshData"), self.body_id)
        client.addUserData(self.body_id, "young_modulus_pa", str(self.young_modulus_pa))
        client.addUserData(self.body_id, "poisson_ratio", str(self.poisson_ratio))
        # The DIGIT model splats nodes closer than this to its gel (PyBullet keeps soft nodes about one margin off a
        # rigid surface); without it the sensor assumes its default 0.5 mm and misses nodes resting 1 mm off the gel.
        client.addUserData(self.body_id, "collision_margin_m", str(self.collision_margin_m))
        nodes = self._read_nodes()
        self._rest_nodes_m = nodes.copy()
        self._rest_centre_m = nodes.mean(axis=0)
        self._settled_centre_m = self._rest_centre_m.copy()
        self._rest_box_diag_m = float(np.linalg.norm(nodes.max(axis=0) - nodes.min(axis=0)))
        self._tets = np.ascontiguousarray(mesh.tets, dtype=np.int64)
        self._distance_limit_sq = _UNSTABLE_DISTANCE_M**2
        self._span_limit_sq = (_UNSTABLE_BOX_GROWTH * self._rest_box_diag_m) ** 2
        # Anchored: the stem node (furthest along the stem direction, the mesh's pole for an axis-aligned stem) and the
        # centre node, standing for the pedicel's brush / the fruit's vascular core running into the fruit. One node
        # alone is a ball joint: the fruit tipped over on it within seconds (6 mm in 6 s).
        reach = (nodes - self._rest_centre_m) @ self.stem_direction
        stem_nodes = np.nonzero(reach >= reach.max() - 1e-9)[0]
        centre_node = int(np.argmin(np.linalg.norm(nodes - self._rest_centre_m, axis=1)))
        anchored = np.unique(np.append(stem_nodes, centre_node))
        self._anchored = np.ascontiguousarray(anchored, dtype=np.int64)
        self._anchor_ids = [int(client.createSoftBodyAnchor(self.body_id, int(i), -1, -1)) for i in anchored]
        self._reaction = AnchorReaction(nodes, mesh.tets, anchored, mu, lam, self.mass_kg / len(nodes))
        self._anchor_rest_m = nodes[anchored].copy()
        self._stem_offset_m = np.zeros(3)
        # Relaxation gain of the kinematic pedicel: the anchor step is stable while gain * (1 + K / k) < 2, K the
        # fruit's stiffness against moving its anchors; 10 E a is a generous bound on K (a the mean semi-axis).
        stiffness_bound = 10.0 * self.young_modulus_pa * float(np.mean(self.semi_axes_m))
        self._stem_gain = 0.5 / (1.0 + stiffness_bound / self.stem_stiffness_n_m)
        params = client.getPhysicsEngineParameters()
        self._gravity = np.array([params["gravityAccelerationX"], params["gravityAccelerationY"],
                                  params["gravityAccelerationZ"]])
        g_norm = float(np.linalg.norm(self._gravity))
        self._down = self._gravity / g_norm if g_norm > 0 else self.stem_direction.copy()
        self._down_xyz = tuple(self._down.tolist())
        self._stem_direction_xyz = tuple(float(v) for v in self.stem_direction)
        self._settled_centre_xyz = tuple(self._settled_centre_m.tolist())
        self._centre_m = np.empty(3)
        self._rest_extent_m = self.rest_diameter_along(self._closing_axis)
        self._lateral_limit_sq = max(self.semi_axes_m) ** 2
        self._add_markers(client, nodes[stem_nodes].mean(axis=0))
        self._nodes_m = nodes
        self._inv_n_nodes = 1.0 / len(nodes)
        self._vertex_rows = vertex_rows(len(nodes))

    def _mesh_for_spawn(self) -> tuple[Path, TetMesh]:
        """The VTK file to load and its mesh: the mesh file at the fruit's size, ringed if ``grip_pole_rings``."""
        return mesh_for(self.mesh_file, tuple(float(v) for v in self.semi_axes_m),
                        self.grip_ring_axis if self.grip_pole_rings else None, float(self.grip_ring_drop_m))

    def _mesh_turn_xyzw(self) -> list[float]:
        """The spawn orientation: ``mesh_turn_deg`` about the stem axis, as a quaternion (x, y, z, w)."""
        half = math.radians(self.mesh_turn_deg) / 2.0
        return [float(v) + 0.0 for v in (*(self.stem_direction * math.sin(half)), math.cos(half))]  # + 0.0: no -0.0

    def _add_markers(self, client: BulletClient, stem_point_m: np.ndarray) -> None:
        """Static pedicel and branch bodies: the scene a camera (or a person) sees. Collision-free unless the class
        says ``pedicel_collides`` (a bunch's berry: its pedicel is an obstacle for the hand)."""
        quat = quat_z_to(self.stem_direction)
        pedicel_centre = stem_point_m + self.stem_direction * (self.pedicel_length_m / 2.0)
        vis = client.createVisualShape(pybullet.GEOM_CYLINDER, radius=self.pedicel_radius_m,
                                       length=self.pedicel_length_m, rgbaColor=[0.45, 0.6, 0.25, 1.0])
        col = (client.createCollisionShape(pybullet.GEOM_CYLINDER, radius=self.pedicel_radius_m,
                                           height=self.pedicel_length_m) if self.pedicel_collides else -1)
        self.pedicel_id = client.createMultiBody(baseMass=0.0, baseCollisionShapeIndex=col, baseVisualShapeIndex=vis,
                                                 basePosition=pedicel_centre.tolist(), baseOrientation=quat)
        self._add_branch(client, stem_point_m)

    def _add_branch(self, client: BulletClient, stem_point_m: np.ndarray) -> None:
        """The visual branch the pedicel hangs from (a bunch draws its own rachis instead)."""
        branch_centre = stem_point_m + self.stem_direction * (self.pedicel_length_m + self.branch_radius_m)
        # The branch runs across the stem, along the world axis most perpendicular to it.
        across = np.eye(3)[int(np.argmin(np.abs(self.stem_direction)))]
        across = across - (across @ self.stem_direction) * self.stem_direction
        vis = client.createVisualShape(pybullet.GEOM_CYLINDER, radius=self.branch_radius_m,
                                       length=self.branch_length_m, rgbaColor=[0.4, 0.3, 0.2, 1.0])
        self.branch_id = client.createMultiBody(baseMass=0.0, baseCollisionShapeIndex=-1, baseVisualShapeIndex=vis,
                                                basePosition=branch_centre.tolist(),
                                                baseOrientation=quat_z_to(across / np.linalg.norm(across)))

    def despawn(self) -> None:
        """Remove the fruit, its anchors and its markers from the world (the scene spawns a new fruit next)."""
        client = self._client
        if client is None:
            return
        for anchor in self._anchor_ids:  # before the body: an anchor refers to one of its nodes
            client.removeConstraint(anchor)
        self._anchor_ids = []
        for body in (self.body_id, self.pedicel_id, self.branch_id):
            if body >= 0:
                client.removeBody(body)
        self.body_id = self.pedicel_id = self.branch_id = -1
        self._client = None

    def _read_nodes(self) -> np.ndarray:
        assert self._client is not None
        _, verts = self._get_mesh()
        return np.array(verts, dtype=float)

    def mark_rest(self) -> None:
        """Called by the env after its settling steps: the sagged centre becomes the reference for moved/dropped.

        The FEM reference (undeformed nodes, rest diameters) stays the spawn-time mesh.
        """
        if self._client is not None and not self.unstable:
            nodes = self._read_nodes()
            if self._check_stable(nodes):
                self._nodes_m = nodes
                self._settled_centre_m = nodes.mean(axis=0)
                self._settled_centre_xyz = tuple(self._settled_centre_m.tolist())

    # ----------------------------------------------------------------------------------------------- accessors
    def parameter_value(self, name: str) -> Any:
        """A keyword parameter's value (every one is an attribute, the variety's default resolved)."""
        return getattr(self, name, None)

    def grasped_body(self) -> int:
        return self.body_id

    def grasp_point(self) -> np.ndarray:
        """The fruit centre (current centroid once spawned)."""
        if self._nodes_m is None:
            return self.position_m.copy()
        return self._nodes_m.mean(axis=0)

    def rest_diameter_along(self, axis: np.ndarray) -> float:
        """Extent of the undeformed fruit along a world axis, metres."""
        a = np.asarray(axis, dtype=float)
        a = a / np.linalg.norm(a)
        proj = (self._rest_nodes_m - self._rest_centre_m) @ a
        return float(proj.max() - proj.min())

    @property
    def rest_diameter_m(self) -> float:
        """Rest extent along the last closing axis seen (world y before the first grip reading)."""
        return self._rest_extent_m

    def current_strain(self, axis: np.ndarray | None = None) -> float:
        """Compression strain along ``axis`` (default: the last closing axis): 1 - extent / rest extent."""
        a = self._closing_axis if axis is None else np.asarray(axis, dtype=float) / np.linalg.norm(axis)
        if self._nodes_m is None:
            return 0.0
        proj = self._nodes_m @ a
        return 1.0 - float(proj.max() - proj.min()) / self.rest_diameter_along(a)

    def nodes_m(self) -> np.ndarray:
        """Current positions of the simulation-mesh nodes (N, 3), metres (a copy)."""
        return np.array(self._nodes_m, dtype=float) if self._nodes_m is not None else np.zeros((0, 3))

    def material_pose(self) -> None:
        """None: an FEM body has no rigid pose (the slip ground truth differences its nodes instead)."""
        return None

    def material_nodes_m(self) -> np.ndarray | None:
        """The nodes read at the last physics substep (not a copy: read-only), None before a spawn or once unstable."""
        if self._client is None or self.unstable:
            return None
        return self._nodes_m

    # --------------------------------------------------------------------------------------------- per substep
    def on_physics_step(self, grip: GripState, dt: float) -> None:
        """Read the mesh and update stem load, detachment, compression, damage, held/carried/dropped, stability.

        Every physics step, all checks (the break tests need their per-step peaks): the mesh work is compiled passes
        (stability, stem relaxation, centre) and the grip geometry, which changes once per control step, is
        prepared when a new grip arrives.
        """
        if self._client is None or self.unstable:
            return
        nodes = self._read_nodes()
        if not self._check_stable(nodes):
            return
        stuck = self._stiction is not None and grip.pad_touches is not None and self._stiction.apply(
            nodes, grip.pad_touches, dt)
        self._nodes_m = nodes
        if grip.closing_axis is not self._closing_axis_obj or grip.finger_positions is not self._fingers_obj:
            self._take_grip_geometry(grip)
        forces = grip.normal_forces_n
        if type(forces) is np.ndarray and forces.shape == (2,) and forces.dtype == np.float64:
            left_n, right_n = forces.tolist()
            self.squeeze_force_n = ((0.0 + left_n) + right_n) / 2  # NumPy's order for sum()
            both_press = left_n > _HELD_FORCE_N and right_n > _HELD_FORCE_N  # False with a NaN, as min() is
        else:
            forces = np.asarray(forces, dtype=float)
            self.squeeze_force_n = float(forces.sum()) / forces.size if forces.size else 0.0
            both_press = forces.size == 2 and float(forces.min()) > _HELD_FORCE_N
        self.peak_squeeze_force_n = max(self.peak_squeeze_force_n, self.squeeze_force_n)

        if not self.detached:
            self._move_stem(nodes)  # writes every node back, the stuck ones with them
            if self.stem_tension_n > self.detach_force_n:
                for anchor in self._anchor_ids:
                    self._client.removeConstraint(anchor)
                self._anchor_ids = []
                self.detached = True
                self.stem_tension_n = 0.0
        elif stuck:
            self._write_nodes(nodes)

        proj = nodes @ self._closing_axis
        strain = 1.0 - float(proj.max() - proj.min()) / self._rest_extent_m
        self.compression_strain = strain
        self.peak_compression_strain = max(self.peak_compression_strain, strain)
        self.deformation_m = strain * self._rest_extent_m
        if strain > self.burst_strain and not self.damage_cause.startswith("burst"):
            self.damaged = True
            self.damage_cause = f"burst: compression strain {strain:.3f} > limit {self.burst_strain:.3f}"
        elif self.bruise_strain is not None and strain > self.bruise_strain and not self.damaged:
            self.damaged = True
            self.damage_cause = f"bruise: compression strain {strain:.3f} > limit {self.bruise_strain:.3f}"

        centre = self._centre_m
        node_centre(nodes, self._inv_n_nodes, centre)
        self.held = self._between_fingers(centre) and (both_press or strain > _HELD_STRAIN)
        if self.detached:
            cx, cy, cz = centre.tolist()
            sx, sy, sz = self._settled_centre_xyz
            ox, oy, oz = cx - sx, cy - sy, cz - sz
            if self.held and math.sqrt(ox * ox + oy * oy + oz * oz) >= self.success_distance_m:
                self.carried = True
            dx, dy, dz = self._down_xyz
            if not self.held and ox * dx + oy * dy + oz * dz > self.drop_distance_m:
                self.dropped = True

    def _take_grip_geometry(self, grip: GripState) -> None:
        """The closing axis and the gels' span of a new grip (the env hands over new arrays once per control step).

        The same objects are taken as unchanged: an array mutated in place would not be seen.
        """
        if grip.closing_axis is not self._closing_axis_obj:
            self._closing_axis_obj = grip.closing_axis
            axis = np.asarray(grip.closing_axis, dtype=float)
            norm = math.sqrt(float(axis @ axis))
            if norm > 1e-9 and not np.array_equal(axis, self._closing_axis_in):
                self._closing_axis_in = axis.copy()
                self._closing_axis = axis / norm
                self._rest_extent_m = self.rest_diameter_along(self._closing_axis)
        self._fingers_obj = grip.finger_positions
        self._gel_span = None
        gels = np.asarray(grip.finger_positions, dtype=float)
        if gels.shape == (2, 3):
            span = gels[1] - gels[0]
            length = math.sqrt(float(span @ span))
            if length >= 1e-9:
                self._gel_span = (*gels[0].tolist(), *span.tolist(), length)

    def _move_stem(self, nodes: np.ndarray) -> None:
        """Pedicel compliance: relax the anchored nodes towards where the stem spring balances the fruit's pull.

        The anchors are world-fixed (infinite-mass) nodes, moved kinematically with resetMeshData; the tension the
        stem carries is that of the spring, k * offset, along the stem (> 0: it pulls the fruit back).
        """
        assert self._client is not None
        r = self._reaction
        offset = self._stem_offset_m
        relax_stem(nodes, r.tets, r.dm_inv, r.g, r.mu, r.lam, r.anchored_mass_kg, self._gravity,
                    self.stem_stiffness_n_m, self._stem_gain, offset, self._anchored, self._anchor_rest_m)
        self._write_nodes(nodes)
        ox, oy, oz = offset.tolist()
        sx, sy, sz = self._stem_direction_xyz
        self.stem_tension_n = -self.stem_stiffness_n_m * (ox * sx + oy * sy + oz * sz)
        self.peak_stem_tension_n = max(self.peak_stem_tension_n, self.stem_tension_n)

    def _write_nodes(self, nodes: np.ndarray) -> None:
        """Set the simulation mesh's node positions (their velocities stay the simulation's)."""
        # PyBullet 3.2.7's resetMeshData keeps two references to the vertex sequence and to each of its rows
        # (a fresh nodes.tolist() leaked about 4.4 kB per call): the same lists, refilled, leak nothing.
        # Filled right before the call (the lists are shared by every fruit of this thread with as many nodes).
        rows = self._vertex_rows
        for row, xyz in zip(rows, nodes.tolist()):
            row[:] = xyz
        self._reset_mesh(vertices=rows)

    def _between_fingers(self, centre: np.ndarray) -> bool:
        """Fruit centre between the two gel centres along the closing axis, and not beside them."""
        if self._gel_span is None:
            return False
        gx, gy, gz, ax, ay, az, length = self._gel_span
        cx, cy, cz = centre.tolist()
        rx, ry, rz = cx - gx, cy - gy, cz - gz
        s = (rx * ax + ry * ay + rz * az) / length
        lateral_sq = (rx * rx + ry * ry + rz * rz) - s * s
        return 0.0 < s < length and lateral_sq < self._lateral_limit_sq

    def trace_stability(self, record: Callable[[int], None] | None) -> None:
        """Diagnostics only (``python -m vt_gym.bench.fem_stability``): every physics step's stability code (0 stable,
        else an index into the unstable causes; INVERTED_CODE for an inverted tetrahedron) goes to ``record``, and an
        inverted tetrahedron no longer ends the fruit, so that one can see whether the mesh recovers. Non-finite,
        runaway and grown meshes still latch. ``None`` restores the env's check."""
        self._stability_trace = record

    def _check_stable(self, nodes: np.ndarray) -> bool:
        """NaN, runaway or inverted mesh -> unstable (latched). The distance test uses the bounding box's far corner."""
        if nodes.shape != self._rest_nodes_m.shape:
            code = 1
        else:
            code = stability_code(nodes, self._tets, self._rest_centre_m, self._distance_limit_sq, self._span_limit_sq)
        if self._stability_trace is not None:
            self._stability_trace(code)
            if code == INVERTED_CODE:
                return True
        if code:
            self._mark_unstable(code)
            return False
        return True

    def _mark_unstable(self, code: int) -> None:
        self.unstable = True
        self.unstable_cause = _UNSTABLE_CAUSES[code]

    def status(self) -> ObjectStatus:
        """Events and measurements for the task's success test and the env's info."""
        return ObjectStatus(
            carried=self.carried and not self.unstable,
            damaged=self.damaged,
            damage_cause=self.damage_cause,
            dropped=self.dropped,
            unstable=self.unstable,
            squeeze_force_n=self.squeeze_force_n,
            peak_squeeze_force_n=self.peak_squeeze_force_n,
            compression_strain=self.compression_strain,
            extra={
                "detached": float(self.detached),
                "held": float(self.held),
                "stem_tension_n": self.stem_tension_n,
                "peak_stem_tension_n": self.peak_stem_tension_n,
                "peak_compression_strain": self.peak_compression_strain,
                "deformation_m": self.deformation_m,
                "rest_diameter_m": self.rest_diameter_m,
            },
        )


def quat_z_to(direction: np.ndarray) -> list[float]:
    """Quaternion (x, y, z, w) rotating +z onto a unit vector (cylinders are built along z)."""
    z = np.array([0.0, 0.0, 1.0])
    d = np.asarray(direction, dtype=float)
    axis = np.cross(z, d)
    s = float(np.linalg.norm(axis))
    c = float(z @ d)
    if s < 1e-9:
        return [0.0, 0.0, 0.0, 1.0] if c > 0 else [1.0, 0.0, 0.0, 0.0]
    axis = axis / s
    half = math.atan2(s, c) / 2.0
    return [*(axis * math.sin(half)).tolist(), math.cos(half)]
