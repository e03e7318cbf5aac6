"""The simulated DIGIT on real PyBullet DIRECT scenes built here: a gel pad body and objects placed kinematically.

Geometry tests place mass-0 objects with resetBasePositionAndOrientation so that they overlap the gel plane by a
known depth (the sensor reads collision geometry, no stepping needed). Tolerances are stated next to each check.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pybullet
import pytest
from pybullet_utils.bullet_client import BulletClient

from vt_gym.sim.gel_law import PER_POINT_SPRING
from vt_gym.sim.press_scene import icosphere
from vt_gym.tactile import DigitConfig, DigitSensor, TactileFrame
from vt_gym.tactile.depth.primitives import BOX, Shape, box_entry_height_grid, entry_height
from vt_gym.tactile.depth.ray_sources import dilate
from vt_gym.tactile.depth.shape_sources import second_difference


def overlap_sensor(*args, **kwargs) -> DigitSensor:
    """A DIGIT on the geometric overlap path (gel_model="per_point_spring"). These tests place bodies in the gel
    instead of pressing them, so there is no pad force for the default elastic layer to carry; the imprint's shape
    they check is the same overlap the elastic layer scales to the force (tests/test_law_imprint.py)."""
    return DigitSensor(*args, **{"gel_model": PER_POINT_SPRING, **kwargs})


PX_M = 0.024 / 320  # default pixel pitch at 320x240 (0.075 mm)


# ---------------------------------------------------------------------------------------------------- scene helpers
def new_client(deformable: bool = False) -> BulletClient:
    client = BulletClient(connection_mode=pybullet.DIRECT)
    if deformable:
        client.resetSimulation(pybullet.RESET_USE_DEFORMABLE_WORLD)
    client.setGravity(0, 0, 0)
    return client


def quat_to_matrix(q: tuple[float, ...]) -> np.ndarray:
    return np.array(pybullet.getMatrixFromQuaternion(q)).reshape(3, 3)


class Gel:
    """A fixed gel pad (rigid box with soft contact) behind z = 0 of its base frame, or of a child link."""

    def __init__(self, client: BulletClient, position=(0.0, 0.0, 0.0), orientation=(0.0, 0.0, 0.0, 1.0),
                 as_link: bool = False, pad_depth_m: float = 0.008):
        self.client = client
        pad = client.createCollisionShape(pybullet.GEOM_BOX, halfExtents=[0.016, 0.013, pad_depth_m / 2],
                                          collisionFramePosition=[0, 0, -pad_depth_m / 2])
        if not as_link:
            self.body = client.createMultiBody(0.0, pad, basePosition=position, baseOrientation=orientation)
            self.link = -1
        else:
            # Base = a "finger" box; link 0 = the pad, whose URDF link frame (not its inertial frame) is the gel frame.
            finger = client.createCollisionShape(pybullet.GEOM_BOX, halfExtents=[0.01, 0.01, 0.01])
            self.body = client.createMultiBody(
                0.0, finger, basePosition=position, baseOrientation=orientation,
                linkMasses=[0.01], linkCollisionShapeIndices=[pad], linkVisualShapeIndices=[-1],
                linkPositions=[[0.0, 0.0, 0.03]], linkOrientations=[pybullet.getQuaternionFromEuler([0.3, -0.2, 0.5])],
                linkInertialFramePositions=[[0.004, -0.003, -0.002]], linkInertialFrameOrientations=[[0, 0, 0, 1]],
                linkParentIndices=[0], linkJointTypes=[pybullet.JOINT_FIXED], linkJointAxis=[[0, 0, 1]],
            )
            self.link = 0
        client.changeDynamics(self.body, self.link, contactStiffness=3000.0, contactDamping=30.0)
        client.performCollisionDetection()  # link AABBs of a new multibody exist only after a first update

    def frame(self) -> tuple[np.ndarray, np.ndarray]:
        if self.link < 0:
            pos, orn = self.client.getBasePositionAndOrientation(self.body)
        else:
            state = self.client.getLinkState(self.body, self.link, computeForwardKinematics=True)
            pos, orn = state[4], state[5]
        return np.array(pos), quat_to_matrix(orn)

    def to_world(self, p_gel) -> list[float]:
        origin, rot = self.frame()
        return (origin + rot @ np.asarray(p_gel, dtype=float)).tolist()

    def orientation(self, local_quat=(0.0, 0.0, 0.0, 1.0)) -> list[float]:
        if self.link < 0:
            gel_q = self.client.getBasePositionAndOrientation(self.body)[1]
        else:
            gel_q = self.client.getLinkState(self.body, self.link, computeForwardKinematics=True)[5]
        return list(self.client.multiplyTransforms([0, 0, 0], gel_q, [0, 0, 0], local_quat)[1])

    def place(self, body: int, p_gel, local_quat=(0.0, 0.0, 0.0, 1.0)) -> None:
        """Put ``body``'s base frame at gel-frame position ``p_gel`` with gel-frame orientation ``local_quat``."""
        self.client.resetBasePositionAndOrientation(body, self.to_world(p_gel), self.orientation(local_quat))


def sphere(client: BulletClient, radius_m: float) -> int:
    shape = client.createCollisionShape(pybullet.GEOM_SPHERE, radius=radius_m)
    return client.createMultiBody(0.0, shape, basePosition=[0, 0, 1.0])


def box(client: BulletClient, half_extents) -> int:
    shape = client.createCollisionShape(pybullet.GEOM_BOX, halfExtents=list(half_extents))
    return client.createMultiBody(0.0, shape, basePosition=[0, 0, 1.0])


RIDGE_PITCH_M, RIDGE_WIDTH_M, RIDGE_HEIGHT_M = 0.0015, 0.0006, 0.0004


