"""The elastic-layer imprint of rigid bodies (vt_gym.tactile.depth.law_imprint, gel_model="elastic_layer"): the
rendered indentation integrates by the law to the physics' pad force, whatever the physics' penetration."""

from __future__ import annotations

import math

import numpy as np
import pybullet
import pytest

from vt_gym.sim.client import direct_client
from vt_gym.sim.gel_law import ELASTIC_LAYER, PER_POINT_SPRING, ElasticLayer
from vt_gym.tactile import DigitSensor
from vt_gym.tactile.depth.law_imprint import LawImprints, PadForces, overlap_force_offset

RADIUS_M = 0.01
PITCH_M = 2.0e-5
CELL_M2 = PITCH_M * PITCH_M


def _sphere_overlap(overlap_depth_m: float, half_extent_m: float | None = None) -> np.ndarray:
    """The overlap of a sphere of RADIUS_M sunk ``overlap_depth_m`` into a plane, on a fine grid (the cap) reaching
    ``half_extent_m`` from its centre (default: just past the cap)."""
    a = math.sqrt(2.0 * RADIUS_M * overlap_depth_m) if half_extent_m is None else half_extent_m
    xs = np.arange(-a - PITCH_M, a + PITCH_M, PITCH_M)
    x, y = np.meshgrid(xs, xs)
    return np.maximum(overlap_depth_m - (x * x + y * y) / (2.0 * RADIUS_M), 0.0)


@pytest.mark.parametrize("force_n", [0.1, 1.0, 10.0])
def test_sphere_overlap_is_lowered_to_the_law(force_n):
    """A sphere sunk twice as deep as the law says: the solve lowers its cap to the law's depth and contact radius."""
    layer = ElasticLayer()
    d_law = layer.sphere_indentation_m(RADIUS_M, force_n)
    solution = overlap_force_offset(_sphere_overlap(2.0 * d_law), force_n, layer, CELL_M2)
    d = solution.indentation_m
    assert layer.force_n(d, CELL_M2) == pytest.approx(force_n, rel=1e-9)
    assert solution.offset_m == pytest.approx(d_law, rel=0.05)
    assert d.max() == pytest.approx(d_law, rel=0.05)
    radius = math.sqrt(np.count_nonzero(d) * CELL_M2 / math.pi)
    assert radius == pytest.approx(layer.sphere_contact_radius_m(RADIUS_M, d_law), rel=0.05)


def test_flat_overlap_is_lowered_evenly():
    layer, cell = ElasticLayer(), 4.0e-4 * 4.0e-4
    overlap = np.zeros((40, 50))
    overlap[5:35, 10:40] = 1.0e-3  # a flat face 1 mm into the gel over 900 cells
    force = 3.0
    d = overlap_force_offset(overlap, force, layer, cell).indentation_m
    expected = force / (layer.stiffness_per_area_pa_m * cell * 900)
    assert np.allclose(d[5:35, 10:40], expected, rtol=1e-9)
    assert not d[:5].any() and not d[:, :10].any()


def test_the_solve_is_the_exact_root_of_the_piecewise_linear_force():
    """Against bisection on F(c) = k A sum max(h - c, 0), on a random field with ties and zeros."""
    rng = np.random.default_rng(0)
    layer, cell = ElasticLayer(), 1.0e-7
    overlap = np.round(rng.uniform(-2.0e-4, 1.0e-3, (30, 30)), 5).clip(0.0)
    for fraction in (0.01, 0.3, 0.9):
        force = fraction * layer.force_n(overlap, cell)
        lo, hi = 0.0, float(overlap.max())
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if layer.force_n(np.maximum(overlap - mid, 0.0), cell) > force else (lo, mid)
        assert overlap_force_offset(overlap, force, layer, cell).offset_m == pytest.approx(lo, rel=1e-9, abs=1e-15)


