"""Real FEM tests of the soft fruit: two rigid box fingers squeeze, release and pull a berry on its stem.

Every test builds its own PyBullet DIRECT client in a deformable world (never the global pybullet state). The
fingers are 18 x 24 mm boxes (the DIGIT gel pad), dynamic multibodies held by a JOINT_FIXED constraint to the world
whose pivot is moved each physics step with a force limit, like a position-controlled gripper.
"""

from __future__ import annotations

import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pybullet
import pytest
from pybullet_utils.bullet_client import BulletClient

import vt_gym  # noqa: F401 - registers the env ids
from vt_gym.sim.client import PhysicsConfig, build_world
from vt_gym.sim.fruits import VARIETIES, SoftFruit
from vt_gym.sim.fruits.mesh_cache import mesh_for
from vt_gym.sim.objects_base import GripState
from vt_gym.sim.tetmesh import (
    GRIP_RING_DROP_M,
    SHIPPED_MESHES,
    TetMesh,
    check_mesh,
    ellipsoid_mesh,
    grip_mesh,
    read_vtk,
    refine_pole,
    shape_quality,
    signed_volumes_m3,
    surface_nodes,
    write_vtk,
)

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

REPO = Path(__file__).resolve().parents[1]
FINGER_HALF_EXTENTS_M = np.array([0.009, 0.005, 0.012])  # 18 mm (x) by 24 mm (z) face, 10 mm thick (y)
TIME_STEP_S = 1.0 / 720.0  # the detach tasks' physics step (envs/detach_*.toml)


class FingerRig:
    """A fruit between two box fingers closing along world y, moved kinematically by force-limited constraints."""

    def __init__(self, max_force_n: float = 20.0, **fruit_kwargs: object) -> None:
        self.client = BulletClient(connection_mode=pybullet.DIRECT)
        build_world(self.client, PhysicsConfig(time_step_s=TIME_STEP_S, substeps=12, deformable=True))
        self.fruit = SoftFruit(**fruit_kwargs)
        self.fruit.spawn(self.client, np.random.default_rng(0))
        self.centre = self.fruit.grasp_point()
        self.half_width_m = self.fruit.rest_diameter_along(np.array([0.0, 1.0, 0.0])) / 2.0
        self.gap_m = self.half_width_m + 0.0005  # distance of each gel face from the fruit centre
        self.z_m = float(self.centre[2])
        self.max_force_n = max_force_n
        shape = self.client.createCollisionShape(pybullet.GEOM_BOX, halfExtents=FINGER_HALF_EXTENTS_M.tolist())
        self.fingers: list[int] = []
        self.constraints: list[int] = []
        for side in (-1, 1):
            pos = self._target(side)
            finger = self.client.createMultiBody(baseMass=0.05, baseCollisionShapeIndex=shape, basePosition=pos)
            self.client.changeDynamics(finger, -1, lateralFriction=1.0)
            cid = self.client.createConstraint(finger, -1, -1, -1, pybullet.JOINT_FIXED, [0, 0, 0], [0, 0, 0], pos)
            self.client.changeConstraint(cid, maxForce=max_force_n)
            self.fingers.append(finger)
            self.constraints.append(cid)

    def _target(self, side: int) -> list[float]:
        return [float(self.centre[0]), float(self.centre[1] + side * (self.gap_m + FINGER_HALF_EXTENTS_M[1])),
                self.z_m]

    def grip(self) -> GripState:
        pos = [np.array(self.client.getBasePositionAndOrientation(f)[0]) for f in self.fingers]
        offset = np.array([0.0, FINGER_HALF_EXTENTS_M[1], 0.0])
        forces = [sum(cp[9] for cp in self.client.getContactPoints(self.fruit.body_id, f)) for f in self.fingers]
        return GripState(normal_forces_n=np.array(forces), closing_axis=np.array([0.0, 1.0, 0.0]),
                         finger_positions=np.array([pos[0] + offset, pos[1] - offset]))

    def step(self, n: int = 1) -> None:
        for _ in range(n):
            for cid, side in zip(self.constraints, (-1, 1)):
                self.client.changeConstraint(cid, jointChildPivot=self._target(side), maxForce=self.max_force_n)
            self.client.stepSimulation()
            self.fruit.on_physics_step(self.grip(), TIME_STEP_S)

    def move(self, gap_m: float | None = None, dz_m: float = 0.0, duration_s: float = 1.0) -> None:
        """Move both fingers linearly to a new gel-face distance and height over ``duration_s``."""
        g0, z0 = self.gap_m, self.z_m
        g1 = g0 if gap_m is None else gap_m
        n = max(1, round(duration_s / TIME_STEP_S))
        for i in range(n):
            a = (i + 1) / n
            self.gap_m = g0 + (g1 - g0) * a
            self.z_m = z0 + dz_m * a
            self.step()

    def close(self) -> None:
        self.client.disconnect()


