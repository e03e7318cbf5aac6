"""``vt_gym/PickGrapeFromBunch-v0``: the paper's integrated pipeline (Sec. III-C, IV-B) as a Task with phases.

One episode picks ``n_targets`` berries (default three), one subtask each, through four phases per berry:

1. **plan** (within one control step): choose the target: of the front-row berries still on the bunch, the one
   nearest the gripper's side (smallest coordinate along the reference approach), ties broken by row order; park the
   arm out of the camera's view, capture RGB-D with the scene camera (TinyRenderer), back-project to a world point
   cloud, crop the region of interest around the target's segment (vt_gym.grasping.pipeline); sample antipodal grasps
   within ``cone_half_angle_deg`` of the reference approach (the bunch's inward horizontal), rejecting any whose DIGIT
   fingers would contain a point of a neighbour, a pedicel or the rachis; take the best scored grasp whose hand pose
   the arm reaches within the Panda's joint limits (either of the two symmetric hand rotations) and put the hand
   ``retreat_distance_m`` back along its approach (the transit between berries is not simulated: a teleport);
2. **approach**: env steps like any other (physics, frames, the episode's clock and time limit) in which the task
   replaces the policy's command by a straight-line move to the pre-grasp at ``approach_speed_m_s``, gripper open
   (``info["action_overridden"]``);
3. **manipulate**: the policy acts. The subtask starts here (``subtask_start`` event; ``info["motion_direction"]`` is
   the pull, horizontal away from the bunch): the paper's controller restarts on it and closes, detects touch and
   slips, tightens and pulls until the pedicel lets go;
4. **release**: once the target is detached and held ``success_distance_m`` away, the subtask succeeds, the berry goes
   to the basket (removed from the scene) and the next berry's plan runs in the same step.

The episode succeeds when every subtask has; it ends early on damage of any berry (target or neighbour), a drop, an
unstable simulation, or when no reachable collision-free grasp is left (``info["pipeline_failure"]``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from vt_gym.environment.grasp_events import SubtaskRecord
from vt_gym.environment.task import Command, Task
from vt_gym.grasping.camera import DepthCamera
from vt_gym.grasping.pipeline import GraspPlan, hand_orientations, plan_grasp
from vt_gym.grasping.sampler import AntipodalSphereSampler, GraspSampler
from vt_gym.sim.bunch import GrapeBunch
from vt_gym.sim.objects_base import ObjectStatus
from vt_gym.sim.robot import DOWNWARD_ORIENTATION
from vt_gym.sim.scene import Scene
from vt_gym.tasks import PipelineSpec, TaskSpec

IK_TOLERANCE_M = 0.001  # a pose counts as reachable if IK puts the gel midpoint within 1 mm of it ...
IK_TOLERANCE_RAD = math.radians(0.5)  # ... and the hand within 0.5 deg of its orientation
ARRIVAL_TOLERANCE_M = 0.0005  # the approach ends when the hand is within 0.5 mm of the pre-grasp for 3 steps ...
ARRIVAL_STEPS = 3
MAX_ARRIVAL_STEPS = 120  # ... or after at most 2 s of waiting at 60 Hz
PARK_POSITION_M = (-0.35, 0.0, 0.55)  # hand above the robot's base, out of the camera's view, while it captures


class PickFromBunchTask(Task):
    """Pick consecutive berries from a bunch through the camera + grasp-sampler pipeline; see the module docstring.

    Added ``info`` keys: ``motion_direction`` (the pull for the current berry), ``target_index`` (the berry of the
    bunch), ``pipeline_failure``, ``grasp`` (the chosen grasp of the current berry).
    """

    phase_names = ("plan", "approach", "manipulate", "release")

    def __init__(self, spec: TaskSpec, grasp_sampler: GraspSampler | None = None) -> None:
        if spec.kind != "pick_from_bunch" or spec.object_type != "grape_bunch":
            raise ValueError(f"PickFromBunchTask needs a pick_from_bunch task with a grape_bunch, got {spec.id!r}")
        super().__init__(spec)
        assert spec.pipeline is not None
        self.pipeline: PipelineSpec = spec.pipeline
        if grasp_sampler is not None and not callable(getattr(grasp_sampler, "sample", None)):
            raise TypeError(f"grasp_sampler must have a sample(target_points, obstacle_points, reference_approach, "
                            f"rng) method (vt_gym.grasping.GraspSampler), got {type(grasp_sampler).__name__}")
        p = self.pipeline
        self.sampler: GraspSampler = grasp_sampler or AntipodalSphereSampler(
            cone_half_angle_deg=p.cone_half_angle_deg, n_candidates=int(p.grasp_candidates),
            clearance_m=p.grasp_clearance_m, min_clearance_m=p.grasp_min_clearance_m,
            clearance_cap_m=p.grasp_clearance_cap_m)
        self.plans: list[GraspPlan] = []

    # ------------------------------------------------------------------ episode
    def initialize_episode(self, scene: Scene, rng: np.random.Generator) -> list[dict[str, Any]]:
        self._rng = rng
        self.bunch: GrapeBunch = scene.object  # type: ignore[assignment]
        n = int(self.bunch.n_targets)
        self.subtasks = [SubtaskRecord(i, f"berry {i + 1}") for i in range(n)]
        self._begin_episode_state()
        self.plans = []
        self.pipeline_failure = ""
        self._next = 0  # the next subtask to start
        self._plan_next(scene)
        scene.start_episode()
        return []

    def _plan_next(self, scene: Scene) -> None:
        """Phase plan: the next berry's grasp, hand at its retreat pose; then the approach (or the end)."""
        self.phase = "plan"
        bunch = self.bunch
        attached = bunch.attached_indices()
        if not attached:
            self.pipeline_failure = "no berry left on the bunch"
            return
        reference = -bunch.front_direction
        order = sorted(attached, key=lambda i: (float(bunch.berries[i].grasp_point() @ reference), i))
        for index in order:
            bunch.begin_target(index)
            plan = self._plan(scene, index, reference)
            self.plans.append(plan)
            if plan.chosen is not None:
                self.phase = "approach"
                self._approach_steps, self._settled, self._approach_dist = 0, 0, math.inf
                self._approach_limit = (int(math.ceil(self.pipeline.retreat_distance_m / self._approach_step_m()))
                                        + MAX_ARRIVAL_STEPS)
                return
        self.pipeline_failure = f"no reachable collision-free grasp on any of the berries {order}"

    def _camera(self, scene: Scene) -> DepthCamera:
        p, bunch = self.pipeline, self.bunch
        az = math.radians(p.camera_azimuth_deg)
        f = bunch.front_direction
        side = np.cross([0.0, 0.0, 1.0], f)
        horizontal = math.cos(az) * f + math.sin(az) * side
        el = math.radians(p.camera_elevation_deg)
        look_at = np.mean([s.centre_m for s in bunch.slots if s.soft], axis=0)
        eye = look_at + p.camera_distance_m * (math.cos(el) * horizontal + np.array([0.0, 0.0, math.sin(el)]))
        return scene.depth_camera(eye, look_at, width=int(p.camera_width), height=int(p.camera_height),
                                  fov_y_deg=p.camera_fov_deg, near_m=0.05, far_m=2.0)

    def _plan(self, scene: Scene, index: int, reference: np.ndarray) -> GraspPlan:
        """Park the arm, capture, sample; choose the best grasp the arm reaches and put the hand at its retreat pose."""
        robot, bunch = scene.robot, self.bunch
        robot.reset(np.array(PARK_POSITION_M), robot.width_target_m, orientation=DOWNWARD_ORIENTATION)
        plan = plan_grasp(self._camera(scene), bunch.berries[index].body_id, bunch.obstacle_body_ids(), reference,
                          self.sampler, self._rng, roi_radius_m=self.pipeline.roi_radius_m)
        for grasp in plan.grasps:
            for quat in hand_orientations(grasp):
                retreat = grasp.center_m - grasp.approach * self.pipeline.retreat_distance_m
                if self._reachable(scene, grasp.center_m, quat) and self._reachable(scene, retreat, quat):
                    plan.chosen, plan.orientation = grasp, quat
                    robot.reset(retreat, grasp.opening_m, orientation=quat)
                    return plan
            plan.rejected_unreachable += 1
        robot.reset(np.array(PARK_POSITION_M), robot.width_target_m, orientation=DOWNWARD_ORIENTATION)
        return plan

    @staticmethod
    def _reachable(scene: Scene, position: np.ndarray, quat: tuple[float, float, float, float]) -> bool:
        robot = scene.robot
        # The reset solves inside the joint limits (vt_gym.sim.kinematics clips every step): a pose outside them
        # shows as a position or orientation error.
        robot.reset(position, robot.width_target_m, orientation=quat)
        error = float(np.linalg.norm(robot.ee_position_m() - position))
        return error < IK_TOLERANCE_M and robot.reset_residual[1] < IK_TOLERANCE_RAD

    def _approach_step_m(self) -> float:
        return self.pipeline.approach_speed_m_s * self.control_dt

    # ------------------------------------------------------------------ stepping
    def command(self, scene: Scene, command: Command) -> tuple[Command, bool]:
        """Phase approach: a straight line to the pre-grasp, gripper unchanged, whatever the policy commanded."""
        if self.phase != "approach":
            return command, False
        goal = self.plans[-1].chosen.center_m
        delta = goal - scene.robot.ee_target_m
        dist = float(np.linalg.norm(delta))
        step_m = self._approach_step_m()
        move = delta / dist * min(dist, step_m) if dist > 1e-12 else np.zeros(3)
        self._approach_dist = dist
        dx, dy, dz = (move / self.max_ee_step_m).tolist()
        return (dx, dy, dz, 0.0), True

    def _advance(self, scene: Scene, time_s: float, outcome: str, events: list[dict[str, Any]]) -> str:
        """Approach -> manipulate once the hand has arrived; release and plan the next berry once one is picked."""
        if outcome:
            return outcome
        if self.phase == "approach":
            self._approach_steps += 1
            arrived = np.linalg.norm(scene.robot.ee_position_m() - self.plans[-1].chosen.center_m)
            if self._approach_dist < 1e-12 and arrived < ARRIVAL_TOLERANCE_M:
                self._settled += 1
            if self._settled >= ARRIVAL_STEPS or self._approach_steps >= self._approach_limit:
                self.phase = "manipulate"
                events.append(self._start_subtask(scene, self._next, time_s))
                self._next += 1
        elif self.phase == "manipulate" and self.bunch.target_carried():
            events.append(self._end_subtask("success", time_s))
            if self._next >= len(self.subtasks):
                return "success"
            self.phase = "release"
            self.bunch.release_target()
            self._plan_next(scene)
        return "failed" if self.pipeline_failure else ""

    def _subtask_extras(self) -> dict[str, Any]:
        """What the bunch measured of the berry and the grasp that was used."""
        plan, target = self.plans[-1], self.bunch.target
        grasp = plan.chosen
        return {
            "berry": self.bunch.target_index,
            "peak_compression_strain": target.peak_compression_strain,
            "peak_stem_tension_n": target.peak_stem_tension_n,
            "peak_squeeze_force_n": target.peak_squeeze_force_n,
            "grasp_score": None if grasp is None else grasp.score,
            "grasp_angle_deg": None if grasp is None else grasp.angle_to_deg(plan.reference_approach),
        }

    # ------------------------------------------------------------------ info
    def info(self, scene: Scene, status: ObjectStatus) -> dict[str, Any]:
        info = super().info(scene, status)
        plan = self.plans[-1] if self.plans else None
        chosen = plan.chosen if plan is not None else None
        info.update({
            "success": self.termination_cause == "success",
            "motion_direction": tuple(float(v) for v in self.bunch.pull_direction()),
            "target_index": int(status.extra.get("target_index", -1)),
            "pipeline_failure": self.pipeline_failure,
            "grasp": None if chosen is None else {
                "center_m": chosen.center_m.tolist(), "approach": chosen.approach.tolist(),
                "closing_axis": chosen.closing_axis.tolist(), "opening_m": chosen.opening_m, "score": chosen.score,
                "candidates": len(plan.grasps),
            },
        })
        return info