def ridged_connector(client: BulletClient, mesh: bool) -> tuple[int, float]:
    """A plate with 15 ridges along y (pitch 1.5 mm) on its -z face; returns (body, z of the ridge tops).

    ``mesh``: the same surface as one concave triangle mesh (rayTestBatch path) instead of a compound of boxes
    (a PyBullet compound holds at most 16 children: the plate and 15 ridges).
    """
    n, plate_half = 15, (0.016, 0.012, 0.002)
    xs = (np.arange(n) - (n - 1) / 2) * RIDGE_PITCH_M
    boxes = [((0.0, 0.0, 0.0), plate_half)]
    boxes += [((x, 0.0, -plate_half[2] - RIDGE_HEIGHT_M / 2), (RIDGE_WIDTH_M / 2, plate_half[1], RIDGE_HEIGHT_M / 2))
              for x in xs]
    if not mesh:
        shape = client.createCollisionShapeArray(
            [pybullet.GEOM_BOX] * len(boxes), halfExtents=[list(h) for _, h in boxes],
            collisionFramePositions=[list(c) for c, _ in boxes])
    else:
        verts, tris = [], []
        for c, h in boxes:
            base = len(verts)
            verts += [[c[0] + sx * h[0], c[1] + sy * h[1], c[2] + sz * h[2]]
                      for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]
            quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
            for a, b, cc, d in quads:
                tris += [base + a, base + b, base + cc, base + a, base + cc, base + d]
        shape = client.createCollisionShape(pybullet.GEOM_MESH, vertices=verts, indices=tris,
                                            flags=pybullet.GEOM_FORCE_CONCAVE_TRIMESH)
    body = client.createMultiBody(0.0, shape, basePosition=[0, 0, 1.0])
    return body, -plate_half[2] - RIDGE_HEIGHT_M


def write_ball_vtk(path: Path, radius_m: float, subdivisions: int = 1) -> int:
    """Tetrahedral ball: a centre node joined to every triangle of an icosphere, each tet positively oriented."""
    v, faces = icosphere(subdivisions)
    nodes = np.vstack([np.zeros(3), v * radius_m])
    tets = []
    for a, b, c in faces.tolist():
        tet = [0, a + 1, b + 1, c + 1]
        e = nodes[tet[1:]] - nodes[0]
        if np.linalg.det(e) < 0:
            tet = [0, a + 1, c + 1, b + 1]
        assert np.linalg.det(nodes[tet[1:]] - nodes[0]) > 0
        tets.append(tet)
    lines = ["# vtk DataFile Version 2.0", "ball", "ASCII", "DATASET UNSTRUCTURED_GRID",
             f"POINTS {len(nodes)} double"]
    lines += [f"{p[0]:.9f} {p[1]:.9f} {p[2]:.9f}" for p in nodes]
    lines += [f"CELLS {len(tets)} {5 * len(tets)}"] + [f"4 {a} {b} {c} {d}" for a, b, c, d in tets]
    lines += [f"CELL_TYPES {len(tets)}"] + ["10"] * len(tets)
    path.write_text("\n".join(lines) + "\n")
    return len(nodes)


# ---------------------------------------------------------------------------------------------------- measures
def centroid(depth: np.ndarray) -> tuple[float, float]:
    """Depth-weighted (column, row) of the imprint."""
    rows, cols = np.nonzero(depth > 0)
    w = depth[rows, cols]
    return float((cols * w).sum() / w.sum()), float((rows * w).sum() / w.sum())


def channel_mean_change(frame: TactileFrame, sensor: DigitSensor) -> np.ndarray:
    return np.abs(frame.rgb.astype(np.float32) - sensor.background.astype(np.float32)).mean(-1)


def imprint_energy(sensor: DigitSensor, frames: int = 1) -> float:
    """Mean over frames of the summed |rgb - background| (noise included)."""
    return float(np.mean([channel_mean_change(sensor.render(), sensor).sum() for _ in range(frames)]))


@pytest.fixture()
def client():
    c = new_client()
    yield c
    c.disconnect()


# ---------------------------------------------------------------------------------------------------- config
def test_config_defaults_and_errors(client):
    cfg = DigitConfig()
    assert (cfg.sensing_width_m, cfg.sensing_height_m, cfg.gel_thickness_m, cfg.noise_std) == (0.024, 0.018, 0.003, 7.0)
    gel = Gel(client)
    with pytest.raises(TypeError, match="allowed keys: sensing_width_m"):
        overlap_sensor(client, gel.body, noise_sd=3.0)
    with pytest.raises(ValueError, match=r"noise_std must be a number in \[0, 30\]"):
        overlap_sensor(client, gel.body, noise_std=-1.0)
    with pytest.raises(ValueError, match="gel_thickness_m"):
        overlap_sensor(client, gel.body, gel_thickness_m=0.5)
    with pytest.raises(ValueError, match="light_colors_rgb"):
        overlap_sensor(client, gel.body, light_colors_rgb=((1.0, 0.0, 0.0),))
    with pytest.raises(ValueError, match=r"width must be an integer number of pixels in \[8, 2048\]"):
        overlap_sensor(client, gel.body, width=4)
    with pytest.raises(TypeError, match="seed"):
        overlap_sensor(client, gel.body, seed="1")
    assert overlap_sensor(client, gel.body, noise_std=3, light_angles_deg=[0, 120, 240]).config.noise_std == 3


def test_signed_form_noise_add_is_the_saturated_sum_for_every_level_and_noise():
    # Frames are built as level - 128 in int8 so that one saturating int8 add is clip(level + noise, 0, 255).
    import cv2

    from vt_gym.tactile.optics import to_signed, to_unsigned

    levels = np.repeat(np.arange(256, dtype=np.uint8), 255).reshape(256, 85, 3)
    noise = np.tile(np.arange(-127, 128, dtype=np.int8), (256, 1)).reshape(256, 85, 3)
    got = to_unsigned(cv2.add(to_signed(levels), noise))
    assert got.dtype == np.uint8
    assert np.array_equal(got, np.clip(levels.astype(int) + noise, 0, 255))
    assert np.array_equal(to_unsigned(to_signed(levels)), levels)


def test_compiled_noise_add_is_the_saturated_sum_of_the_bank_window():
    from vt_gym.tactile.noise_add import add_noise
    from vt_gym.tactile.optics import to_signed

    levels = np.repeat(np.arange(256, dtype=np.uint8), 255).reshape(256, 85, 3)
    noise = np.tile(np.arange(-127, 128, dtype=np.int8), (256, 1)).reshape(256, 85, 3)
    bank = np.zeros((256 + 5, 85 + 4, 3), np.int8)
    bank[3:3 + 256, 2:2 + 85] = noise  # the window at offset (dy, dx) = (3, 2)
    got = add_noise(to_signed(levels), bank, 3, 2)
    assert got.dtype == np.uint8
    assert np.array_equal(got, np.clip(levels.astype(int) + noise, 0, 255))