@pytest.fixture
def rig_factory():
    rigs: list[FingerRig] = []

    def make(**kwargs: object) -> FingerRig:
        rig = FingerRig(**kwargs)
        rigs.append(rig)
        return rig

    yield make
    for rig in rigs:
        rig.close()


# --------------------------------------------------------------------------------------------------------- meshes
@pytest.mark.parametrize("name", sorted(SHIPPED_MESHES))
def test_shipped_meshes_are_positively_oriented(name: str) -> None:
    mesh = read_vtk(REPO / "urdf" / "fruits" / name)
    assert mesh.n_tets > 0
    assert np.all(signed_volumes_m3(mesh.nodes_m, mesh.tets) > 0.0)
    check_mesh(mesh)
    extent = (mesh.nodes_m.max(axis=0) - mesh.nodes_m.min(axis=0)) / 2.0
    np.testing.assert_allclose(extent, SHIPPED_MESHES[name], rtol=1e-6)


def test_mesh_generation_is_deterministic(tmp_path: Path) -> None:
    for name, axes in SHIPPED_MESHES.items():
        written = write_vtk(ellipsoid_mesh(axes), tmp_path / name).read_text()
        shipped = (REPO / "urdf" / "fruits" / name).read_text()
        assert written.splitlines()[2:] == shipped.splitlines()[2:], name  # all but the title line
    for divisions in (2, 3, 4):
        mesh = ellipsoid_mesh((0.01, 0.012, 0.009), divisions)
        assert mesh.n_nodes == (divisions + 1) ** 3
        assert np.all(signed_volumes_m3(mesh.nodes_m, mesh.tets) > 0.0)


@pytest.mark.parametrize("name", sorted(SHIPPED_MESHES))
@pytest.mark.parametrize("axis", [0, 1])
@pytest.mark.parametrize("drop_m", [GRIP_RING_DROP_M, 0.0003, 0.0025])  # the default and SoftFruit's range ends
def test_a_grip_mesh_rings_each_pole_on_the_closing_axis_at_the_drop(name: str, axis: int, drop_m: float) -> None:
    axes = np.asarray(SHIPPED_MESHES[name])
    coarse = read_vtk(REPO / "urdf" / "fruits" / name)
    mesh = grip_mesh(coarse, SHIPPED_MESHES[name], axis, drop_m)
    check_mesh(mesh)
    np.testing.assert_array_equal(mesh.nodes_m[:coarse.n_nodes], coarse.nodes_m)  # the coarse nodes stay first
    added = mesh.nodes_m[coarse.n_nodes:]
    on_surface = np.isin(np.arange(coarse.n_nodes, mesh.n_nodes), surface_nodes(mesh))
    for sign in (1, -1):
        on_side = np.sign(added[:, axis]) == sign
        side = added[on_side]
        ring = added[on_side & on_surface]
        assert len(ring) >= 8, "a ring of surface nodes around the pole"
        np.testing.assert_allclose(np.sum((ring / axes) ** 2, axis=1), 1.0, rtol=1e-9)  # on the ellipsoid
        np.testing.assert_allclose(axes[axis] - sign * ring[:, axis], drop_m, rtol=1e-6)
        assert len(side) == len(ring) + 1, "and one node inside, on the pole's edge to the centre"
    # every tetrahedron at a pole became four (a small one at the pole and a prism cut in three)
    poles = [int(np.argmin(np.linalg.norm(coarse.nodes_m - sign * axes * np.eye(3)[axis], axis=1))) for sign in (1, -1)]
    at_poles = int(np.count_nonzero(np.isin(coarse.tets, poles).any(axis=1)))
    assert mesh.n_tets == coarse.n_tets + 3 * at_poles
    volume = signed_volumes_m3(mesh.nodes_m, mesh.tets).sum()
    assert signed_volumes_m3(coarse.nodes_m, coarse.tets).sum() <= volume <= 4.0 / 3.0 * np.pi * np.prod(axes)


