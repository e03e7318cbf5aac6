"""PickGrapeFromBunch-v0: the bunch scene, the camera + grasp-sampler pipeline, and three berries picked in a row.

Real PyBullet FEM throughout. The fast tests build the bunch; the env's reset and approach (seconds, run once for
the tests that read it) and the episode of the paper's controller over three berries (minutes on the 2-core machine,
marked slow) are episode tests.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pybullet
import pytest
from support import REPRODUCED_FIELDS, committed_episodes

import vt_gym
from vt_gym.environment.bunch_task import PickFromBunchTask
from vt_gym.grasping.sampler import AntipodalSphereSampler
from vt_gym.sim.bunch import NEIGHBOUR_UPDATE_STEPS, GrapeBunch
from vt_gym.sim.client import make_client
from vt_gym.sim.kinematics import PANDA_Q_HIGH, PANDA_Q_LOW
from vt_gym.specs.task_spec import PipelineSpec, load_task

ENV_ID = "vt_gym/PickGrapeFromBunch-v0"
PHYSICS = load_task("pick_grape_from_bunch").physics  # the env's own step (envs/pick_grape_from_bunch.toml)
NEIGHBOUR_STEPS = NEIGHBOUR_UPDATE_STEPS  # physics steps after which every neighbour has been read once
# The tests reading the env after its approach share it (they only read it): one xdist worker runs them.
APPROACHED = pytest.mark.xdist_group("bunch-approached")


@pytest.fixture(scope="module")
def reset_env():
    """The env after its reset, the transit from the park pose and the scripted approach to the first berry's
    pre-grasp (the first subtask); shared read-only by the tests of this module."""
    env = gym.make(ENV_ID)
    _, info = env.reset(seed=0)
    assert info["phase"] == "transit" and info["subtasks"][0]["outcome"] == "pending"
    while info["phase"] in ("transit", "approach"):
        _, _, terminated, _, info = env.step(np.ones(4, dtype=np.float32))  # overridden by the transit, approach
        assert info["action_overridden"] or info["phase"] == "manipulate"
        assert not terminated
    assert [e["name"] for e in info["events"]] == ["subtask_start"] and info["subtasks"][0]["outcome"] == "running"
    yield env
    env.close()


def _spawned_bunch(seed: int, **kwargs) -> tuple[GrapeBunch, object]:
    client = make_client(PHYSICS)
    bunch = GrapeBunch(**kwargs)
    bunch.spawn(client, np.random.default_rng(seed))
    return bunch, client


def test_registered_with_the_bunch_task():
    assert ENV_ID in vt_gym.ENV_IDS
    env = gym.make(ENV_ID)
    try:
        assert isinstance(env.unwrapped.task, PickFromBunchTask)
        assert env.action_space.shape == (4,)
        assert {"tactile_left", "tactile_right", "gripper_width", "ee_position"} <= set(env.observation_space.spaces)
    finally:
        env.close()


def test_bunch_berries_are_fem_touching_neighbours_with_seeded_variation():
    bunch, client = _spawned_bunch(0)
    try:
        assert len(bunch.berries) == 4 and len(bunch.back_ids) == 3
        for berry in bunch.berries:  # real NeoHookean soft bodies
            assert len(client.getMeshData(berry.body_id, flags=pybullet.MESH_DATA_SIMULATION_MESH)[1]) == 27
        # Row neighbours are within the soft contact margins of each other (touching), not interpenetrating.
        soft = [s for s in bunch.slots if s.soft]
        for a, b in zip(soft, soft[1:]):
            surface_gap = np.linalg.norm(a.centre_m - b.centre_m) - min(a.semi_axes_m) - min(b.semi_axes_m)
            assert 0.0 < surface_gap <= 2 * bunch.collision_margin_m + 0.001 + 2 * bunch.placement_noise_m
        for _ in range(360):  # 0.5 s: resting on each other they stay intact and stable
            client.stepSimulation()
        bunch.on_physics_step(_no_grip(), PHYSICS.time_step_s)
        status = bunch.status()
        assert not status.unstable and not status.damaged
        assert status.extra["neighbour_peak_strain"] < 0.05
        radii = [min(s.semi_axes_m) for s in soft]
    finally:
        client.disconnect()
    again, client = _spawned_bunch(0)
    other, client2 = _spawned_bunch(1)
    try:
        assert [min(s.semi_axes_m) for s in again.slots if s.soft] == radii  # same seed, same bunch
        assert [min(s.semi_axes_m) for s in other.slots if s.soft] != radii  # another seed, another bunch
    finally:
        client.disconnect()
        client2.disconnect()


def test_ringed_berries_are_ringed_around_their_vertical_poles_and_rest_stably():
    """grip_pole_rings (opt-in in the bunch): every soft berry is refined around its two poles on world z, the axis its
    sampled grasps close along, and the ringed row rests on its pedicels as the coarse one does."""
    bunch, client = _spawned_bunch(0, grip_pole_rings=True)
    try:
        for berry, slot in zip(bunch.berries, (s for s in bunch.slots if s.soft)):
            nodes = berry.nodes_m()
            assert len(nodes) == 27 + 2 * 9
            height = np.abs(nodes[:, 2] - slot.centre_m[2])
            # the two poles on z, then the 2 x 8 ring nodes GRIP_RING_DROP_M below them (as spawned)
            np.testing.assert_allclose(np.sort(height)[-18:-2], slot.semi_axes_m[2] - 0.0005, atol=1e-4)
        for _ in range(360):
            client.stepSimulation()
        bunch.on_physics_step(_no_grip(), PHYSICS.time_step_s)
        status = bunch.status()
        assert not status.unstable and not status.damaged
        assert status.extra["neighbour_peak_strain"] < 0.05
    finally:
        client.disconnect()


def _no_grip():
    from vt_gym.sim.objects_base import GripState

    return GripState(np.zeros(2), np.array([0.0, 0.0, 1.0]), np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.1]]))


@pytest.mark.episode
@APPROACHED
def test_pipeline_grasps_respect_the_cone_and_clear_the_neighbours(reset_env):
    env = reset_env.unwrapped
    task, scene = env.task, env.scene
    plan = task.plans[-1]
    cone = task.pipeline.cone_half_angle_deg
    assert plan.chosen is not None and len(plan.grasps) >= 3
    assert len(plan.target_points) > 100 and len(plan.obstacle_points) > 100  # the ROI holds neighbours too
    for g in plan.grasps:
        assert g.angle_to_deg(plan.reference_approach) <= cone + 1e-6
        assert abs(float(g.approach @ g.closing_axis)) < 1e-9
        assert g.clearance_m >= task.pipeline.grasp_min_clearance_m
    # Best first; the chosen one is the best the arm reaches (every better one was rejected as unreachable).
    assert all(a.score >= b.score for a, b in zip(plan.grasps, plan.grasps[1:]))
    assert plan.grasps.index(plan.chosen) == plan.rejected_unreachable
    # The fitted grasp centre is on the real berry (FEM centroid) within 1.5 mm.
    assert np.linalg.norm(plan.chosen.center_m - task.bunch.target.grasp_point()) < 0.0015
    # Independent of the point cloud: the chosen fingers keep clear of every neighbour's true FEM nodes ...
    neighbours = [b for i, b in enumerate(task.bunch.berries) if i != task.bunch.target_index]
    nodes = np.concatenate([b.nodes_m() for b in neighbours])
    g = plan.chosen
    assert AntipodalSphereSampler._clearance(g.center_m, g.approach, g.closing_axis, g.opening_m, nodes) > 0.0
    # ... and after the simulated approach the hand is at the pre-grasp, within the Panda's joint limits,
    # touching nothing: no contact with any berry, the target not yet squeezed.
    robot = scene.robot
    assert np.linalg.norm(robot.ee_position_m() - g.center_m) < 0.001
    q = robot.arm_joint_positions_rad
    assert np.all(q >= PANDA_Q_LOW) and np.all(q <= PANDA_Q_HIGH)
    for body in task.bunch.soft_body_ids() + task.bunch.back_ids:
        assert not scene.client.getContactPoints(bodyA=robot.body_id, bodyB=body)
    (left, _), (right, _) = robot.gel_poses()
    closing = (right - left) / np.linalg.norm(right - left)
    assert abs(float(closing @ g.closing_axis)) > math.cos(math.radians(2.0))


@pytest.mark.episode
@APPROACHED
def test_grasp_plot_is_written(reset_env, tmp_path):
    from vt_gym.evaluation.plots import grasp_plan_plot

    path = grasp_plan_plot(reset_env.unwrapped.task.plans[-1].as_dict(), tmp_path / "grasps.png")
    assert path.stat().st_size > 10_000


def test_bad_parameters_give_clear_errors():
    with pytest.raises(ValueError, match="n_targets"):
        GrapeBunch(n_front=3, n_targets=4)
    with pytest.raises(ValueError, match="n_front"):
        GrapeBunch(n_front=1.5)
    with pytest.raises(ValueError, match="front_direction"):
        GrapeBunch(front_direction=(1.0, 1.0, 0.0))
    with pytest.raises(ValueError, match="berry_radius_m"):
        GrapeBunch(berry_radius_m=0.5)
    with pytest.raises(ValueError, match="variety"):
        GrapeBunch(variety="tomato")
    with pytest.raises(ValueError, match="young_modulus_pa"):
        GrapeBunch(young_modulus_pa=-1.0)
    with pytest.raises(TypeError, match="unknown parameter"):
        GrapeBunch(n_berries=5)
    # the smallest berry the layout can draw (4.8 mm, elongated 1.1 along the pedicel) cannot be ringed 2.5 mm deep
    with pytest.raises(ValueError, match=r"semi_axes_m=\(0\.0048, 0\.00528.*grip_ring_drop_m=0.0025"):
        GrapeBunch(grip_pole_rings=True, berry_radius_m=0.005, berry_radius_spread_m=0.0002, grip_ring_drop_m=0.0025)
    GrapeBunch(grip_ring_drop_m=0.0025, berry_radius_m=0.005)  # unringed: the depth is not used
    with pytest.raises(ValueError, match="cone_half_angle_deg"):
        PipelineSpec(cone_half_angle_deg=0.0)
    with pytest.raises(ValueError, match="camera_width"):
        PipelineSpec(camera_width=10)
    spec = load_task("pick_grape_from_bunch")
    with pytest.raises(ValueError, match="roi_radius_m"):
        spec.with_overrides(roi_radius_m=5.0)
    with pytest.raises(TypeError, match="unknown parameter"):
        gym.make(ENV_ID, camera_resolution=3)
    with pytest.raises(ValueError, match="pick_from_bunch"):
        PickFromBunchTask(load_task("detach_black_grape"))
    # Pipeline parameters belong to the bunch task only.
    with pytest.raises(TypeError, match="unknown parameter"):
        load_task("detach_black_grape").with_overrides(roi_radius_m=0.05)


@pytest.mark.slow
def test_seeded_episode_picks_three_berries_without_damage():
    """Paper Sec. IV-B: three consecutive black grapes detached from a bunch, none damaged."""
    from vt_gym.evaluation.episode import EpisodeJob, run_episode
    from vt_gym.evaluation.policy_spec import resolve_policy

    result = run_episode(EpisodeJob(ENV_ID, seed=0, policy=resolve_policy("baseline"), capture_strip=True))
    r = result.record
    assert r["success"], r
    assert not r["damaged"] and not r["unstable"] and not r["dropped"], r
    targets = r["subtasks"]
    assert len(targets) == 3 and len({t["berry"] for t in targets}) == 3
    assert all(t["outcome"] == "success" for t in targets)
    for t in targets:
        assert t["slips"] >= 1  # a berry softer than the gel needs at least one tightening to come off
        assert 5.0 < t["compression_pct"] < 35.0
        assert t["peak_compression_strain"] < 0.30  # below the burst strain
        assert 5.0 < t["duration_s"] < 80.0
        # the moves between berries run through the physics, timed apart from the manipulation (issue #15 item 9)
        assert t["transit_s"] > 1.0 and t["approach_s"] > 0.5 and t["carry_release_s"] > 0.5, t
    moving = sum(t["transit_s"] + t["approach_s"] + t["carry_release_s"] for t in targets)
    assert r["simulated_s"] == pytest.approx(sum(t["duration_s"] for t in targets) + moving, abs=0.1)
    assert len(result.grasp_plans) == 3 and all(p["chosen"] is not None for p in result.grasp_plans)
    # and it is the committed evaluation's episode (baselines/results/episodes.csv), exactly
    (row,) = [c for c in committed_episodes(ENV_ID) if c["seed"] == 0]
    assert {k: r[k] for k in REPRODUCED_FIELDS} == {k: row[k] for k in REPRODUCED_FIELDS}


@pytest.mark.episode
def test_the_hand_reaches_the_first_berry_through_the_physics_and_the_bunch_collides():
    """Issue #15 item 9: no teleport from the park pose to the pre-grasp; the rachis and pedicels have colliders."""
    env = gym.make(ENV_ID, tactile_enabled=False)
    try:
        _, info = env.reset(seed=0)
        robot, task = env.unwrapped.scene.robot, env.unwrapped.task
        step_m = env.unwrapped.max_ee_step_m
        path = [robot.ee_position_m()]
        while info["phase"] in ("transit", "approach"):
            _, _, terminated, _, info = env.step(np.zeros(4, dtype=np.float32))
            assert not terminated, info
            path.append(robot.ee_position_m())
        moves = np.linalg.norm(np.diff(path, axis=0), axis=1)
        assert moves.max() < 1.5 * step_m  # at most the arm's 0.1 m/s (and the compliant hand's lag): no jump
        assert np.linalg.norm(path[-1] - path[0]) > 0.2  # from the park pose above and behind the bunch
        assert info["time_s"] > 3.0
        bunch, client = task.bunch, env.unwrapped.scene.client
        for body in (*bunch.marker_ids, *(b.pedicel_id for b in bunch.berries)):
            assert client.getCollisionShapeData(body, -1), body  # the rachis, its lateral and every pedicel
        assert bunch.basket_id >= 0
    finally:
        env.close()