def test_the_compiled_solve_of_a_frame_is_numpys_to_the_bit():
    """A frame's float32 overlap goes through depth.law_kernels; its offset and imprint are those of the NumPy
    steps on the same values (float64 input), with ties, zeros, forces the overlap barely carries and ones it
    cannot."""
    rng = np.random.default_rng(3)
    layer, cell = ElasticLayer(), 1.0e-8
    compiled = 0
    for trial in range(600):
        shape = tuple(int(n) for n in rng.integers(1, 70, 2))
        overlap = np.maximum(rng.normal(rng.uniform(-3e-4, 2e-4), 3e-4, shape), 0.0).astype(np.float32)
        if trial % 3 == 0:
            overlap = np.round(overlap, 5).astype(np.float32)  # ties
        carried = layer.force_n(overlap.astype(np.float64), cell)
        for fraction in (0.02, 0.5, 0.999999, 1.0, 1.3):
            force = fraction * carried if carried > 0.0 else 1.0
            fast = overlap_force_offset(overlap, force, layer, cell)
            numpy = overlap_force_offset(overlap.astype(np.float64), force, layer, cell)
            assert (fast.offset_m, fast.scale) == (numpy.offset_m, numpy.scale)
            assert np.array_equal(fast.indentation_m, numpy.indentation_m)
            compiled += fast.offset_m > 0.0
    assert compiled > 500  # the compiled path was the one taken


def test_a_shallow_overlap_is_scaled_to_carry_the_force():
    """The physics penetrates less than the law would sink: the overlap keeps its shape and is scaled to F."""
    layer = ElasticLayer()
    overlap = _sphere_overlap(1.0e-5)
    force = 10.0 * layer.force_n(overlap, CELL_M2)
    solution = overlap_force_offset(overlap, force, layer, CELL_M2)
    assert solution.offset_m == 0.0 and solution.scale == pytest.approx(10.0)
    assert np.allclose(solution.indentation_m, overlap * 10.0)
    assert layer.force_n(solution.indentation_m, CELL_M2) == pytest.approx(force)


@pytest.mark.parametrize("force_n", [0.1, 10.0])
def test_a_shallow_overlap_is_measured_again_deeper_and_lowered(force_n):
    """The physics sank the sphere a tenth of the law's depth: the body measured with the gel plane moved out carries
    the force, and lowered it has the law's depth and contact radius (a scaled cap would be too narrow)."""
    layer = ElasticLayer()
    d_law = layer.sphere_indentation_m(RADIUS_M, force_n)
    extent = 2.0 * layer.sphere_contact_radius_m(RADIUS_M, d_law)
    imprints = LawImprints(PadForces(None, 0, 0), layer, CELL_M2)  # type: ignore[arg-type]  # forces given below
    shallow = (0, 0, _sphere_overlap(0.1 * d_law, extent))
    shifts = []

    def remeasure(group, shift_m):
        shifts.append(shift_m)
        return [(0, 0, _sphere_overlap(0.1 * d_law + shift_m, extent))]

    parts, _ = imprints.apply({7: force_n}, {(7,): [shallow]}, remeasure)
    d = parts[0][2]
    assert shifts and not imprints.solutions[(7,)].scaled
    assert layer.force_n(d, CELL_M2) == pytest.approx(force_n, rel=1e-5)
    assert d.max() == pytest.approx(d_law, rel=0.05)
    radius = math.sqrt(np.count_nonzero(d) * CELL_M2 / math.pi)
    assert radius == pytest.approx(layer.sphere_contact_radius_m(RADIUS_M, d_law), rel=0.05)


def test_force_without_overlap_is_found_by_moving_the_gel_plane_out():
    """Bullet's contact starts 0.1 mm before a convex hull's surface (its collision margin): the body is measured
    with the gel plane moved out until it carries the force, so a force never goes without an imprint."""
    layer, force_n, gap_m = ElasticLayer(), 0.5, 1.0e-4
    d_law = layer.sphere_indentation_m(RADIUS_M, force_n)
    extent = 2.0 * layer.sphere_contact_radius_m(RADIUS_M, d_law)
    imprints = LawImprints(PadForces(None, 0, 0), layer, CELL_M2)  # type: ignore[arg-type]  # forces given below

    def remeasure(group, shift_m):
        return [(0, 0, _sphere_overlap(shift_m - gap_m, extent))] if shift_m > gap_m else []

    parts, bodies = imprints.apply({7: force_n}, {(7,): []}, remeasure)
    assert bodies == [7] and imprints.unimprinted_force_n == 0.0
    assert layer.force_n(parts[0][2], CELL_M2) == pytest.approx(force_n, rel=1e-5)
    assert parts[0][2].max() == pytest.approx(d_law, rel=0.05)