def test_shape_quality_is_one_for_the_regular_tetrahedron_and_small_for_a_sliver() -> None:
    regular = np.array([[1.0, 1.0, 1.0], [1.0, -1.0, -1.0], [-1.0, 1.0, -1.0], [-1.0, -1.0, 1.0]])
    sliver = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 1.0, 0.01]])
    tets = np.array([[0, 1, 2, 3]])
    assert shape_quality(TetMesh(regular, tets))[0] == pytest.approx(1.0)
    assert shape_quality(TetMesh(sliver, tets))[0] < 0.1
    with pytest.raises(ValueError, match="shape quality"):
        check_mesh(TetMesh(sliver, tets))


def test_refine_pole_refuses_what_it_cannot_ring() -> None:
    axes = (0.01, 0.012, 0.009)
    coarse = ellipsoid_mesh(axes)
    with pytest.raises(ValueError, match="axis 3"):
        refine_pole(coarse, axes, 3, 1)
    with pytest.raises(ValueError, match="deeper than"):
        refine_pole(coarse, axes, 1, 1, drop_m=0.02)
    with pytest.raises(ValueError, match="no node on its pole"):
        refine_pole(coarse, (0.01, 0.013, 0.009), 1, 1)


# ----------------------------------------------------------------------------------------------------- parameters
def test_grip_pole_rings_are_checked_at_construction(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="grip_pole_rings needs mesh_turn_deg = 0"):
        gym.make("vt_gym/DetachWhiteGrape-v0", mesh_turn_deg=22.5)  # the task rings its mesh
    with pytest.raises(ValueError, match=r"semi_axes_m=\(0\.1, 0\.1, 0\.1\) cannot be ringed.*grip_pole_rings=False"):
        gym.make("vt_gym/DetachTomato-v0", semi_axes_m=(0.1, 0.1, 0.1))
    with pytest.raises(ValueError, match="grip_pole_rings must be"):
        SoftFruit(variety="tomato", grip_pole_rings="yes")
    turn = np.radians(10.0)
    rotation = np.array([[np.cos(turn), -np.sin(turn), 0.0], [np.sin(turn), np.cos(turn), 0.0], [0.0, 0.0, 1.0]])
    coarse = ellipsoid_mesh(VARIETIES["tomato"].semi_axes_m)
    turned = write_vtk(TetMesh(coarse.nodes_m @ rotation.T, coarse.tets), tmp_path / "turned.vtk")
    with pytest.raises(ValueError, match="cannot be ringed at grip_ring_drop_m=0.0005: the mesh has no node on its "
                                         "pole"):
        SoftFruit(variety="tomato", mesh_file=str(turned), grip_pole_rings=True)
    with pytest.raises(ValueError, match=r"cannot be ringed at grip_ring_drop_m=0.0025: drop_m 0.0025 m is deeper than "
                                         r"the pole's neighbour node \d+; another grip_ring_drop_m"):
        gym.make("vt_gym/DetachWhiteGrape-v0", grip_ring_drop_m=0.0025, semi_axes_m=(0.006, 0.006, 0.007))