@pytest.mark.episode
def test_the_plan_takes_a_transit_the_arm_follows_where_a_joint_limit_lies_between_reachable_ends():
    """Seed 12's best grasp has reachable ends in both hand rotations, but the first rotation's transit from the park
    pose drives joint 2 into its limit half-way (the arm refused the move and the pipeline gave up, 7 s in). The plan
    checks the path on the kinematic twin and takes the other rotation, whose transit arrives."""
    from vt_gym.environment.transit import commanded_poses
    from vt_gym.grasping.pipeline import hand_orientations

    env = gym.make(ENV_ID, tactile_enabled=False)
    try:
        _, info = env.reset(seed=12)
        task, robot = env.unwrapped.task, env.unwrapped.scene.robot
        plan = task.plans[-1]
        first, second = hand_orientations(plan.grasps[0])
        assert plan.chosen is plan.grasps[0] and plan.orientation == second
        step_m = task.pipeline.transit_speed_m_s * task.control_dt
        park_q = robot.arm.q_rad.copy()

        def followed(quat) -> bool:
            waypoints = task._transit_waypoints(plan.grasps[0], quat)
            return robot.follows(commanded_poses(robot.ee_target_m, robot.orientation, waypoints, step_m))

        assert not followed(first) and followed(second)
        np.testing.assert_array_equal(robot.arm.q_rad, park_q)  # the check moved only the twin, and put it back
        while info["phase"] == "transit":
            _, _, terminated, _, info = env.step(np.zeros(4, dtype=np.float32))
            assert not terminated, info["pipeline_failure"]
        assert info["phase"] == "approach" and not info["pipeline_failure"]
    finally:
        env.close()