def test_no_imprint_without_force():
    layer = ElasticLayer()
    assert not overlap_force_offset(_sphere_overlap(1.0e-4), 0.0, layer, CELL_M2).indentation_m.any()
    imprints = LawImprints(PadForces(None, 0, 0), layer, CELL_M2)  # type: ignore[arg-type]  # forces given below
    part = (3, 4, _sphere_overlap(1.0e-4).astype(np.float32))
    parts, bodies = imprints.apply({7: 0.0}, {(7,): [part]})
    assert parts == [] and bodies == []
    parts, bodies = imprints.apply({7: 0.5}, {(7,): [part]})
    assert bodies == [7] and parts[0][:2] == (3, 4)
    assert layer.force_n(parts[0][2], CELL_M2) == pytest.approx(0.5, rel=1e-5)


# ------------------------------------------------------------------------------------------------ a real scene
DT, SUBSTEPS = 1.0 / 120.0, 2


def _finger(client, position, orientation, mass_kg: float, stiffness_n_m: float) -> int:
    """A DIGIT finger as the robot's: housing (base), pad link 0 (24 x 18 x 3 mm behind the gel surface) and gel
    link 1 without a collision shape (the frame the sensor is mounted on), both at the gel surface, +z out."""
    pad = client.createCollisionShape(pybullet.GEOM_BOX, halfExtents=[0.012, 0.009, 0.0015],
                                      collisionFramePosition=[0, 0, -0.0015])
    housing = client.createCollisionShape(pybullet.GEOM_BOX, halfExtents=[0.011, 0.013, 0.009],
                                          collisionFramePosition=[0, 0, -0.012])
    finger = client.createMultiBody(mass_kg, housing, basePosition=position, baseOrientation=orientation,
                                    linkMasses=[0.005, 0.0], linkCollisionShapeIndices=[pad, -1],
                                    linkVisualShapeIndices=[-1, -1], linkPositions=[[0, 0, 0]] * 2,
                                    linkOrientations=[[0, 0, 0, 1]] * 2, linkInertialFramePositions=[[0, 0, 0]] * 2,
                                    linkInertialFrameOrientations=[[0, 0, 0, 1]] * 2, linkParentIndices=[0, 0],
                                    linkJointTypes=[pybullet.JOINT_FIXED] * 2, linkJointAxis=[[0, 0, 1]] * 2)
    damping = 2.0 * math.sqrt(stiffness_n_m * 0.05)
    client.changeDynamics(finger, 0, contactStiffness=stiffness_n_m, contactDamping=damping)
    return finger


def _slider(client, body: int, start, orientation=(0, 0, 0, 1)) -> None:
    """Only along world z, no rotation from ``orientation``: a sphere on a pad cannot roll off."""
    client.createConstraint(body, -1, -1, -1, pybullet.JOINT_PRISMATIC, [0, 0, 1], [0, 0, 0], start,
                            childFrameOrientation=orientation)


def _press(client, body: int, force_n: float, steps: int = 90) -> None:
    """Push ``body`` along -z with ``force_n`` ramped over the first half, then held."""
    for step in range(steps):
        for _ in range(SUBSTEPS):
            position = client.getBasePositionAndOrientation(body)[0]
            push = force_n * min(1.0, 2.0 * step / steps)
            client.applyExternalForce(body, -1, [0, 0, -push], position, pybullet.WORLD_FRAME)
            client.stepSimulation()