def test_a_deeper_ring_is_spawned_from_a_mesh_file_of_its_own() -> None:
    """The ring's drop is part of the cached mesh's identity: the fruit spawns the nodes its ring puts 1.5 mm below
    the poles, and the default ring's file (the tasks' default) is not overwritten by it."""
    axes = VARIETIES["white_grape"].semi_axes_m
    default_path, _ = mesh_for(REPO / "urdf" / "fruits" / "grape_white.vtk", axes, 1)
    env = gym.make("vt_gym/DetachWhiteGrape-v0", tactile_enabled=False, grip_ring_drop_m=0.0015)
    try:
        env.reset(seed=0)
        fruit = env.unwrapped.scene.object
        path, mesh = fruit._mesh_for_spawn()
        assert path != default_path and read_vtk(path).n_nodes == read_vtk(default_path).n_nodes == 45
        # the two poles, then the 2 x 8 ring nodes on the surface: in the file, and in the spawned (settled) fruit
        np.testing.assert_allclose(np.sort(np.abs(read_vtk(path).nodes_m[:, 1]))[-18:-2], axes[1] - 0.0015, rtol=1e-6)
        spawned = fruit.nodes_m()[:, 1] - fruit.nodes_m()[:, 1].mean()
        np.testing.assert_allclose(np.sort(np.abs(spawned))[-18:-2], axes[1] - 0.0015, atol=2e-5)
    finally:
        env.close()
    np.testing.assert_allclose(np.sort(np.abs(read_vtk(default_path).nodes_m[:, 1]))[-18:-2],
                               axes[1] - GRIP_RING_DROP_M, rtol=1e-6)


@pytest.mark.parametrize(("rings", "node_count"), [(True, 27 + 2 * 9), (False, 27)])
def test_the_detach_tasks_spawn_the_ringed_mesh_unless_asked_not_to(rings: bool, node_count: int) -> None:
    env = gym.make("vt_gym/DetachTomato-v0", tactile_enabled=False, **({} if rings else {"grip_pole_rings": False}))
    try:
        env.reset(seed=0)
        nodes = env.unwrapped.scene.object.nodes_m()
        assert nodes.shape == (node_count, 3)
        assert env.unwrapped.scene.object.status().unstable is False
    finally:
        env.close()


def test_unknown_and_out_of_range_parameters_are_rejected() -> None:
    with pytest.raises(TypeError, match="allowed"):
        SoftFruit(variety="white_grape", youngs_modulus=1.0)
    with pytest.raises(ValueError, match="young_modulus_pa"):
        SoftFruit(young_modulus_pa=-5.0)
    with pytest.raises(ValueError, match="poisson_ratio"):
        SoftFruit(poisson_ratio=0.5)
    with pytest.raises(ValueError, match="variety"):
        SoftFruit(variety="banana")
    with pytest.raises(ValueError, match="bruise_strain"):
        SoftFruit(burst_strain=0.2, bruise_strain=0.3)
    for band in (-0.001, 0.1, float("nan")):
        with pytest.raises(ValueError, match="stick_band_m_s"):
            SoftFruit(stick_band_m_s=band)


def test_the_stick_band_is_on_by_default_and_off_at_zero() -> None:
    assert SoftFruit().uses_pad_touches and SoftFruit(stick_band_m_s=0.0).uses_pad_touches is False


def test_damping_below_half_a_time_step_is_refused() -> None:
    client = BulletClient(connection_mode=pybullet.DIRECT)
    try:
        build_world(client, PhysicsConfig(time_step_s=1.0 / 120.0, substeps=2, deformable=True))
        with pytest.raises(ValueError, match="damping_s"):
            SoftFruit(damping_s=0.002).spawn(client, np.random.default_rng(0))
    finally:
        client.disconnect()


@pytest.mark.parametrize("task", ["detach_tomato", "detach_white_grape", "detach_black_grape"])
def test_task_specs_construct_the_fruit(task: str) -> None:
    spec = tomllib.loads((REPO / "envs" / f"{task}.toml").read_text())
    physics = spec["physics"]
    assert physics["substeps"] * physics["time_step_s"] == pytest.approx(1.0 / 60.0, abs=1e-12)
    obj = dict(spec["object"])
    assert obj.pop("type") == "soft_fruit"
    fruit = SoftFruit(**obj)
    preset = VARIETIES[fruit.variety]
    assert fruit.detach_force_n == preset.detach_force_n
    assert fruit.young_modulus_pa == preset.young_modulus_pa