def test_field_plane_pass_is_the_clipped_plane_minus_heights_inside_a_zero_ring():
    from vt_gym.tactile.depth.field_kernels import plane_indentation

    rng = np.random.default_rng(0)
    heights = (rng.random((40, 50)) * 4e-3 - 2e-3).astype(np.float32)
    x_m = np.linspace(-0.01, 0.01, 50).astype(np.float32)
    y_m = np.linspace(-0.008, 0.008, 40).astype(np.float32)
    e0, e1, e2, a_x, a_y = 1e-4, -2e-4, 5e-4, 0.03, -0.02
    (ra, rb), (ca, cb), pad = (5, 33), (4, 47), 3
    for top in (1.5e-3, math.inf):
        work = np.full((46, 56), np.nan, np.float32)
        plane_indentation(heights, x_m, y_m, (ra, rb), (ca, cb), (e0, e1, e2, a_x, a_y), top, work, pad)
        x_term = (x_m[ca:cb] - np.float32(e0)) * np.float32(a_x) + np.float32(e2)
        y_term = (y_m[ra:rb] - np.float32(e1)) * np.float32(a_y)
        expected = np.clip(x_term[None, :] + y_term[:, None] - heights[ra:rb, ca:cb], 0.0, top)
        ring = work[ra:rb + 2 * pad, ca:cb + 2 * pad]
        assert np.array_equal(ring[pad:-pad, pad:-pad], expected)
        inner = np.zeros(ring.shape, bool)
        inner[pad:-pad, pad:-pad] = True
        assert np.all(ring[~inner] == 0.0)
        assert np.isnan(work[:ra]).all() and np.isnan(work[:, :ca]).all()  # nothing outside the block and ring


def test_box_entry_heights_from_slab_planes_match_the_per_point_slab_test():
    # Height fields take a box's entry heights from its slab planes on the grid; the per-point test is the reference.
    rng = np.random.default_rng(4)
    xs, ys = np.linspace(-0.012, 0.012, 97), np.linspace(-0.009, 0.009, 73)
    for trial in range(20):
        q = rng.normal(size=4) if trial % 4 else np.array([0.0, 0.0, 0.0, 1.0])  # axis-aligned: parallel slabs
        q /= np.linalg.norm(q)
        x, y, z, w = q
        rot = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
        half = rng.uniform(0.001, 0.008, 3)
        box = Shape(BOX, half, 0.0, np.zeros(3), np.eye(3))
        centre = np.array([*rng.uniform(-0.006, 0.006, 2), rng.uniform(-0.004, 0.006)])
        fast = box_entry_height_grid(box, centre, rot, xs, ys, -0.003)
        exact = entry_height(box, centre, rot, xs[None, :], ys[:, None], -0.003)
        hit = np.isfinite(exact)
        assert np.array_equal(np.isfinite(fast), hit) or (np.isfinite(fast) != hit).mean() < 1e-3  # rim ties only
        both = hit & np.isfinite(fast)
        assert both.any() or not hit.any()
        assert np.abs(fast[both] - exact[both]).max(initial=0.0) < 1e-7  # float32 planes: below 0.1 um


def test_optics_has_no_physics_import():
    import vt_gym.tactile.optics as optics

    source = Path(optics.__file__).read_text()
    assert "pybullet" not in source.replace("no PyBullet", "")


# ---------------------------------------------------------------------------------------------------- no contact
def test_no_contact_is_background_plus_temporal_noise(client):
    gel = Gel(client)
    far = sphere(client, 0.008)
    gel.place(far, [0.0, 0.0, 0.0082])  # hovering 0.2 mm above the gel: a candidate, but no contact
    sensor = overlap_sensor(client, gel.body, seed=3)
    frames = [sensor.render() for _ in range(40)]
    assert all(not f.contact and not sensor.last_contact for f in frames)
    assert all(f.depth.dtype == np.float32 and f.depth.shape == (240, 320) and not f.depth.any() for f in frames)
    assert all(f.rgb.dtype == np.uint8 and f.rgb.shape == (240, 320, 3) for f in frames)
    noise = np.stack([f.rgb.astype(np.float64) - sensor.background for f in frames])
    # Gaussian std 7 rounded to integer levels: sqrt(49 + 1/12) = 7.006; 9M samples -> +-0.03 statistical.
    assert abs(noise.std() - 7.0) < 0.1
    assert abs(noise.mean()) < 0.05
    # Temporal: each frame a fresh draw per pixel (std over time matches, neighbouring frames uncorrelated).
    per_pixel_std = noise.std(axis=0).mean()
    assert abs(per_pixel_std - 7.0 * math.sqrt(39 / 40)) < 0.15
    corr = np.corrcoef(noise[:-1].ravel(), noise[1:].ravel())[0, 1]
    assert abs(corr) < 0.01
    assert 40 < sensor.background.mean() < 215  # room for the noise on both sides of the background
    # A noise-free sensor returns exactly the background.
    quiet = overlap_sensor(client, gel.body, noise_std=0.0)
    assert np.array_equal(quiet.render().rgb, quiet.background)


def test_same_seed_same_frames_other_seed_other_noise(client):
    gel = Gel(client)
    ball = sphere(client, 0.008)
    gel.place(ball, [0.001, 0.0, 0.008 - 0.0008])
    a = overlap_sensor(client, gel.body, seed=11)
    b = overlap_sensor(client, gel.body, seed=11)
    c = overlap_sensor(client, gel.body, seed=12)
    for _ in range(5):
        fa, fb, fc = a.render(), b.render(), c.render()
        assert np.array_equal(fa.rgb, fb.rgb) and np.array_equal(fa.depth, fb.depth)
        assert not np.array_equal(fa.rgb, fc.rgb)
        assert np.array_equal(fa.depth, fc.depth)  # the geometry is not random
    # Seeding from a generator (the env's np_random) is reproducible too.
    a.reseed(np.random.default_rng(5))
    b.reseed(np.random.default_rng(5))
    assert np.array_equal(a.render().rgb, b.render().rgb)
    a.reseed(7)
    b.reseed(8)
    assert not np.array_equal(a.render().rgb, b.render().rgb)


