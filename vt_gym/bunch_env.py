"""``vt_gym/PickGrapeFromBunch-v0``: the paper's integrated pipeline (Sec. III-C, IV-B) on a simulated grape bunch.

One episode picks ``n_targets`` berries (default three) one after another. For each berry the env runs the grasp
pipeline by itself, as the paper's perception stack ran before its manipulation algorithm:

1. choose the target: of the front-row berries still on the bunch, the one nearest the gripper's side (smallest
   coordinate along the reference approach), ties broken by row order;
2. park the arm out of the camera's view, capture RGB-D with the scene camera (TinyRenderer), back-project to a world
   point cloud, crop the region of interest around the target's segment (vt_gym.grasping.pipeline);
3. sample antipodal grasps within ``cone_half_angle_deg`` of the reference approach (the bunch's inward horizontal),
   rejecting any whose DIGIT fingers would contain a point of a neighbour, a pedicel or the rachis; take the best
   scored grasp whose hand pose the arm reaches within the Panda's joint limits (either of the two symmetric hand
   rotations);
4. place the hand ``retreat_distance_m`` back along that grasp's approach (the transit between berries is not
   simulated: the arm is teleported to that free-space pose) and move it in on a straight line at
   ``approach_speed_m_s`` through simulated physics, gripper open at the grasp's opening;
5. signal the policy: ``info["new_target"] = True`` and ``info["motion_direction"]`` (horizontal, away from the
   bunch). The paper's manipulation algorithm then closes, detects touch and slips, tightens and pulls until the
   pedicel lets go.

When the target is detached and held ``success_distance_m`` away, the env records the pick (``info["picks"]``), the
berry goes to the basket (removed from the scene) and steps 1-5 run for the next one inside that ``step`` call. The
episode succeeds when ``n_targets`` berries are picked and ends early on damage of any berry (target or neighbour),
a drop or an unstable simulation.

The policy restart. ``PaperController.restart(motion_direction)`` is the hook: the controller keeps ``tau_n`` and its
episode-long slip count and log, archives the finished target's slips/touch width in ``targets``, and starts again at
state 1. The evaluation runner calls it on ``info["new_target"]`` (``notify_new_target`` below); observation and action
spaces are those of every other vt-gym env, so a learned policy sees the same inputs and can read the flag from info.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from vt_gym.env import TactileManipulationEnv
from vt_gym.grasping.camera import DepthCamera
from vt_gym.grasping.pipeline import GraspPlan, hand_orientations, plan_grasp
from vt_gym.grasping.sampler import AntipodalSphereSampler, GraspSampler
from vt_gym.sim.bunch import GrapeBunch
from vt_gym.sim.objects_base import ObjectStatus
from vt_gym.sim.robot import DOWNWARD_ORIENTATION
from vt_gym.tasks import PipelineSpec, TaskSpec, load_task

IK_TOLERANCE_M = 0.001  # a pose counts as reachable if IK puts the gel midpoint within 1 mm of it ...
IK_TOLERANCE_RAD = math.radians(0.5)  # ... and the hand within 0.5 deg of its orientation
ARRIVAL_TOLERANCE_M = 0.0005  # the approach ends when the hand is within 0.5 mm of the pre-grasp ...
MAX_ARRIVAL_STEPS = 120  # ... or after at most 2 s of waiting at 60 Hz
PARK_POSITION_M = (-0.35, 0.0, 0.55)  # hand above the robot's base, out of the camera's view, while it captures


def notify_new_target(policy: Any, info: dict[str, Any]) -> None:
    """Restart a policy that supports multi-target episodes when the env says a new target is ready."""
    if info.get("new_target") and hasattr(policy, "restart"):
        policy.restart(motion_direction=info.get("motion_direction"))


class PickFromBunchEnv(TactileManipulationEnv):
    """Pick consecutive berries from a bunch through the camera + grasp-sampler pipeline; see the module docstring.

    Spaces, action scaling and the per-step ``info`` keys are those of TactileManipulationEnv; added info keys:
    ``new_target`` (bool, this step brought the gripper to a new berry's pre-grasp), ``motion_direction`` (the pull
    for the current berry), ``target_index``, ``picks`` (one dict per picked berry), ``grasp`` (the chosen grasp).
    """

    def __init__(self, task: str | TaskSpec = "pick_grape_from_bunch", render_mode: str | None = None,
                 grasp_sampler: GraspSampler | None = None, **overrides: Any) -> None:
        """``grasp_sampler``: any :class:`vt_gym.grasping.GraspSampler` (e.g. a learned one) instead of the
        antipodal sampler built from the spec's ``[pipeline]`` table (``gym.make(..., grasp_sampler=s)``)."""
        spec = task if isinstance(task, TaskSpec) else load_task(task)
        if spec.kind != "pick_from_bunch" or spec.object_type != "grape_bunch":
            raise ValueError(f"PickFromBunchEnv needs a pick_from_bunch task with a grape_bunch, got {spec.id!r}")
        super().__init__(spec, render_mode=render_mode, **overrides)
        pipeline = self.task.pipeline
        assert pipeline is not None
        self.pipeline: PipelineSpec = pipeline
        if grasp_sampler is not None and not callable(getattr(grasp_sampler, "sample", None)):
            raise TypeError(f"grasp_sampler must have a sample(target_points, obstacle_points, reference_approach, "
                            f"rng) method (vt_gym.grasping.GraspSampler), got {type(grasp_sampler).__name__}")
        self.sampler: GraspSampler = grasp_sampler or AntipodalSphereSampler(
            cone_half_angle_deg=pipeline.cone_half_angle_deg, n_candidates=int(pipeline.grasp_candidates),
            clearance_m=pipeline.grasp_clearance_m, min_clearance_m=pipeline.grasp_min_clearance_m,
            clearance_cap_m=pipeline.grasp_clearance_cap_m)
        self.plans: list[GraspPlan] = []
        self.picks: list[dict[str, Any]] = []

    @property
    def bunch(self) -> GrapeBunch:
        assert isinstance(self.object, GrapeBunch)
        return self.object

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        self.plans, self.picks = [], []
        self._new_target = False
        self._pipeline_failure = ""
        self._target_start_s = 0.0
        self._steps_started = False  # the base class's clock exists only after its reset
        obs, info = super().reset(seed=seed, options=options)  # spawns the bunch and calls _place_robot
        if not self._pipeline_failure:
            obs = self._approach(obs)
        # The episode's clock starts at the first pre-grasp pose, as in every other task.
        self._t, self._steps = 0.0, 0
        self._steps_started = True
        self._target_start_s = 0.0
        self._restart_touch()
        self._new_target = True
        return obs, self._info(self.object.status())

    def step(self, action):
        if self._pipeline_failure:  # no berry could be grasped: nothing to act on, the episode is over
            self._check_open()
            obs = {k: v.copy() for k, v in self._last_obs.items()}
            return obs, 0.0, True, False, self._info(self.object.status())
        obs, reward, terminated, truncated, info = super().step(action)
        if not self.bunch.target_succeeded():
            return obs, reward, terminated, truncated, info
        self._record_pick()
        if terminated:  # the last berry (or damage in the same step): the pick is in info["picks"]
            return obs, reward, terminated, truncated, self._info(self.object.status())
        self.bunch.release_target()
        self._start_next_target()
        if not self._pipeline_failure:
            obs = self._approach(obs)
        self._restart_touch()
        self._new_target = True
        status = self.object.status()
        info = self._info(status)
        terminated = bool(status.damaged or status.unstable or self._unstable or self._pipeline_failure)
        return obs, reward, terminated, truncated, info

    # ------------------------------------------------------------------ pipeline
    def _place_robot(self) -> None:
        """Instead of a fixed pre-grasp above the object: the pipeline chooses the first berry and its grasp."""
        self._start_next_target()

    def _start_next_target(self) -> None:
        bunch = self.bunch
        attached = bunch.attached_indices()
        if not attached:
            self._pipeline_failure = "no berry left on the bunch"
            return
        reference = -bunch.front_direction
        order = sorted(attached, key=lambda i: (float(bunch.berries[i].grasp_point() @ reference), i))
        for index in order:
            bunch.begin_target(index)
            plan = self._plan(index, reference)
            self.plans.append(plan)
            if plan.chosen is not None:
                self._target_start_s = getattr(self, "_t", 0.0) if self._steps_started else 0.0
                return
        self._pipeline_failure = f"no reachable collision-free grasp on any of the berries {order}"

    def _camera(self) -> DepthCamera:
        p, bunch = self.pipeline, self.bunch
        az = math.radians(p.camera_azimuth_deg)
        f = bunch.front_direction
        side = np.cross([0.0, 0.0, 1.0], f)
        horizontal = math.cos(az) * f + math.sin(az) * side
        el = math.radians(p.camera_elevation_deg)
        look_at = np.mean([s.centre_m for s in bunch.slots if s.soft], axis=0)
        eye = look_at + p.camera_distance_m * (math.cos(el) * horizontal + np.array([0.0, 0.0, math.sin(el)]))
        return DepthCamera(self.client, tuple(eye), tuple(look_at), width=int(p.camera_width),
                           height=int(p.camera_height), fov_y_deg=p.camera_fov_deg, near_m=0.05, far_m=2.0)

    def _plan(self, index: int, reference: np.ndarray) -> GraspPlan:
        """Park the arm, capture, sample; choose the best grasp the arm reaches and put the hand at its retreat pose."""
        robot, bunch = self.robot, self.bunch
        robot.reset(np.array(PARK_POSITION_M), robot.width_target_m, orientation=DOWNWARD_ORIENTATION)
        plan = plan_grasp(self._camera(), bunch.berries[index].body_id, bunch.obstacle_body_ids(), reference,
                          self.sampler, self.np_random, roi_radius_m=self.pipeline.roi_radius_m)
        for grasp in plan.grasps:
            for quat in hand_orientations(grasp):
                retreat = grasp.center_m - grasp.approach * self.pipeline.retreat_distance_m
                if self._reachable(grasp.center_m, quat) and self._reachable(retreat, quat):
                    plan.chosen, plan.orientation = grasp, quat
                    robot.reset(retreat, grasp.opening_m, orientation=quat)
                    return plan
            plan.rejected_unreachable += 1
        robot.reset(np.array(PARK_POSITION_M), robot.width_target_m, orientation=DOWNWARD_ORIENTATION)
        return plan

    def _reachable(self, position: np.ndarray, quat: tuple[float, float, float, float]) -> bool:
        robot = self.robot
        # The reset solves inside the joint limits (vt_gym.sim.kinematics clips every step): a pose outside them
        # shows as a position or orientation error.
        robot.reset(position, robot.width_target_m, orientation=quat)
        error = float(np.linalg.norm(robot.ee_position_m() - position))
        return error < IK_TOLERANCE_M and robot.reset_residual[1] < IK_TOLERANCE_RAD

    def _approach(self, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Straight-line move from the retreat pose to the pre-grasp through simulated physics, gripper open."""
        plan = self.plans[-1]
        assert plan.chosen is not None
        goal = plan.chosen.center_m
        step_m = self.pipeline.approach_speed_m_s * self.control_dt
        settled = 0
        for _ in range(int(math.ceil(self.pipeline.retreat_distance_m / step_m)) + MAX_ARRIVAL_STEPS):
            delta = goal - self.robot.ee_target_m
            dist = float(np.linalg.norm(delta))
            move = delta / dist * min(dist, step_m) if dist > 1e-12 else np.zeros(3)
            obs, _, terminated, _, _ = TactileManipulationEnv.step(self, np.append(move / self.max_ee_step_m, 0.0))
            if terminated:
                break
            if dist < 1e-12 and np.linalg.norm(self.robot.ee_position_m() - goal) < ARRIVAL_TOLERANCE_M:
                settled += 1
                if settled >= 3:
                    break
        return obs

    def _restart_touch(self) -> None:
        """Per-berry touch bookkeeping (compression is measured from the width at touch of this berry)."""
        self._touch_time_s, self._touch_width_m = None, None

    def _record_pick(self) -> None:
        target = self.bunch.target
        plan = self.plans[-1]
        grasp = plan.chosen
        self.picks.append({
            "berry": self.bunch.target_index,
            "start_time_s": self._target_start_s,
            "detach_time_s": self._t,
            "contact_width_m": self._touch_width_m,
            "final_width_m": self._width_m,
            "compression_pct": self.compression_pct(),
            "peak_compression_strain": target.peak_compression_strain,
            "peak_stem_tension_n": target.peak_stem_tension_n,
            "peak_squeeze_force_n": target.peak_squeeze_force_n,
            "grasp_score": None if grasp is None else grasp.score,
            "grasp_angle_deg": None if grasp is None else grasp.angle_to_deg(plan.reference_approach),
        })

    # ------------------------------------------------------------------ info
    def _info(self, status: ObjectStatus) -> dict[str, Any]:
        info = super()._info(status)
        if status.unstable and not self._unstable_cause:
            info["unstable_cause"] = self.bunch.unstable_cause or info["unstable_cause"]
        plan = self.plans[-1] if self.plans else None
        chosen = plan.chosen if plan is not None else None
        info.update({
            "new_target": bool(self._new_target),
            "motion_direction": tuple(float(v) for v in self.bunch.pull_direction()),
            "target_index": int(status.extra.get("target_index", -1)),
            "picks": [dict(p) for p in self.picks],
            "pipeline_failure": self._pipeline_failure,
            "grasp": None if chosen is None else {
                "center_m": chosen.center_m.tolist(), "approach": chosen.approach.tolist(),
                "closing_axis": chosen.closing_axis.tolist(), "opening_m": chosen.opening_m, "score": chosen.score,
                "candidates": len(plan.grasps),
            },
        })
        self._new_target = False
        return info