# ----------------------------------------------------------------------------------------------------------- FEM
def test_stem_carries_the_weight_at_rest(rig_factory) -> None:
    rig = rig_factory(variety="white_grape")
    rig.move(gap_m=rig.half_width_m + 0.01, duration_s=0.3)  # fingers away
    status = rig.fruit.status()
    weight_n = rig.fruit.mass_kg * 9.81
    # The stem (below) pushes the berry up with its weight: a negative tension.
    assert status.extra["stem_tension_n"] == pytest.approx(-weight_n, rel=0.02)
    assert not status.extra["detached"] and not status.unstable


def test_squeezed_grape_deforms_and_recovers(rig_factory) -> None:
    rig = rig_factory(variety="white_grape")
    rig.move(gap_m=rig.half_width_m - 0.002, duration_s=1.0)
    rig.step(90)
    squeezed = rig.fruit.status()
    assert 0.10 < squeezed.compression_strain < 0.25
    assert squeezed.extra["deformation_m"] == pytest.approx(squeezed.compression_strain * rig.fruit.rest_diameter_m)
    assert not squeezed.damaged
    rig.move(gap_m=rig.half_width_m + 0.004, duration_s=0.5)
    rig.step(180)
    released = rig.fruit.status()
    assert abs(released.compression_strain) < 0.01
    assert not released.damaged and not released.unstable and not released.extra["detached"]


def test_squeezed_past_its_limit_it_bursts_and_stays_burst(rig_factory) -> None:
    rig = rig_factory(variety="white_grape", burst_strain=0.15)
    rig.move(gap_m=rig.half_width_m - 0.0025, duration_s=1.0)
    burst = rig.fruit.status()
    assert burst.damaged and burst.damage_cause.startswith("burst: compression strain")
    assert "> limit 0.150" in burst.damage_cause
    rig.move(gap_m=rig.half_width_m + 0.004, duration_s=0.5)
    rig.step(60)
    after = rig.fruit.status()
    assert after.compression_strain < 0.01
    assert after.damaged and after.damage_cause == burst.damage_cause


@pytest.mark.episode
@pytest.mark.parametrize("variety", ["white_grape", "black_grape"])
def test_firm_grip_pull_detaches_the_grape(rig_factory, variety: str) -> None:
    rig = rig_factory(variety=variety)
    rig.move(gap_m=rig.half_width_m - 0.0025, duration_s=1.0)
    rest_z = rig.fruit.grasp_point()[2]
    rig.move(dz_m=0.04, duration_s=4.0)  # 1 cm/s up, the stem below
    status = rig.fruit.status()
    assert status.extra["detached"] == 1.0
    assert status.extra["peak_stem_tension_n"] >= rig.fruit.detach_force_n
    assert status.carried and status.extra["held"] == 1.0
    assert rig.fruit.grasp_point()[2] - rest_z > 0.03
    assert not status.damaged and not status.unstable and not status.dropped


def test_loose_grip_slips_and_the_grape_stays_on_its_stem(rig_factory) -> None:
    rig = rig_factory(variety="white_grape")
    rig.move(gap_m=rig.half_width_m + 0.0006, duration_s=0.5)  # gels barely touching (inside the 1 mm margin)
    start = rig.fruit.grasp_point()
    rig.move(dz_m=0.03, duration_s=3.0)
    status = rig.fruit.status()
    assert status.extra["detached"] == 0.0
    assert status.extra["peak_stem_tension_n"] < rig.fruit.detach_force_n
    assert np.linalg.norm(rig.fruit.grasp_point() - start) < 0.005
    assert not status.carried
    assert not status.unstable


@pytest.mark.episode
def test_released_after_detaching_it_drops(rig_factory) -> None:
    rig = rig_factory(variety="white_grape")
    rig.move(gap_m=rig.half_width_m - 0.0025, duration_s=1.0)
    rig.move(dz_m=0.02, duration_s=2.0)
    assert rig.fruit.detached
    rig.move(gap_m=rig.half_width_m + 0.01, duration_s=0.1)
    rig.step(round(0.3 / TIME_STEP_S))
    assert rig.fruit.status().dropped