# ---------------------------------------------------------------------------------------------------- sphere
def test_sphere_imprint_is_round_centred_and_as_deep_as_the_overlap(client):
    gel = Gel(client)
    radius, depth = 0.008, 0.001
    ball = sphere(client, radius)
    x, y = 0.002, -0.0015
    gel.place(ball, [x, y, radius - depth])
    sensor = overlap_sensor(client, gel.body, seed=0)
    frame = sensor.render()
    assert frame.contact and sensor.last_contact and frame.bodies == (ball,)
    u_exp, v_exp = sensor.pixel_of(x, y)
    assert (u_exp, v_exp) == pytest.approx((160 + x / PX_M - 0.5, 120 + y / PX_M - 0.5))
    u, v = centroid(frame.depth)
    assert abs(u - u_exp) < 0.5 and abs(v - v_exp) < 0.5  # pixels
    # Peak: the overlap minus the gel smoothing (a Gaussian of sigma s lowers a paraboloid's apex by s^2 / R,
    # 0.3 mm -> 11 um); within 2 %.
    assert frame.depth.max() == pytest.approx(depth - 0.0003**2 / radius, rel=0.02)
    # Depth profile through the centre follows the sphere cap: within 20 um (2 %) where the cap is deeper than
    # 0.3 mm (smoothing s^2 / R = 11 um, bilinear upsampling from the 5-px sample grid 2 x p^2 / 8R = 4.4 um);
    # at the rim the smoothing rounds the kink by slope * sigma / sqrt(2 pi) (0.5 * 0.3 mm * 0.4 = 60 um).
    row = int(round(v_exp))
    cols = np.arange(320)
    xg = (cols + 0.5) * PX_M - 0.012
    yg = (row + 0.5) * PX_M - 0.009
    cap = np.clip(depth - radius + np.sqrt(np.clip(radius**2 - (xg - x) ** 2 - (yg - y) ** 2, 0, None)), 0, None)
    err = np.abs(frame.depth[row] - cap)
    assert err[cap > 0.0003].max() < 20e-6
    slope = math.sqrt(2 * depth / radius)
    assert err.max() < slope * 0.0003 / math.sqrt(2 * math.pi) + 5e-6
    # Round: the area above half the peak matches the analytic disc within 5 %, isotropic second moments.
    half = frame.depth > depth / 2
    r_half = math.sqrt(2 * radius * depth / 2 - (depth / 2) ** 2)
    assert half.sum() * PX_M**2 == pytest.approx(math.pi * r_half**2, rel=0.05)
    rows, cols = np.nonzero(half)
    assert cols.std() / rows.std() == pytest.approx(1.0, abs=0.02)
    # The image shows it: the changed pixels sit on the imprint.
    change = channel_mean_change(frame, sensor)
    assert change[half].mean() > 4 * change[frame.depth == 0].mean()


def test_deeper_press_gives_a_stronger_imprint(client):
    gel = Gel(client)
    ball = sphere(client, 0.008)
    sensor = overlap_sensor(client, gel.body, seed=1, noise_std=0.0)  # the imprint alone, no noise floor
    results = []
    for depth in (0.0002, 0.0005, 0.001, 0.002):
        gel.place(ball, [0.0, 0.0, 0.008 - depth])
        frame = sensor.render()
        results.append((frame.depth.max(), (frame.depth > 0.00005).sum(), imprint_energy(sensor)))
    for (d0, a0, e0), (d1, a1, e1) in zip(results, results[1:]):
        assert d1 > d0 and a1 > a0 and e1 > 1.2 * e0


def test_sliding_moves_the_imprint_by_the_matching_pixels(client):
    gel = Gel(client)
    ball = sphere(client, 0.008)
    sensor = overlap_sensor(client, gel.body, seed=2)
    gel.place(ball, [-0.003, 0.001, 0.008 - 0.0008])
    u0, v0 = centroid(sensor.render().depth)
    for dx, dy in ((0.003, 0.0), (0.0045, -0.002), (0.000075, 0.0)):
        gel.place(ball, [-0.003 + dx, 0.001 + dy, 0.008 - 0.0008])
        u1, v1 = centroid(sensor.render().depth)
        # 0.075 mm per pixel; within 0.2 px (3 mm -> 40 px, one pixel -> 1 px).
        assert u1 - u0 == pytest.approx(dx / PX_M, abs=0.2)
        assert v1 - v0 == pytest.approx(dy / PX_M, abs=0.2)


# ---------------------------------------------------------------------------------------------------- edges, texture
@pytest.mark.parametrize("angle_deg", [0.0, 30.0])
def test_box_edge_gives_a_straight_edged_imprint(client, angle_deg):
    gel = Gel(client)
    half = (0.02, 0.02, 0.005)
    slab = box(client, half)
    a = math.radians(angle_deg)
    # The box's -x face passes through (edge_x, 0) at angle a; its bottom face is 0.5 mm into the gel.
    edge_x = -0.002
    centre = np.array([edge_x + half[0] * math.cos(a), half[0] * math.sin(a), half[2] - 0.0005])
    gel.place(slab, centre, pybullet.getQuaternionFromEuler([0, 0, a]))
    sensor = overlap_sensor(client, gel.body, seed=4)
    frame = sensor.render()
    assert frame.contact
    pressed = frame.depth > 0.00025  # half the indentation
    # Flat face: exact depth inside, no overshoot at the edge.
    assert np.median(frame.depth[frame.depth > 0.0004]) == pytest.approx(0.0005, rel=0.002)
    assert frame.depth.max() < 1.001 * 0.0005
    # Per row, the edge (sub-pixel column where the depth crosses half the press) lies on a straight line:
    # fit residual < 0.3 px, slope as the box, and within half a pixel of the true edge.
    rows = np.arange(30, 210)
    edge_cols = []
    for r in rows:
        c = int(np.argmax(pressed[r]))
        d0, d1 = frame.depth[r, c - 1], frame.depth[r, c]
        edge_cols.append(c - 1 + (0.00025 - d0) / (d1 - d0))
    fit = np.polyfit(rows, edge_cols, 1)
    assert np.abs(np.polyval(fit, rows) - edge_cols).max() < 0.3
    assert fit[0] == pytest.approx(-math.tan(a), abs=0.005)
    u_edge, v_mid = sensor.pixel_of(edge_x, 0.0)
    assert np.polyval(fit, v_mid) == pytest.approx(u_edge, abs=0.5)


