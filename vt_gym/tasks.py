"""Task specs: one TOML file per registered env id in envs/, loaded into frozen dataclasses.

The spec file is the single source of truth for every physical parameter of a task. ``gym.make(id, **kwargs)``
overrides any of them by a flat name (see ``override_names``); an unknown name raises an error that lists them.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from vt_gym.assets import data_root
from vt_gym.params import build_dataclass, check_range
from vt_gym.sim.robot import RobotParams
from vt_gym.sim.world import PhysicsConfig

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

KINDS = ("unplug", "lift", "detach", "pick_from_bunch")
CONTROL_RATE_TOLERANCE = 1e-9


@dataclass(frozen=True)
class MotionSpec:
    """The manipulation motion of state 4 of the paper's algorithm: direction (world, unit), speed."""

    direction: tuple[float, float, float] = (0.0, 0.0, 1.0)
    speed_m_s: float = 0.005
    reverse_on_slip: bool = True

    def __post_init__(self) -> None:
        d = tuple(float(v) for v in self.direction)
        norm = math.sqrt(sum(v * v for v in d))
        if len(d) != 3 or not math.isfinite(norm) or norm < 1e-9:
            raise ValueError(f"motion_direction must be a non-zero 3-vector, got {self.direction!r}")
        object.__setattr__(self, "direction", tuple(v / norm for v in d))
        check_range("motion_speed_m_s", self.speed_m_s, 0.0, 0.1, low_open=True)


@dataclass(frozen=True)
class GraspSpec:
    """Pre-grasp pose where each episode starts.

    pregrasp_width_m: gripper opening (gel to gel).
    pregrasp_jitter_m: each reset offsets the hand from the object's grasp point by a uniform draw in
        [-jitter, jitter] along world x and z (not along the closing axis y) from the env's np_random, the
        run-to-run variation of a real pre-grasp pose
        (the paper repeats each task 3 times from a pre-grasping pose; 1 mm is a careful placement).
    """

    pregrasp_width_m: float = 0.03
    pregrasp_jitter_m: float = 0.001

    def __post_init__(self) -> None:
        check_range("pregrasp_width_m", self.pregrasp_width_m, 0.001, 0.08)
        check_range("pregrasp_jitter_m", self.pregrasp_jitter_m, 0.0, 0.005)


@dataclass(frozen=True)
class RewardSpec:
    """Reward for learned policies (the rule-based baseline ignores it).

    Per step: progress_gain_per_m * object displacement along the motion direction this step, minus
    time_penalty_per_s * control_dt. At the end: success_bonus on success; damage_penalty on damage, drop_penalty on
    a drop (both subtracted); and compression_penalty_per_pct * % compression beyond the gripper width at first
    contact, so a policy that squeezes harder than it needs to pays for it.
    """

    progress_gain_per_m: float = 100.0
    time_penalty_per_s: float = 0.1
    success_bonus: float = 10.0
    damage_penalty: float = 10.0
    drop_penalty: float = 5.0
    compression_penalty_per_pct: float = 0.05