@pytest.mark.episode
def test_tomato_detaches_with_a_firm_grip(rig_factory) -> None:
    rig = rig_factory(variety="tomato")
    rig.move(gap_m=rig.half_width_m - 0.004, duration_s=1.0)
    rig.move(dz_m=0.04, duration_s=4.0)
    status = rig.fruit.status()
    assert status.extra["detached"] == 1.0 and status.carried
    assert not status.damaged and not status.unstable


@pytest.mark.episode
def test_same_scene_twice_gives_identical_vertices(rig_factory) -> None:
    runs = []
    for _ in range(2):
        rig = rig_factory(variety="black_grape")
        rig.move(gap_m=rig.half_width_m - 0.002, duration_s=0.5)
        rig.move(dz_m=0.005, duration_s=0.5)
        runs.append(rig.fruit.nodes_m())
    assert runs[0].shape == (27, 3)
    assert np.array_equal(runs[0], runs[1])


def test_young_modulus_is_published_for_the_tactile_sensor(rig_factory) -> None:
    rig = rig_factory(variety="black_grape")
    client, body = rig.client, rig.fruit.body_id
    uid = client.getUserDataId(body, "young_modulus_pa")
    assert float(client.getUserData(uid)) == VARIETIES["black_grape"].young_modulus_pa


def test_collision_margin_is_published_for_the_tactile_sensor(rig_factory) -> None:
    # PyBullet keeps soft nodes one collision margin off the gel; the DIGIT model must know that margin or it sees
    # no imprint of a fruit resting on it (its default is 0.5 mm, the fruit's 1 mm).
    rig = rig_factory(variety="white_grape", collision_margin_m=0.0015)
    client, body = rig.client, rig.fruit.body_id
    uid = client.getUserDataId(body, "collision_margin_m")
    assert float(client.getUserData(uid)) == 0.0015


# -------------------------------------------------------------------------------------------- stability tracing
def _invert_one_tetrahedron(rig: FingerRig) -> None:
    """Mirror a node of a tetrahedron through the plane of its other three: that element is inside out (the node is
    not one of the stem's anchored nodes, which the stem puts back every step)."""
    fruit = rig.fruit
    nodes = fruit.nodes_m().copy()
    tet = [int(i) for i in fruit._tets[0]]
    a = next(i for i in tet if i not in fruit._anchored)
    b, c, d = (i for i in tet if i != a)
    normal = np.cross(nodes[c] - nodes[b], nodes[d] - nodes[b])
    normal /= np.linalg.norm(normal)
    nodes[a] -= 2.0 * float(np.dot(nodes[a] - nodes[b], normal)) * normal
    rig.client.resetMeshData(fruit.body_id, vertices=nodes.tolist())


def test_an_inverted_tetrahedron_latches_the_fruit_unstable(rig_factory) -> None:
    rig = rig_factory(variety="white_grape")
    rig.step(5)
    _invert_one_tetrahedron(rig)
    rig.fruit.on_physics_step(rig.grip(), TIME_STEP_S)
    status = rig.fruit.status()
    assert status.unstable and rig.fruit.unstable_cause == "an inverted tetrahedron"


def test_a_stability_trace_sees_the_inversion_and_lets_the_fruit_go_on(rig_factory) -> None:
    from vt_gym.bench.fem_stability import StabilityTrace
    from vt_gym.sim.fruits.kernels import INVERTED_CODE

    rig = rig_factory(variety="white_grape")
    trace = StabilityTrace(rig.fruit)
    codes: list[int] = []
    rig.fruit.trace_stability(lambda code: (codes.append(code), trace.record(code)))
    rig.step(3)
    _invert_one_tetrahedron(rig)
    rig.fruit.on_physics_step(rig.grip(), TIME_STEP_S)
    rig.fruit.on_physics_step(rig.grip(), TIME_STEP_S)
    assert codes == [0, 0, 0, INVERTED_CODE, INVERTED_CODE]
    assert not rig.fruit.status().unstable
    trace.record(0)
    assert trace.runs == [(3, 2)] and trace.physics_steps == 6 and trace.detached_at_step is None
    rig.fruit.trace_stability(None)  # the env's check again: the still inverted mesh latches
    rig.fruit.on_physics_step(rig.grip(), TIME_STEP_S)
    assert rig.fruit.status().unstable