@pytest.mark.parametrize("mesh", [False, True], ids=["box-compound", "triangle-mesh"])
def test_textured_connector_gives_a_striped_imprint(client, mesh):
    gel = Gel(client)
    body, ridge_bottom = ridged_connector(client, mesh)
    press = 0.0003  # ridge tops 0.3 mm into the gel, the plate stays 0.1 mm clear of it
    gel.place(body, [0.0002, 0.0, -ridge_bottom - press])
    sensor = overlap_sensor(client, gel.body, seed=5)
    frame = sensor.render()
    assert frame.contact
    profile = frame.depth[60:180].mean(axis=0)  # across the ridges
    # Ridge 0.6 mm wide, smoothed by sigma 0.3 mm: the row-mean peak is about erf(1 / sqrt(2)) = 0.68 of the press.
    assert 0.45 * press < profile.max() < 0.9 * press
    # Stripes: the strongest spatial frequency of the profile is the ridge pitch (20 px), with deep contrast.
    spectrum = np.abs(np.fft.rfft(profile - profile.mean()))
    freqs = np.fft.rfftfreq(profile.size, d=PX_M)
    assert 1.0 / freqs[spectrum[1:].argmax() + 1] == pytest.approx(RIDGE_PITCH_M, rel=0.05)
    centre = profile[40:280]
    assert centre.min() < 0.4 * centre.max()
    # One band per ridge (all 15 are inside the sensing area); the image shows them too (pressed = brighter).
    bands = np.count_nonzero(np.diff((profile > 0.5 * profile.max()).astype(int)) == 1)
    assert bands == 15
    image_profile = (frame.rgb.astype(np.float32) - sensor.background).mean(-1)[60:180].mean(axis=0)
    im_spec = np.abs(np.fft.rfft(image_profile - image_profile.mean()))
    assert 1.0 / freqs[im_spec[1:].argmax() + 1] == pytest.approx(RIDGE_PITCH_M, rel=0.05)


@pytest.mark.parametrize("kind", ["capsule", "cylinder-side", "cylinder-cap"])
def test_capsule_and_cylinder_primitives(client, kind):
    gel = Gel(client)
    r, length, depth = 0.004, 0.03, 0.0006
    if kind == "capsule":
        shape = client.createCollisionShape(pybullet.GEOM_CAPSULE, radius=r, height=length)
    else:
        shape = client.createCollisionShape(pybullet.GEOM_CYLINDER, radius=r, height=length)
    body = client.createMultiBody(0.0, shape, basePosition=[0, 0, 1])
    sensor = overlap_sensor(client, gel.body, seed=6)
    if kind == "cylinder-cap":  # standing on its flat end: a disc of radius r at uniform depth
        gel.place(body, [0.0, 0.0, length / 2 - depth])
        frame = sensor.render()
        assert np.median(frame.depth[frame.depth > 0.8 * depth]) == pytest.approx(depth, rel=0.002)
        assert frame.depth.max() < 1.001 * depth  # no overshoot at the rim
        disc = frame.depth > depth / 2
        assert disc.sum() * PX_M**2 == pytest.approx(math.pi * r**2, rel=0.04)
        return
    # Lying along x: a stripe, uniform along its axis, with the cylinder's width across.
    gel.place(body, [0.0, 0.0, r - depth], pybullet.getQuaternionFromEuler([0, math.pi / 2, 0]))
    frame = sensor.render()
    assert frame.depth.max() == pytest.approx(depth, rel=0.03)
    mid_rows = frame.depth[:, 40:280]
    assert np.ptp(mid_rows.max(axis=0)) < 0.02 * depth
    width_px = (frame.depth[:, 160] > depth / 2).sum()
    assert width_px * PX_M == pytest.approx(2 * math.sqrt(2 * r * depth / 2 - (depth / 2) ** 2), rel=0.06)


def test_mesh_sphere_matches_primitive_sphere(client):
    """Ray path (rayTestBatch on a concave triangle mesh) agrees with the exact primitive path."""
    gel = Gel(client)
    radius = 0.008
    prim = sphere(client, radius)
    from vt_gym.sim.press_scene import icosphere

    v, f = icosphere(4)
    shape = client.createCollisionShape(pybullet.GEOM_MESH, vertices=(v * radius).tolist(),
                                        indices=f.ravel().tolist(), flags=pybullet.GEOM_FORCE_CONCAVE_TRIMESH)
    mesh = client.createMultiBody(0.0, shape, basePosition=[0, 0, 1.0])
    sensor = overlap_sensor(client, gel.body, seed=7)
    gel.place(prim, [0.001, 0.0005, radius - 0.001])
    a = sensor.render()
    assert sensor.geometry.rays_last_frame == 0
    client.resetBasePositionAndOrientation(prim, [0, 0, 1.0], [0, 0, 0, 1])
    gel.place(mesh, [0.001, 0.0005, radius - 0.001])
    b = sensor.render()
    assert sensor.geometry.rays_last_frame > 0 and b.bodies == (mesh,)
    assert b.depth.max() == pytest.approx(a.depth.max(), abs=30e-6)  # facets of a 5120-triangle sphere: ~20 um
    ua, va = centroid(a.depth)
    ub, vb = centroid(b.depth)
    assert abs(ua - ub) < 0.5 and abs(va - vb) < 0.5
    assert ((a.depth > 0.0002) ^ (b.depth > 0.0002)).sum() < 0.08 * (a.depth > 0.0002).sum()
    # Both at once, apart: two imprints; the rays for the mesh do not touch the primitive's exact imprint.
    gel.place(prim, [-0.007, 0.0, radius - 0.0005])
    gel.place(mesh, [0.007, 0.0, radius - 0.0005])
    both = sensor.render()
    client.resetBasePositionAndOrientation(mesh, [0, 0, 1.0], [0, 0, 0, 1])
    alone = sensor.render()
    assert set(both.bodies) == {prim, mesh} and alone.bodies == (prim,)
    assert np.array_equal(both.depth[:, :150], alone.depth[:, :150])
    assert both.depth[:, 170:].max() == pytest.approx(0.0005, abs=30e-6) and not alone.depth[:, 170:].any()