@dataclass(frozen=True)
class PipelineSpec:
    """The grasping pipeline of the paper's Sec. III-C (kind "pick_from_bunch"): camera, region of interest, sampler.

    camera_distance_m, camera_elevation_deg, camera_azimuth_deg: a fixed RGB-D camera looking at the bunch from this
        distance, this far above the horizontal and turned this far about world z from the bunch's front direction
        (out of the gripper's approach corridor, as a scene camera beside the robot).
    camera_fov_deg, camera_width, camera_height: pinhole intrinsics (PyBullet TinyRenderer).
    roi_radius_m: the region of interest, a ball around the target berry's segment (the paper's user-cropped cloud).
    cone_half_angle_deg: sampled approach directions lie within this angle of the reference (the bunch's inward
        horizontal, paper: "close but not exactly the reference one").
    grasp_candidates: grasps the sampler proposes per berry; grasp_clearance_m: free space each side between gel and
        berry at the pre-grasp opening; grasp_min_clearance_m: fingers closer than this to a point of a neighbour are
        rejected (the camera sees only the near side of the neighbours); grasp_clearance_cap_m: clearance up to this
        adds to a grasp's score (score = cos(angle to the reference) + 20 per m of clearance).
    retreat_distance_m, approach_speed_m_s: the gripper is placed this far back along the approach and moves in on a
        straight line at this speed (simulated), so a pre-grasp is reached through free space.
    """

    camera_distance_m: float = 0.35
    camera_elevation_deg: float = 30.0
    camera_azimuth_deg: float = 35.0
    camera_fov_deg: float = 40.0
    camera_width: int = 320
    camera_height: int = 240
    roi_radius_m: float = 0.04
    cone_half_angle_deg: float = 20.0
    grasp_candidates: int = 128
    grasp_clearance_m: float = 0.004
    grasp_min_clearance_m: float = 0.003
    grasp_clearance_cap_m: float = 0.02
    retreat_distance_m: float = 0.06
    approach_speed_m_s: float = 0.05

    def __post_init__(self) -> None:
        check_range("camera_distance_m", self.camera_distance_m, 0.1, 2.0)
        check_range("camera_elevation_deg", self.camera_elevation_deg, -60.0, 80.0)
        check_range("camera_azimuth_deg", self.camera_azimuth_deg, -90.0, 90.0)
        check_range("camera_fov_deg", self.camera_fov_deg, 10.0, 120.0)
        for name in ("camera_width", "camera_height"):
            value = getattr(self, name)
            if isinstance(value, bool) or int(value) != value or not 32 <= value <= 2048:
                raise ValueError(f"{name} must be an integer in [32, 2048] px, got {value!r}")
        check_range("roi_radius_m", self.roi_radius_m, 0.01, 0.2)
        check_range("cone_half_angle_deg", self.cone_half_angle_deg, 0.0, 90.0, low_open=True)
        if isinstance(self.grasp_candidates, bool) or int(self.grasp_candidates) != self.grasp_candidates \
                or not 1 <= self.grasp_candidates <= 10000:
            raise ValueError(f"grasp_candidates must be an integer in [1, 10000], got {self.grasp_candidates!r}")
        check_range("grasp_clearance_m", self.grasp_clearance_m, 0.0, 0.02)
        check_range("grasp_min_clearance_m", self.grasp_min_clearance_m, 0.0, 0.02)
        check_range("grasp_clearance_cap_m", self.grasp_clearance_cap_m, 0.0, 0.05)
        check_range("retreat_distance_m", self.retreat_distance_m, 0.02, 0.2)
        check_range("approach_speed_m_s", self.approach_speed_m_s, 0.001, 0.1)


@dataclass(frozen=True)
class TaskSpec:
    id: str
    kind: str
    description: str
    max_episode_steps: int
    physics: PhysicsConfig
    motion: MotionSpec
    grasp: GraspSpec
    reward: RewardSpec
    robot: RobotParams
    object_type: str
    object_params: dict[str, Any]
    tactile: dict[str, Any] = field(default_factory=dict)
    source: str = ""
    pipeline: PipelineSpec | None = None  # only for kind "pick_from_bunch"

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"kind must be one of {KINDS}, got {self.kind!r}")
        if self.object_type not in object_types():
            raise ValueError(f"object type must be one of {sorted(object_types())}, got {self.object_type!r}")
        if (self.kind == "pick_from_bunch") != (self.pipeline is not None):
            raise ValueError("a [pipeline] table is required for kind 'pick_from_bunch' and allowed only there")

    # Attributes the rule-based controller reads (env.unwrapped.task.*).
    @property
    def motion_direction(self) -> tuple[float, float, float]:
        return self.motion.direction

    @property
    def motion_speed_m_s(self) -> float:
        return self.motion.speed_m_s

    @property
    def reverse_on_slip(self) -> bool:
        return self.motion.reverse_on_slip

    @property
    def control_dt(self) -> float:
        return self.physics.time_step_s * self.physics.substeps

    def make_object(self):  # -> SceneObject
        return object_types()[self.object_type](**self.object_params)

    def with_overrides(self, **overrides: Any) -> TaskSpec:
        """A copy with parameters replaced by their flat names; raises on an unknown name."""
        if not overrides:
            return self
        groups: dict[str, dict[str, Any]] = {
            "physics": {},
            "motion": {},
            "grasp": {},
            "reward": {},
            "robot": {},
            "object": {},
            "tactile": {},
            "pipeline": {},
        }
        names = self.override_names()
        for key, value in overrides.items():
            if key not in names:
                raise TypeError(f"unknown parameter {key!r} for {self.id}; allowed: {sorted(names)}")
            group, field_name = names[key]
            groups[group][field_name] = value
        spec = dataclasses.replace(
            self,
            physics=dataclasses.replace(self.physics, **groups["physics"]),
            motion=dataclasses.replace(self.motion, **groups["motion"]),
            grasp=dataclasses.replace(self.grasp, **groups["grasp"]),
            reward=dataclasses.replace(self.reward, **groups["reward"]),
            robot=dataclasses.replace(self.robot, **groups["robot"]),
            object_params={**self.object_params, **groups["object"]},
            tactile={**self.tactile, **groups["tactile"]},
            pipeline=None if self.pipeline is None else dataclasses.replace(self.pipeline, **groups["pipeline"]),
        )
        spec.make_object()  # validates the object's parameters now, not at the first reset
        return spec

    def override_names(self) -> dict[str, tuple[str, str]]:
        """Flat kwarg name -> (group, field). Object and tactile names follow from the object type and sensor."""
        names: dict[str, tuple[str, str]] = {}
        for f in dataclasses.fields(PhysicsConfig):
            names[f.name] = ("physics", f.name)
        for f in dataclasses.fields(MotionSpec):
            names[f"motion_{f.name}" if not f.name.startswith("reverse") else f.name] = ("motion", f.name)
        for f in dataclasses.fields(GraspSpec):
            names[f.name] = ("grasp", f.name)
        for f in dataclasses.fields(RewardSpec):
            names[f"reward_{f.name}"] = ("reward", f.name)
        for f in dataclasses.fields(RobotParams):
            names[f.name] = ("robot", f.name)
        for name in _object_param_names(self.object_type):
            names[name] = ("object", name)
        for name in tactile_param_names():
            names[f"tactile_{name}"] = ("tactile", name)
        if self.pipeline is not None:
            for f in dataclasses.fields(PipelineSpec):
                names[f.name] = ("pipeline", f.name)
        return names


