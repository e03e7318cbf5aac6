"""``vt_gym/PickGrapeFromBunch-v0``: the paper's integrated pipeline (Sec. III-C, IV-B) as a Task with phases.

One episode picks ``n_targets`` berries (default three), one subtask each. Every move of the hand is an env step
through the physics (frames, the episode's clock and time limit; the task replaces the policy's command,
``info["action_overridden"]``) except the paper's own algorithm, which the policy runs in phase manipulate:

1. **plan** (within one control step, the hand parked out of the camera's view): choose the target: of the front-row
   berries still on the bunch, the one nearest the gripper's side (smallest coordinate along the reference
   approach), ties broken by row order; capture RGB-D with the scene camera (TinyRenderer), back-project to a world
   point cloud, crop the region of interest around the target's segment (vt_gym.grasping.pipeline); sample antipodal
   grasps within ``cone_half_angle_deg`` of the reference approach (the bunch's inward horizontal), rejecting any
   whose DIGIT fingers would contain a point of a neighbour, a pedicel or the rachis; take the best scored grasp whose
   pre-grasp and retreat poses the arm reaches within the Panda's joint limits (either of the two symmetric hand
   rotations; IK probes, the hand stays parked) and whose transit the arm's differential IK follows from the park pose
   (checked on the kinematic twin: both ends can be reachable while the path between them meets a joint limit);
2. **transit**: from the park pose down in front of the bunch (``transit_clearance_m`` beyond the retreat pose) and in
   to the retreat pose ``retreat_distance_m`` back along the approach, at ``transit_speed_m_s``, the hand turning from
   the park orientation to the grasp's on the way, gripper opening to the grasp's opening (vt_gym.environment.transit);
3. **approach**: a straight line to the pre-grasp at ``approach_speed_m_s``;
4. **manipulate**: the policy acts. The subtask starts here (``subtask_start`` event; ``info["motion_direction"]`` is
   the pull, horizontal away from the bunch): the paper's controller restarts on it and closes, detects touch and
   slips, tightens and pulls until the pedicel lets go. Once the target is detached and held ``success_distance_m``
   away, the subtask succeeds (its duration is the manipulation algorithm's, as the paper's 112 s per berry);
5. **carry**: the held berry to above the basket (``basket_distance_m`` in front of the bunch, ``basket_drop_m``
   below it);
6. **release**: the berry is taken out of the world as the gripper opens (its fall into the basket is not
   simulated);
7. **park**: back to the park pose, then the next berry's plan. After the last berry's release the episode succeeds.

Each subtask's record carries the time of its transit (park, plan, transit), approach and carry + release
(``transit_s``, ``approach_s``, ``carry_release_s``), reported apart from the manipulation. The rachis, its lateral
and the pedicels collide with the hand (vt_gym.sim.bunch). The episode ends early on damage of any berry (target or
neighbour), a drop, an unstable simulation, a move the arm cannot make (``info["pipeline_failure"]`` names it), or
when no reachable collision-free grasp is left.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from vt_gym.environment.grasp_events import SubtaskRecord
from vt_gym.environment.task import Command, Task, TaskCommand
from vt_gym.environment.transit import Transit, Waypoint, commanded_poses
from vt_gym.grasping.pipeline import GraspPlan, hand_orientations, plan_grasp
from vt_gym.grasping.sampler import AntipodalSphereSampler, Grasp, GraspSampler
from vt_gym.sim.bunch import GrapeBunch
from vt_gym.sim.camera import DepthCamera
from vt_gym.sim.objects_base import ObjectStatus
from vt_gym.sim.robot import DOWNWARD_ORIENTATION, MAX_WIDTH_M
from vt_gym.sim.scene import Scene
from vt_gym.specs.task_motion import MOTION_DIRECTION_KEY, TaskMotion
from vt_gym.specs.task_spec import PipelineSpec, TaskSpec

IK_TOLERANCE_M = 0.001  # a pose counts as reachable if IK puts the gel midpoint within 1 mm of it ...
IK_TOLERANCE_RAD = math.radians(0.5)  # ... and the hand within 0.5 deg of its orientation
ARRIVAL_TOLERANCE_M = 0.0005  # the approach ends when the hand is within 0.5 mm of the pre-grasp for 3 steps ...
ARRIVAL_STEPS = 3
MAX_ARRIVAL_STEPS = 120  # ... or after at most 2 s of waiting at 60 Hz
PARK_POSITION_M = (-0.25, 0.0, 0.48)  # hand behind and above the bunch, out of the camera's view, in the workspace
RELEASE_OPENING_M = 0.01  # the gripper opens this much to let the berry go (at its full speed: 0.2 s)
BASKET_HALF_EXTENTS_M = (0.05, 0.05, 0.02)  # a 10 x 10 cm tray ...
BASKET_BELOW_RELEASE_M = 0.05  # ... whose top lies 5 cm below the release point, clear of the fingers


class PickFromBunchTask(Task):
    """Pick consecutive berries from a bunch through the camera + grasp-sampler pipeline; see the module docstring.

    Added ``info`` keys: ``motion_direction`` (the pull for the current berry), ``target_index`` (the berry of the
    bunch), ``pipeline_failure``, ``grasp`` (the chosen grasp of the current berry).
    """

    phase_names = ("plan", "transit", "approach", "manipulate", "carry", "release", "park")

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
        self._has_bunch = False  # the scene's object is the task's bunch from the first reset on

    @property
    def motion(self) -> TaskMotion:
        """The pull of the current berry, horizontal away from the bunch (the spec's ``[motion]`` before the first
        episode has a bunch)."""
        motion = super().motion
        if not self._has_bunch:
            return motion
        return dataclasses.replace(motion, direction=self._pull_direction())

    def _pull_direction(self) -> tuple[float, float, float]:
        x, y, z = (float(v) for v in self.bunch.pull_direction())
        return (x, y, z)

    # ------------------------------------------------------------------ episode
    def initialize_episode(self, scene: Scene, rng: np.random.Generator) -> list[dict[str, Any]]:
        self._rng = rng
        self.bunch: GrapeBunch = scene.object  # type: ignore[assignment]
        self._has_bunch = True
        n = int(self.bunch.n_targets)
        self.subtasks = [SubtaskRecord(i, f"berry {i + 1}") for i in range(n)]
        self._begin_episode_state()
        self.plans = []
        self.pipeline_failure = ""
        self._next = 0  # the next subtask to start
        self._transit: Transit | None = None
        self._phase_steps = {"transit": 0, "approach": 0, "carry_release": 0}
        self._basket_point_m = self._add_basket(scene)
        # Open, whatever the last episode left (an episode depends on its seed alone)
        scene.robot.reset(np.array(PARK_POSITION_M), MAX_WIDTH_M, orientation=DOWNWARD_ORIENTATION)
        self._plan_next(scene)
        scene.start_episode()
        return []

    def _add_basket(self, scene: Scene) -> np.ndarray:
        """The basket (drawn only, vt_gym.sim.bunch) in front of the bunch; returns the release point above it."""
        p, bunch = self.pipeline, self.bunch
        point = bunch.position_m + bunch.front_direction * p.basket_distance_m - np.array([0.0, 0.0, p.basket_drop_m])
        centre = point - np.array([0.0, 0.0, BASKET_BELOW_RELEASE_M + BASKET_HALF_EXTENTS_M[2]])
        bunch.add_basket(centre, BASKET_HALF_EXTENTS_M)
        return point

    def _plan_next(self, scene: Scene) -> None:
        """Phase plan (the hand parked): the next berry's grasp; then the transit to its retreat pose (or the end)."""
        self.phase = "plan"
        bunch = self.bunch
        order = self._picking_order()
        if not order:
            self.pipeline_failure = "no berry left on the bunch"
            return
        for index in order:
            bunch.begin_target(index)
            plan = self._plan(scene, index, -bunch.front_direction)
            self.plans.append(plan)
            if plan.chosen is not None:
                self._start_transit(scene, plan)
                return
        self.pipeline_failure = f"no reachable collision-free grasp on any of the berries {order}"

    def _picking_order(self) -> list[int]:
        """The berries still on the bunch, nearest the gripper's side first (ties: row order)."""
        bunch = self.bunch
        reference = -bunch.front_direction
        return sorted(bunch.attached_indices(), key=lambda i: (float(bunch.berries[i].grasp_point() @ reference), i))

    def _start_transit(self, scene: Scene, plan: GraspPlan) -> None:
        grasp = plan.chosen
        assert grasp is not None and plan.orientation is not None
        self._move("transit", scene, self._transit_waypoints(grasp, plan.orientation))
        scene.robot.set_width_target(float(grasp.opening_m))

    def _transit_waypoints(self, grasp: Grasp, orientation: Sequence[float]) -> list[Waypoint]:
        """Down in front of the bunch, then in to the retreat pose, in the grasp's hand orientation."""
        retreat = self._retreat_m(grasp)
        in_front = retreat + self.bunch.front_direction * self.pipeline.transit_clearance_m
        quat = tuple(float(v) for v in orientation)
        return [Waypoint(in_front, quat), Waypoint(retreat, quat)]  # type: ignore[arg-type]

    def _retreat_m(self, grasp: Grasp) -> np.ndarray:
        """The retreat pose, ``retreat_distance_m`` back from the pre-grasp along the approach."""
        return grasp.center_m - grasp.approach * self.pipeline.retreat_distance_m

    def _transit_step_m(self) -> float:
        return self.pipeline.transit_speed_m_s * self.control_dt

    def _move(self, phase: str, scene: Scene, waypoints: list[Waypoint]) -> None:
        robot = scene.robot
        self.phase = phase
        self._transit = Transit(robot.ee_target_m, robot.orientation, waypoints,
                                self._transit_step_m(), phase)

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
        """Capture and sample from the park pose; take the best grasp the arm reaches (IK probes), hand kept parked."""
        robot, bunch = scene.robot, self.bunch
        park, width = np.array(PARK_POSITION_M), robot.width_target_m
        plan = plan_grasp(self._camera(scene), bunch.berries[index].body_id, bunch.obstacle_body_ids(), reference,
                          self.sampler, self._rng, roi_radius_m=self.pipeline.roi_radius_m)

        def reachable(position: np.ndarray, quat: tuple[float, float, float, float]) -> bool:
            return robot.reachable(position, quat, IK_TOLERANCE_M, IK_TOLERANCE_RAD)

        def transit_followed(grasp: Grasp, quat: tuple[float, float, float, float]) -> bool:
            # From the park pose, as the transit will start: a path can pass a joint limit between two reachable ends.
            robot.reset(park, width, orientation=DOWNWARD_ORIENTATION)
            return robot.follows(commanded_poses(robot.ee_target_m, robot.orientation,
                                                 self._transit_waypoints(grasp, quat), self._transit_step_m()))

        try:
            for grasp in plan.grasps:
                for quat in hand_orientations(grasp):
                    if (reachable(grasp.center_m, quat) and reachable(self._retreat_m(grasp), quat)
                            and transit_followed(grasp, quat)):
                        plan.chosen, plan.orientation = grasp, quat
                        return plan
                plan.rejected_unreachable += 1
            return plan
        finally:  # the probes moved the arm: back where it waits, at rest (it was, parked)
            robot.reset(park, width, orientation=DOWNWARD_ORIENTATION)

    def _approach_step_m(self) -> float:
        return self.pipeline.approach_speed_m_s * self.control_dt

    # ------------------------------------------------------------------ stepping
    def command(self, scene: Scene, command: Command) -> TaskCommand:
        """Every phase but manipulate replaces the policy's command: the transit's move (and turn), the approach's
        straight line to the pre-grasp, the release's opening."""
        robot = scene.robot
        if self.phase in ("transit", "carry", "park") and self._transit is not None:
            move, orientation = self._transit.step(robot.ee_target_m)
            return TaskCommand(self._ee_command(move), True, orientation)
        if self.phase == "release":
            return TaskCommand((0.0, 0.0, 0.0, 1.0), True)
        if self.phase != "approach":
            return TaskCommand(command)
        goal = self.plans[-1].chosen.center_m
        delta = goal - robot.ee_target_m
        dist = float(np.linalg.norm(delta))
        step_m = self._approach_step_m()
        move = delta / dist * min(dist, step_m) if dist > 1e-12 else np.zeros(3)
        self._approach_dist = dist
        return TaskCommand(self._ee_command(move), True)

    def _ee_command(self, move_m: np.ndarray) -> Command:
        """A move of the end-effector target (m) as an action, gripper target unchanged."""
        dx, dy, dz = (move_m / self.max_ee_step_m).tolist()
        return (dx, dy, dz, 0.0)

    def _advance(self, scene: Scene, time_s: float, outcome: str, events: list[dict[str, Any]]) -> str:
        """The phase changes of this step (module docstring); returns why the episode ends ('' if it goes on)."""
        if outcome:
            return outcome
        robot = scene.robot
        for name, phases in (("transit", ("park", "plan", "transit")), ("approach", ("approach",)),
                             ("carry_release", ("carry", "release"))):
            self._phase_steps[name] += self.phase in phases
        if self.phase in ("transit", "carry", "park"):
            transit = self._transit
            assert transit is not None
            if transit.done(robot.ee_position_m(), robot.ee_target_m):
                self._transit = None
                if self.phase == "transit":
                    self.phase = "approach"
                    self._approach_steps, self._settled, self._approach_dist = 0, 0, math.inf
                    self._approach_limit = (int(math.ceil(self.pipeline.retreat_distance_m / self._approach_step_m()))
                                            + MAX_ARRIVAL_STEPS)
                elif self.phase == "carry":
                    # Let go over the basket: the berry leaves the world as the fingers start to open (its fall into
                    # the basket is not simulated; a detached berry out of the fingers would count as dropped).
                    self.bunch.release_target()
                    if self._next >= len(self.subtasks):  # the last berry is in the basket
                        self._record_phase_time("carry_release", self.subtasks[-1])
                        return "success"
                    # The scene always has a target body: the next berry's (planned once the hand is parked).
                    order = self._picking_order()
                    if not order:
                        self.pipeline_failure = "no berry left on the bunch"
                        return "failed"
                    self.bunch.begin_target(order[0])
                    self.phase, self._release_width_m = "release", robot.width_target_m
                else:
                    self._plan_next(scene)
            elif transit.timed_out:
                self.pipeline_failure = (f"the hand did not reach the end of its {transit.label} move in "
                                         f"{transit.steps} steps (out of the arm's reach or blocked)")
        elif self.phase == "approach":
            self._approach_steps += 1
            arrived = np.linalg.norm(robot.ee_position_m() - self.plans[-1].chosen.center_m)
            if self._approach_dist < 1e-12 and arrived < ARRIVAL_TOLERANCE_M:
                self._settled += 1
            if self._settled >= ARRIVAL_STEPS or self._approach_steps >= self._approach_limit:
                self.phase = "manipulate"
                events.append(self._start_subtask(scene, self._next, time_s))
                self._record_phase_time("transit")
                self._record_phase_time("approach")
                self._next += 1
        elif self.phase == "manipulate" and self.bunch.target_carried():
            events.append(self._end_subtask("success", time_s))
            self._move("carry", scene, [Waypoint(self._basket_point_m, tuple(robot.orientation))])  # type: ignore[arg-type]
        elif self.phase == "release":
            if robot.width_target_m >= self._release_width_m + RELEASE_OPENING_M:
                self._record_phase_time("carry_release", self.subtasks[self._next - 1])
                self._move("park", scene, [Waypoint(np.array(PARK_POSITION_M), DOWNWARD_ORIENTATION)])
        return "failed" if self.pipeline_failure else ""

    def _record_phase_time(self, name: str, record: SubtaskRecord | None = None) -> None:
        """Put the simulated time spent in a group of phases into the subtask's record (and start it again)."""
        target = record if record is not None else self.current
        assert target is not None
        target.extra[f"{name}_s"] = self._phase_steps[name] * self.control_dt
        self._phase_steps[name] = 0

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
            MOTION_DIRECTION_KEY: self._pull_direction(),
            "target_index": int(status.extra.get("target_index", -1)),
            "pipeline_failure": self.pipeline_failure,
            "grasp": None if chosen is None else {
                "center_m": chosen.center_m.tolist(), "approach": chosen.approach.tolist(),
                "closing_axis": chosen.closing_axis.tolist(), "opening_m": chosen.opening_m, "score": chosen.score,
                "candidates": len(plan.grasps),
            },
        })
        return info