def _world():
    client = direct_client()
    client.setPhysicsEngineParameter(fixedTimeStep=DT, numSolverIterations=30)
    client.setGravity(0, 0, 0)
    return client


def _peak_and_radius(patch, cell_m2: float) -> tuple[float, float]:
    """The raw patch's deepest indentation and the radius of the circle of its indented area."""
    return float(patch.depth.max()), math.sqrt(np.count_nonzero(patch.depth) * cell_m2 / math.pi)


@pytest.mark.parametrize("sink", [2.0, 0.3])
@pytest.mark.parametrize("force_n", [0.1, 1.0, 10.0])
def test_pressed_sphere_follows_the_law_whatever_the_penetration(force_n, sink):
    """A sphere pressed with a known force into a pad whose contact spring makes it sink ``sink`` x the law's depth:
    the DIGIT's indentation and contact radius are the law's (within 20 %), not the physics' penetration."""
    layer = ElasticLayer()
    d_law = layer.sphere_indentation_m(RADIUS_M, force_n)
    client = _world()
    finger = _finger(client, [0, 0, 0], [0, 0, 0, 1], 0.0, force_n / (sink * d_law))
    sensor = DigitSensor(client, finger, 1, contact_link=0, gel_model=ELASTIC_LAYER, noise_std=0.0)
    start = [0.0005, 0.0003, RADIUS_M + 1e-5]
    sphere = client.createMultiBody(0.05, client.createCollisionShape(pybullet.GEOM_SPHERE, radius=RADIUS_M),
                                    basePosition=start)
    _slider(client, sphere, start)
    _press(client, sphere, force_n)
    felt = sum(cp[9] for cp in client.getContactPoints(bodyA=finger, bodyB=sphere, linkIndexA=0))
    penetration = -min(cp[8] for cp in client.getContactPoints(bodyA=finger, bodyB=sphere))
    frame = sensor.render()
    patch = sensor.geometry.compute()
    client.disconnect()
    assert felt == pytest.approx(force_n, rel=0.02)  # at rest the contact holds the push
    assert (penetration > 1.5 * d_law) if sink > 1 else (penetration < 0.6 * d_law)  # the physics' own depth
    peak, radius = _peak_and_radius(patch, sensor.geometry.pitch_x_m * sensor.geometry.pitch_y_m)
    assert peak == pytest.approx(layer.sphere_indentation_m(RADIUS_M, felt), rel=0.2)
    assert radius == pytest.approx(layer.sphere_contact_radius_m(RADIUS_M, d_law), rel=0.2)
    assert frame.contact and frame.depth.max() > 0.5 * d_law  # the rendered frame shows it (smoothed)


def test_two_fingers_at_equal_force_show_equal_indentations():
    """A sphere squeezed between a fixed finger and a pushed one whose pads' springs differ 4x: at equal force
    the two DIGITs' indentations agree within 10 %, though the physics' penetrations do not."""
    force_n = 3.0
    client = _world()
    lower = _finger(client, [0, 0, 0], [0, 0, 0, 1], 0.0, 2.0e3)
    top_start = [0.0, 0.0, 2.0 * RADIUS_M + 2e-5]
    down = pybullet.getQuaternionFromEuler([math.pi, 0, 0])
    upper = _finger(client, top_start, down, 0.3, 8.0e3)
    _slider(client, upper, top_start, down)
    sphere = client.createMultiBody(0.05, client.createCollisionShape(pybullet.GEOM_SPHERE, radius=RADIUS_M),
                                    basePosition=[0, 0, RADIUS_M + 1e-5])
    sensors = [DigitSensor(client, f, 1, contact_link=0, gel_model=ELASTIC_LAYER, noise_std=0.0)
               for f in (lower, upper)]
    _press(client, upper, force_n, steps=120)
    forces = [sum(cp[9] for cp in client.getContactPoints(bodyA=f, bodyB=sphere, linkIndexA=0))
              for f in (lower, upper)]
    penetrations = [-min(cp[8] for cp in client.getContactPoints(bodyA=f, bodyB=sphere)) for f in (lower, upper)]
    peaks = [float(s.geometry.compute().depth.max()) for s in sensors]
    client.disconnect()
    assert forces[0] == pytest.approx(force_n, rel=0.05) and forces[1] == pytest.approx(force_n, rel=0.05)
    assert penetrations[0] > 2.0 * penetrations[1]  # the softer pad sinks deeper in the physics
    assert peaks[0] == pytest.approx(peaks[1], rel=0.1)
    assert peaks[0] == pytest.approx(ElasticLayer().sphere_indentation_m(RADIUS_M, force_n), rel=0.2)