def test_convex_mesh_hull_matches_primitives(client):
    """A convex mesh (collision = its hull, like the egg) goes through the hull-face path: a box-shaped hull is
    exact, a sphere-shaped one agrees with the primitive sphere within its facets."""
    gel = Gel(client)
    sensor = overlap_sensor(client, gel.body, seed=0)
    half = np.array([0.02, 0.02, 0.005])
    corners = [[sx * half[0], sy * half[1], sz * half[2]] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]
    hull_box = client.createMultiBody(0.0, client.createCollisionShape(pybullet.GEOM_MESH, vertices=corners),
                                      basePosition=[0, 0, 1.0])
    ref_box = box(client, half)
    frames = []
    for body in (hull_box, ref_box):
        gel.place(body, [0.018, 0.0, half[2] - 0.0005], pybullet.getQuaternionFromEuler([0, 0, 0.4]))
        frames.append(sensor.render())
        assert sensor.geometry.rays_last_frame == 0
        client.resetBasePositionAndOrientation(body, [0, 0, 1.0], [0, 0, 0, 1])
    assert frames[0].bodies == (hull_box,)
    assert np.abs(frames[0].depth - frames[1].depth).max() < 1e-6
    from vt_gym.sim.press_scene import icosphere

    v, _ = icosphere(3)
    radius = 0.008
    hull_ball = client.createMultiBody(
        0.0, client.createCollisionShape(pybullet.GEOM_MESH, vertices=(v * radius).tolist()), basePosition=[0, 0, 1])
    ball = sphere(client, radius)
    gel.place(hull_ball, [0.001, -0.002, radius - 0.001])
    a = sensor.render()
    client.resetBasePositionAndOrientation(hull_ball, [0, 0, 1.0], [0, 0, 0, 1])
    gel.place(ball, [0.001, -0.002, radius - 0.001])
    b = sensor.render()
    # 642 vertices on the sphere: the facets sag by at most edge^2 / 8R (1.3 mm edges: 26 um).
    assert np.abs(a.depth - b.depth).max() < 40e-6
    assert abs(centroid(a.depth)[0] - centroid(b.depth)[0]) < 0.3