def test_controller_restart_for_a_new_berry_keeps_calibration_and_counts():
    """PaperController.restart: the first subtask starts afresh; a later one at state 1 with tau_n kept."""
    from vt_gym.policies import ControllerState, PaperController

    rng = np.random.default_rng(0)
    ctl = PaperController(control_dt=1 / 60, max_ee_step_m=0.001, max_width_step_m=0.0005,
                          motion_direction=(0.0, 0.0, 1.0), motion_speed_m_s=0.005, noise_frames=5,
                          reference_frames=3, settle_frames=0)

    def obs():
        frames = {k: np.clip(120 + rng.normal(0, 7, (24, 32, 3)), 0, 255).astype(np.uint8)
                  for k in ("tactile_left", "tactile_right")}
        return {**frames, "gripper_width": np.array([0.03]), "ee_position": np.zeros(3)}

    for _ in range(4):  # frames before the first subtask (the bunch's approach) are forgotten at its start
        ctl.act(obs())
    ctl.restart(motion_direction=(0.0, -1.0, 0.0))  # the first subtask: afresh, with its pull
    assert ctl.state is ControllerState.CALIBRATE_NOISE and ctl.step_index == 0 and ctl.tau_n is None
    np.testing.assert_allclose(ctl.motion_direction, (0.0, -1.0, 0.0))
    while ctl.state is not ControllerState.CLOSE:
        ctl.act(obs())
    tau_n = ctl.tau_n
    ctl.k_s, ctl.slip_count = 4.0, 2  # as after two slips on the first berry
    ctl.restart(motion_direction=(1.0, 0.0, 0.0))
    assert ctl.state is ControllerState.REFERENCE and ctl.tau_n == tau_n and ctl.k_s == 1.0
    np.testing.assert_allclose(ctl.motion_direction, (1.0, 0.0, 0.0))
    for _ in range(3):
        ctl.act(obs())
    assert ctl.state is ControllerState.CLOSE and ctl.slip_count == 2