def test_a_gel_frame_without_collision_shape_needs_its_pad_link():
    client = _world()
    finger = _finger(client, [0, 0, 0], [0, 0, 0, 1], 0.0, 5.0e3)
    with pytest.raises(ValueError, match="contact_link"):
        DigitSensor(client, finger, 1, gel_model=ELASTIC_LAYER)
    assert DigitSensor(client, finger, 0, gel_model=ELASTIC_LAYER).geometry.law is not None  # the pad itself
    assert DigitSensor(client, finger, 1, gel_model=PER_POINT_SPRING).geometry.law is None  # reads no force
    client.disconnect()


def test_the_per_point_gel_reads_no_force_and_renders_the_overlap():
    """gel_model="per_point_spring" (the earlier default): a contact_link changes nothing; the frame is the overlap."""
    from vt_gym.sim.press_scene import press_scene

    client, gel, sphere = press_scene("sphere", RADIUS_M)
    client.resetBasePositionAndOrientation(sphere, [0.001, 0.0, RADIUS_M - 4.0e-4], [0, 0, 0, 1])
    plain, with_link = (DigitSensor(client, gel, -1, seed=3, gel_model=PER_POINT_SPRING, **kw)
                         for kw in ({}, {"contact_link": -1}))
    frames = [s.render() for s in (plain, with_link)]
    patch = plain.geometry.compute()
    client.disconnect()
    assert plain.geometry.law is None and with_link.geometry.law is None
    assert np.array_equal(frames[0].rgb, frames[1].rgb) and np.array_equal(frames[0].depth, frames[1].depth)
    assert patch.depth.max() == pytest.approx(4.0e-4, rel=0.02)  # the geometric overlap, no force read


@pytest.mark.episode
def test_the_robot_closing_on_the_plug_shows_what_each_finger_feels():
    """gel_model="elastic_layer" in the env: closing on the smooth connector, each DIGIT's imprint appears at the
    step its pad force does and integrates by the law to that pad's force, and the two fingers' indentation per
    newton agree within 10 % (issue 25's target; the plug's two faces overlap the two gels over different areas)."""
    import gymnasium as gym

    env = gym.make("vt_gym/UnplugSmoothConnector-v0", gel_model="elastic_layer")
    env.reset(seed=0)
    sensors = env.unwrapped.sensors
    layer = ElasticLayer()
    cell = sensors[0].geometry.pitch_x_m * sensors[0].geometry.pitch_y_m
    first_force: list[int | None] = [None, None]
    first_imprint: list[int | None] = [None, None]
    peaks = None
    for step in range(600):
        env.step(np.array([0.0, 0.0, 0.0, -0.1], dtype=np.float32))
        for i, sensor in enumerate(sensors):
            law = sensor.geometry.law
            if first_force[i] is None and law.pad_force_n > 0.0:
                first_force[i] = step
            if first_imprint[i] is None and sensor.last_frame.contact:
                first_imprint[i] = step
        forces = [s.geometry.law.pad_force_n for s in sensors]
        if min(forces) >= 2.0:
            peaks = [float(s.geometry.compute().depth.max()) for s in sensors]
            volumes = [layer.force_n(s.geometry.compute().depth, cell) for s in sensors]
            break
    env.close()
    assert first_force[0] is not None and first_force == first_imprint
    assert peaks is not None
    assert volumes == pytest.approx(forces, rel=1e-3)
    assert peaks[0] / forces[0] == pytest.approx(peaks[1] / forces[1], rel=0.1)