def test_convex_hull_of_random_points():
    from vt_gym.tactile.depth.hulls import convex_hull

    rng = np.random.default_rng(0)
    pts = rng.normal(size=(300, 3)) * [0.01, 0.02, 0.005]
    verts, faces = convex_hull(pts)
    tri = verts[faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    d = np.einsum("ij,ij->i", n, tri[:, 0])
    assert (pts @ n.T - d).max() < 1e-12  # every point inside or on every face plane (outward normals)
    volume = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() / 6
    assert volume > 0
    assert len(faces) == 2 * len(verts) - 4  # a closed triangulated sphere (Euler)
    assert convex_hull(np.c_[pts[:, :2], np.zeros(len(pts))]) is None  # flat: no hull, rays instead


def test_convex_hull_is_computed_once_per_point_set():
    # Sensors are re-created every reset and read the object's mesh anew: the hull is cached by the points.
    from vt_gym.tactile.depth.hulls import convex_hull

    pts = np.random.default_rng(1).normal(size=(200, 3))
    first = convex_hull(pts)
    again = convex_hull(pts.copy())
    assert again is first and not first[0].flags.writeable and not first[1].flags.writeable
    assert convex_hull(pts * 2.0) is not first


def test_hull_field_raster_matches_the_binned_point_test():
    # Height fields rasterise hull faces with a compiled z-buffer; the NumPy point-in-triangle path (sub-samples)
    # is the reference: same entry heights, same hit points.
    from vt_gym.tactile.depth.hulls import convex_hull, hull_entry_height, lower_faces
    from vt_gym.tactile.depth.primitives import HULL

    rng = np.random.default_rng(2)
    pts = rng.normal(size=(400, 3))
    pts = pts / np.linalg.norm(pts, axis=1, keepdims=True) * [0.02, 0.022, 0.028]
    verts, faces = convex_hull(pts)
    hull = Shape(HULL, np.zeros(3), 0.0, np.zeros(3), np.eye(3), verts=verts, faces=faces)
    lower = lower_faces(hull, np.array([0.001, -0.002, 0.027]), np.eye(3))
    xs, ys = np.arange(-0.0135, 0.0135, 0.075e-3), np.arange(-0.0105, 0.0105, 0.075e-3)
    grid = hull_entry_height(lower, xs[None, :], ys[:, None], 0.375e-3)
    gx, gy = np.meshgrid(xs, ys)
    points = hull_entry_height(lower, gx[:, :, None], gy[:, :, None], 0.375e-3)[:, :, 0]
    assert np.isfinite(grid).any()
    assert np.array_equal(np.isfinite(grid), np.isfinite(points))
    hit = np.isfinite(grid)
    assert np.abs(grid[hit] - points[hit]).max() < 1e-12


def test_noise_levels_are_the_rounded_gaussian_and_seeded():
    from vt_gym.tactile.noise_fill import fill_levels, level_tables

    std = 7.0
    a = np.empty(2_000_000, np.int8)
    b = np.empty_like(a)
    fill_levels(a, np.uint64(3), *level_tables(std))
    fill_levels(b, np.uint64(3), *level_tables(std))
    assert np.array_equal(a, b)  # one seed, one stream
    fill_levels(b, np.uint64(4), *level_tables(std))
    assert not np.array_equal(a, b)
    levels, counts = np.unique(a, return_counts=True)
    p = counts / a.size
    def phi(x: float) -> float:
        return 0.5 * math.erfc(-x / (std * math.sqrt(2)))

    expected = np.array([phi(v + 0.5) - phi(v - 0.5) for v in levels.astype(float)])
    common = expected > 1e-3
    assert np.abs(p[common] - expected[common]).max() < 5.0 * np.sqrt(expected[common] / a.size).max()
    assert abs(a.astype(float).std() - math.sqrt(std**2 + 1 / 12)) < 0.02


# ---------------------------------------------------------------------------------------------------- soft bodies
def test_soft_fem_sphere_imprint_is_much_weaker_than_rigid(tmp_path):
    radius, overlap = 0.008, 0.001
    path = tmp_path / "ball.vtk"
    write_ball_vtk(path, radius, subdivisions=1)
    soft_client = new_client(deformable=True)
    rigid_client = new_client()  # a second client in the same process
    try:
        soft_gel = Gel(soft_client)
        rigid_gel = Gel(rigid_client)
        ball = soft_client.loadSoftBody(
            str(path), basePosition=soft_gel.to_world([0.0, 0.0, radius - overlap]), scale=1, mass=0.004,
            useNeoHookean=1, NeoHookeanMu=1.0e4, NeoHookeanLambda=4.0e4, NeoHookeanDamping=0.01,
            collisionMargin=0.0005, useSelfCollision=0, frictionCoeff=0.5)
        soft_client.addUserData(ball, "young_modulus_pa", "5e4")
        soft = overlap_sensor(soft_client, soft_gel.body, seed=8)
        rigid_ball = sphere(rigid_client, radius)
        rigid_gel.place(rigid_ball, [0.0, 0.0, radius - overlap])
        rigid = overlap_sensor(rigid_client, rigid_gel.body, seed=8)
        fs, fr = soft.render(), rigid.render()
        assert fs.contact and fs.bodies == (ball,)
        assert fr.contact and fr.bodies == (rigid_ball,)
        # Node splat: (margin + overlap) * E / (E + E_gel) = 1.5 mm * 0.09 = 0.14 mm at most, vs 1 mm rigid.
        scale = 5e4 / (5e4 + DigitConfig().gel_young_modulus_pa)
        assert 0.02 * overlap < fs.depth.max() <= (overlap + 0.0005) * scale * 1.01
        assert fs.depth.max() < 0.25 * fr.depth.max()
        # The image: noise-free sensors give the imprint alone; the soft one changes the image far less.
        e_soft = imprint_energy(overlap_sensor(soft_client, soft_gel.body, noise_std=0.0))
        e_rigid = imprint_energy(overlap_sensor(rigid_client, rigid_gel.body, noise_std=0.0))
        assert 0 < e_soft < 0.25 * e_rigid
        # Centred where the ball is.
        u, v = centroid(fs.depth)
        assert abs(u - 159.5) < 3 and abs(v - 119.5) < 3
        # A few physics steps: the FEM ball keeps touching the gel and stays weak.
        for _ in range(20):
            soft_client.stepSimulation()
        fs2 = soft.render()
        assert fs2.contact and fs2.depth.max() < 0.25 * fr.depth.max()
    finally:
        soft_client.disconnect()
        rigid_client.disconnect()


def test_young_modulus_user_data_scales_a_rigid_imprint(client):
    gel = Gel(client)
    a, b = sphere(client, 0.008), sphere(client, 0.008)
    e_gel = DigitConfig().gel_young_modulus_pa
    client.addUserData(b, "young_modulus_pa", str(e_gel))  # as stiff as the gel: half the indentation
    sensor = overlap_sensor(client, gel.body, seed=0)
    gel.place(a, [0.0, 0.0, 0.008 - 0.001])
    full = sensor.render().depth.max()
    client.resetBasePositionAndOrientation(a, [0, 0, 1], [0, 0, 0, 1])
    gel.place(b, [0.0, 0.0, 0.008 - 0.001])
    assert sensor.render().depth.max() == pytest.approx(full / 2, rel=1e-3)


# ---------------------------------------------------------------------------------------------------- frames, bodies
def test_gel_frame_is_the_link_frame_and_own_body_is_ignored(client):
    gel = Gel(client, position=(0.1, -0.2, 0.3), orientation=pybullet.getQuaternionFromEuler([1.0, 0.4, -0.7]),
              as_link=True)
    sensor = overlap_sensor(client, gel.body, gel.link, seed=0)
    assert not sensor.render().contact  # the finger and the pad (own body) are not contacts
    ball = sphere(client, 0.006)
    x, y = -0.004, 0.003
    gel.place(ball, [x, y, 0.006 - 0.0007])
    frame = sensor.render()
    u, v = centroid(frame.depth)
    u_exp, v_exp = sensor.pixel_of(x, y)
    assert abs(u - u_exp) < 0.5 and abs(v - v_exp) < 0.5
    assert frame.depth.max() == pytest.approx(0.0007 - 0.0003**2 / 0.006, rel=0.02)


def test_thin_pad_and_mesh_rays_skip_the_own_body(client):
    """A 3 mm pad with the housing behind (one body, like the robot's finger): the rays start in the housing and
    first hit the sensor's own body; they pass through it, and the samples learn where to start."""
    gel = Gel(client, pad_depth_m=0.003)
    client.removeBody(gel.body)
    finger = client.createCollisionShapeArray(
        [pybullet.GEOM_BOX, pybullet.GEOM_BOX], halfExtents=[[0.016, 0.013, 0.0015], [0.011, 0.013, 0.009]],
        collisionFramePositions=[[0, 0, -0.0015], [0, 0, -0.012]])
    gel.body = client.createMultiBody(0.0, finger)
    body, ridge_bottom = ridged_connector(client, mesh=True)
    gel.place(body, [0.0, 0.0, -ridge_bottom - 0.0003])
    sensor = overlap_sensor(client, gel.body, seed=0)
    first = sensor.render()
    rays_first = sensor.geometry.rays_last_frame
    again = sensor.render()
    assert first.contact and first.bodies == (body,)
    assert first.depth.max() == pytest.approx(0.0003, rel=0.3)
    assert np.array_equal(first.depth, again.depth)
    assert sensor.geometry.rays_last_frame < 0.6 * rays_first  # own-body restarts learned


def test_two_clients_in_one_process_are_independent():
    c1, c2 = new_client(), new_client()
    try:
        g1, g2 = Gel(c1), Gel(c2)
        b1 = sphere(c1, 0.008)
        sphere(c2, 0.008)  # same body id in the other client, left far away
        g1.place(b1, [0.0, 0.0, 0.007])
        s1, s2 = overlap_sensor(c1, g1.body, seed=0), overlap_sensor(c2, g2.body, seed=0)
        for _ in range(3):
            assert s1.render().contact and not s2.render().contact
    finally:
        c1.disconnect()
        c2.disconnect()


@pytest.mark.parametrize("size", [(64, 48), (160, 120), (640, 480)])
def test_other_image_sizes(client, size):
    gel = Gel(client)
    ball = sphere(client, 0.008)
    x, y = 0.003, 0.002
    gel.place(ball, [x, y, 0.008 - 0.001])
    sensor = overlap_sensor(client, gel.body, width=size[0], height=size[1], seed=0)
    frame = sensor.render()
    assert frame.rgb.shape == (size[1], size[0], 3) and frame.depth.shape == (size[1], size[0])
    u, v = centroid(frame.depth)
    u_exp, v_exp = sensor.pixel_of(x, y)
    assert abs(u - u_exp) < 0.5 * max(1.0, size[0] / 320) and abs(v - v_exp) < 0.5 * max(1.0, size[0] / 320)
    assert frame.depth.max() == pytest.approx(0.001, rel=0.05)


# ---------------------------------------------------------------------------------------------------- paper's detection
def _reference(frames: list[np.ndarray]) -> np.ndarray:
    return np.mean([f.astype(np.float64) / 255.0 for f in frames], axis=0)


def _dbar(frame: np.ndarray, reference: np.ndarray) -> np.ndarray:
    return np.abs(frame.astype(np.float64) / 255.0 - reference).mean(axis=-1)


def test_paper_noise_threshold_separates_contact_from_noise(client):
    gel = Gel(client)
    ball = sphere(client, 0.008)
    sensor = overlap_sensor(client, gel.body, seed=21)
    reference = _reference([sensor.render().rgb for _ in range(10)])  # R: N = 10 no-contact frames
    tau_n = float(np.mean([_dbar(sensor.render().rgb, reference).max() for _ in range(100)]))  # K = 100
    assert 0.04 < tau_n < 0.12  # channel-mean of std-7 noise: max over 76800 pixels is about 4.5 sigma
    # Noise alone: the fraction of pixels at or above tau_n in two consecutive frames is far below 1 %.
    prev = _dbar(sensor.render().rgb, reference) >= tau_n
    noise_ratios = []
    for _ in range(20):
        cur = _dbar(sensor.render().rgb, reference) >= tau_n
        noise_ratios.append((prev & cur).mean())
        prev = cur
    assert max(noise_ratios) < 1e-4
    # A real contact (0.5 mm) is clearly above 1 %.
    gel.place(ball, [0.0, 0.0, 0.008 - 0.0005])
    prev = _dbar(sensor.render().rgb, reference) >= tau_n
    cur = _dbar(sensor.render().rgb, reference) >= tau_n
    assert (prev & cur).mean() > 0.02


def _grid_depth(geometry, patch) -> np.ndarray:
    out = np.zeros((len(geometry.ys), len(geometry.xs)), np.float32)
    if patch is not None:
        out[patch.i0:patch.i0 + patch.depth.shape[0], patch.j0:patch.j0 + patch.depth.shape[1]] = patch.depth
    return out


@pytest.mark.parametrize("kind", ["ridges", "hull", "mesh", "box"])
def test_height_field_reuse_matches_a_fresh_measurement(client, kind):
    """A rigid body that moved a little is measured from its stored height field (vt_gym.tactile.depth.height_field).

    Against a fresh exact measurement at the new pose (moved up to 0.8 mm, tilted up to 0.02 rad): within 5 um
    on smooth surfaces of primitive/hull fields (fine points), 15 um on the mesh (its ray field holds one point
    per 0.375 mm sample, interpolated across the facets); on the samples at a wall or edge within 0.2 x the step
    (a fresh measurement itself places a wall to 1/5 of a sample). A move beyond the stored border rebuilds.
    """
    gel = Gel(client)
    if kind == "ridges":
        body, bottom = ridged_connector(client, mesh=False)
        z0 = -bottom - 0.0003
    elif kind == "box":
        body, z0 = box(client, (0.005, 0.02, 0.005)), 0.0045
    else:
        v, f = icosphere(4)
        flags = {"indices": f.ravel().tolist(), "flags": pybullet.GEOM_FORCE_CONCAVE_TRIMESH} if kind == "mesh" else {}
        shape = client.createCollisionShape(pybullet.GEOM_MESH, vertices=(v * 0.01).tolist(), **flags)
        body, z0 = client.createMultiBody(0.0, shape), 0.009
    sensor = overlap_sensor(client, gel.body, seed=0)
    geometry = sensor.geometry
    rng = np.random.default_rng(1)
    for _ in range(6):
        gel.place(body, [0.0, 0.0, z0])
        geometry.clear_cache()
        geometry.compute()  # builds the field at the reference pose
        field = dict(geometry._fields)
        offset = [*rng.uniform(-8e-4, 8e-4, 2), z0 + rng.uniform(-2e-4, 2e-4)]
        tilt = pybullet.getQuaternionFromEuler(rng.uniform(-0.02, 0.02, 3).tolist())
        gel.place(body, offset, tilt)
        moved = _grid_depth(geometry, geometry.compute())
        assert geometry._fields == field  # reused, not rebuilt
        geometry.clear_cache()
        fresh = _grid_depth(geometry, geometry.compute())
        assert fresh.max() > 2e-4
        error = np.abs(moved - fresh)
        edge = dilate(second_difference(fresh) > 4e-5)
        assert error[~edge].max() < (1.5e-5 if kind == "mesh" else 5e-6)
        assert error[edge].max(initial=0.0) < 0.2 * fresh.max()
    gel.place(body, [0.0, 0.0, z0])
    geometry.clear_cache()
    geometry.compute()
    field = dict(geometry._fields)
    gel.place(body, [0.004, 0.0, z0])  # beyond the stored border
    far = _grid_depth(geometry, geometry.compute())
    assert geometry._fields != field
    geometry.clear_cache()
    assert np.array_equal(far, _grid_depth(geometry, geometry.compute()))