def test_damage_of_a_neighbour_is_recorded_and_named():
    """A neighbour squeezed beyond the burst strain, or torn off its pedicel, is damage of the bunch."""
    bunch, client = _spawned_bunch(0)
    try:
        bunch.begin_target(1)
        neighbour = bunch.berries[2]
        for _ in range(NEIGHBOUR_STEPS):
            bunch.on_physics_step(_no_grip(), PHYSICS.time_step_s)
        assert not bunch.status().damaged
        nodes = neighbour.nodes_m()
        centre = nodes.mean(axis=0)
        squeezed = centre + (nodes - centre) * np.array([0.6, 1.0, 1.0])  # 40 % along the row
        client.resetMeshData(neighbour.body_id, vertices=squeezed.tolist())
        for _ in range(NEIGHBOUR_STEPS):
            bunch.on_physics_step(_no_grip(), PHYSICS.time_step_s)
        status = bunch.status()
        assert status.damaged and status.damage_cause.startswith("neighbour berry 2: burst"), status.damage_cause
    finally:
        client.disconnect()
    bunch, client = _spawned_bunch(0)
    try:
        bunch.begin_target(0)
        bunch.berries[3].detached = True
        status = bunch.status()
        assert status.damaged and "neighbour berry 3: torn off its pedicel" in status.damage_cause
    finally:
        client.disconnect()


class _CountingSampler:
    """A plug-in sampler (the GraspSampler protocol): delegates to the antipodal one and counts its calls."""

    def __init__(self) -> None:
        self.inner = AntipodalSphereSampler()
        self.calls = 0

    def sample(self, target_points, obstacle_points, reference_approach, rng):
        self.calls += 1
        return self.inner.sample(target_points, obstacle_points, reference_approach, rng)


def test_a_plug_in_grasp_sampler_replaces_the_default():
    sampler = _CountingSampler()
    env = gym.make(ENV_ID, grasp_sampler=sampler)
    try:
        env.reset(seed=0)
        assert env.unwrapped.task.sampler is sampler and sampler.calls >= 1
    finally:
        env.close()
    with pytest.raises(TypeError, match="grasp_sampler must have a sample"):
        gym.make(ENV_ID, grasp_sampler=object())