def object_types() -> dict[str, type]:
    """Object type name in a spec -> class. Imported lazily so rigid tasks never load the FEM code."""
    from vt_gym.sim.rigid_objects import Connector, Egg, Glass

    types: dict[str, type] = {"connector": Connector, "egg": Egg, "glass": Glass}
    try:
        from vt_gym.sim.bunch import GrapeBunch
        from vt_gym.sim.fruit import SoftFruit

        types["soft_fruit"] = SoftFruit
        types["grape_bunch"] = GrapeBunch
    except ImportError:  # pragma: no cover - soft fruits not installed in this build
        pass
    return types


def _object_param_names(object_type: str) -> list[str]:
    from vt_gym.sim import rigid_objects

    params_cls = {
        "connector": rigid_objects.ConnectorParams,
        "egg": rigid_objects.EggParams,
        "glass": rigid_objects.GlassParams,
    }.get(object_type)
    if params_cls is not None:
        return [f.name for f in dataclasses.fields(params_cls)]
    cls = object_types()[object_type]
    return list(getattr(cls, "PARAMETER_NAMES", ()))


def tactile_param_names() -> list[str]:
    """``width``, ``height``, ``enabled`` and every field of the DIGIT optics/geometry config."""
    from vt_gym.tactile import DigitConfig

    return ["width", "height", "enabled", *(f.name for f in dataclasses.fields(DigitConfig))]


def load_task(name_or_path: str | Path) -> TaskSpec:
    """Load ``envs/<name>.toml`` (or a path to a spec file) into a validated TaskSpec."""
    path = Path(name_or_path)
    if not path.suffix:
        path = data_root("envs") / f"{name_or_path}.toml"
    if not path.is_file():
        available = sorted(p.stem for p in data_root("envs").glob("*.toml"))
        raise FileNotFoundError(f"task spec {path} not found; available tasks: {available}")
    raw = tomllib.loads(path.read_text())
    try:
        obj = dict(raw["object"])
        object_type = obj.pop("type")
        spec = TaskSpec(
            id=raw["id"],
            kind=raw["kind"],
            description=raw.get("description", ""),
            max_episode_steps=int(raw["max_episode_steps"]),
            physics=build_dataclass(PhysicsConfig, raw.get("physics", {}), "physics"),
            motion=build_dataclass(MotionSpec, _tuples(raw.get("motion", {})), "motion"),
            grasp=build_dataclass(GraspSpec, raw.get("grasp", {}), "grasp"),
            reward=build_dataclass(RewardSpec, raw.get("reward", {}), "reward"),
            robot=build_dataclass(RobotParams, _tuples(raw.get("robot", {})), "robot"),
            object_type=object_type,
            object_params=obj,
            tactile=dict(raw.get("tactile", {})),
            source=str(path),
            pipeline=build_dataclass(PipelineSpec, raw["pipeline"], "pipeline") if "pipeline" in raw else None,
        )
    except KeyError as missing:
        raise ValueError(f"task spec {path} lacks the required key {missing}") from None
    spec.make_object()
    return spec


def _tuples(table: dict[str, Any]) -> dict[str, Any]:
    return {k: tuple(v) if isinstance(v, list) else v for k, v in table.items()}


def task_files() -> list[Path]:
    return sorted(data_root("envs").glob("*.toml"))
