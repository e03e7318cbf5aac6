"""Every parameter a user can set is validated where it is given (vt_gym.validation.params): gym.make kwargs of every
env id, the task specs, and the paper controller. A bad value raises an error naming the parameter as typed and what is
allowed; the ends of every allowed range are accepted."""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import pytest

import vt_gym
from vt_gym.policies.paper_controller import ControllerParams, PaperController, load_defaults
from vt_gym.sim.bunch import GrapeBunchParams
from vt_gym.sim.fruits import SoftFruitParams
from vt_gym.sim.rigid import ConnectorParams, EggParams, GlassParams
from vt_gym.specs.task_spec import GROUPS, PipelineSpec, TaskSpec, load_task, task_files
from vt_gym.tactile.config import DigitConfig, TactileSpec
from vt_gym.validation.params import Boolean, Choice, Constraint, Integer, Number, Params, Text, Vector, Vectors

# Where the parameters of each group and object type are declared (a bunch passes its FEM keys on to its berries).
GROUP_CLASSES: dict[str, tuple[type[Params], ...]] = {
    **{group: (cls,) for group, cls in GROUPS.items()},
    "pipeline": (PipelineSpec,),
    "tactile": (TactileSpec, DigitConfig),
}
OBJECT_CLASSES: dict[str, tuple[type[Params], ...]] = {
    "connector": (ConnectorParams,),
    "egg": (EggParams,),
    "glass": (GlassParams,),
    "soft_fruit": (SoftFruitParams,),
    "grape_bunch": (GrapeBunchParams, SoftFruitParams),
}
# Range ends that are valid alone but clash with another parameter's shipped value: that one moves with them.
COMPANIONS: dict[str, dict[str, Any]] = {
    "n_front": {"n_targets": 1},  # n_targets <= n_front
    "n_targets": {"n_front": 6},
    "tactile_sensing_width_m": {"tactile_gel_smoothing_sigma_m": 0.0},  # sigma <= sensing_width_m / 4
    "width_m": {"ridge_height_m": 0.0},  # ridges thinner than half the plug
    "grip_pole_rings": {"mesh_turn_deg": 0.0},  # the rings are around the mesh's own closing axis
    "mesh_turn_deg": {"grip_pole_rings": False},  # (the detach tasks ring their meshes)
    "semi_axes_m": {"grip_pole_rings": False},  # a fruit over ~16 cm across rings into slivers (a 0.5 mm drop)
}
# A range end no shipped task can take: bruise_strain must stay below burst_strain, whose range ends at the same 0.9.
UNREACHABLE_ENDS = {("bruise_strain", "high")}


def _task_name(env_id: str) -> str:
    return gym.spec(env_id).kwargs["task"]


SPECS: dict[str, TaskSpec] = {env_id: load_task(_task_name(env_id)) for env_id in vt_gym.ENV_IDS}
CASES = [(env_id, name) for env_id, spec in SPECS.items() for name in spec.override_names()]


def _constraint(spec: TaskSpec, name: str) -> Constraint:
    group, field_name = spec.override_names()[name]
    classes = OBJECT_CLASSES[spec.object_type] if group == "object" else GROUP_CLASSES[group]
    for cls in classes:
        if field_name in cls.constraints():
            return cls.constraints()[field_name]
    raise AssertionError(f"{name} ({group}.{field_name}) declares no constraint")


def _bad_values(constraint: Constraint) -> list[Any]:
    """Values the constraint must refuse: the kinds of mistake a new user makes."""
    if isinstance(constraint, Number):
        bad: list[Any] = [math.nan, "1", *([] if constraint.allow_inf else [math.inf])]
        if math.isfinite(constraint.low):
            bad.append(constraint.low if constraint.low_open else constraint.low - 1.0)
        if math.isfinite(constraint.high):
            bad.append(constraint.high + 1.0)
        return bad
    if isinstance(constraint, Integer):
        return [constraint.low + 0.5, True, math.nan, constraint.low - 1]
    if isinstance(constraint, Boolean):
        return ["yes", 1]
    if isinstance(constraint, Choice):
        return ["no_such_option", 3]
    if isinstance(constraint, Vector):
        length = constraint.length or 1
        return [(0.0,) * (length + 1) if constraint.length else (), (math.nan,) * length, "abc"]
    if isinstance(constraint, Vectors):
        return [(), ((0.5,) * (constraint.length + 1),) * 3]
    if isinstance(constraint, Text):
        return [5]
    raise AssertionError(f"no bad values for {constraint}")


def _range_ends(constraint: Constraint) -> dict[str, Any]:
    """The extreme values the constraint must accept, by end."""
    if isinstance(constraint, Number):
        ends: dict[str, Any] = {}
        if math.isfinite(constraint.low):
            ends["low"] = math.nextafter(constraint.low, math.inf) if constraint.low_open else constraint.low
        if math.isfinite(constraint.high):
            ends["high"] = constraint.high
        if constraint.allow_inf:
            ends["inf (no bound)"] = math.inf
        return ends
    if isinstance(constraint, Integer):
        ends = {"low": constraint.low}
        if constraint.whole_floats:
            ends["low as a whole float"] = float(constraint.low)
        if math.isfinite(constraint.high):
            ends["high"] = int(constraint.high)
        return ends
    if isinstance(constraint, Boolean):
        return {"true": True, "false": False}
    if isinstance(constraint, Choice):
        return {option: option for option in constraint.options}
    if isinstance(constraint, Vector) and not constraint.unit and math.isfinite(constraint.low):
        length = constraint.length or 3  # the DIGIT's three lights
        return {"low": (constraint.low,) * length, "high": (constraint.high,) * length}
    if isinstance(constraint, Vectors):
        rows = 3  # one row per light
        return {end: ((bound,) * constraint.length,) * rows for end, bound in
                (("low", constraint.low), ("high", constraint.high))}
    return {}


def test_every_shipped_spec_loads_and_every_env_id_has_one():
    assert {load_task(path).id for path in task_files()} == set(vt_gym.ENV_IDS)


@pytest.mark.parametrize(("env_id", "name"), CASES)
def test_a_bad_value_of_every_parameter_is_refused_by_name(env_id: str, name: str):
    spec = SPECS[env_id]
    constraint = _constraint(spec, name)
    for value in _bad_values(constraint):
        with pytest.raises((ValueError, TypeError)) as error:
            spec.with_overrides(**{name: value})
        message = str(error.value)
        assert name in message, (value, message)
        assert constraint.allowed() in message, (value, message)


@pytest.mark.parametrize(("env_id", "name"), CASES)
def test_the_ends_of_every_range_are_accepted(env_id: str, name: str):
    spec = SPECS[env_id]
    for end, value in _range_ends(_constraint(spec, name)).items():
        if (name, end) in UNREACHABLE_ENDS:
            continue
        companions = {k: v for k, v in COMPANIONS.get(name, {}).items() if k in spec.override_names()}
        overrides = {**companions, name: value}
        group, field_name = spec.override_names()[name]
        changed = spec.with_overrides(**overrides)
        if group == "tactile":
            assert changed.tactile_spec.value(field_name) == value
        elif group != "object":  # an object's parameters are read by the object, built from the spec on each reset
            assert getattr(getattr(changed, group), field_name) == value


def test_whole_floats_become_ints_and_lists_become_tuples():
    spec = SPECS["vt_gym/LiftEgg-v0"].with_overrides(
        substeps=2.0, tactile_width=16.0, tactile_noise_banks=2.0, motion_direction=[0.0, 0.0, 2.0],
        tactile_light_colors_rgb=[[1, 0, 0], [0, 1, 0], [0, 0, 1]],
    )
    assert spec.physics.substeps == 2 and isinstance(spec.physics.substeps, int)
    assert spec.tactile_spec.width == 16 and isinstance(spec.tactile_spec.width, int)
    assert spec.tactile["width"] == 16 and isinstance(spec.tactile["width"], int)
    assert spec.tactile_spec.digit.noise_banks == 2 and isinstance(spec.tactile_spec.digit.noise_banks, int)
    assert spec.motion.direction == (0.0, 0.0, 1.0)
    assert spec.tactile_spec.digit.light_colors_rgb == ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    hash(spec.tactile_spec.digit)  # the sensors key their optics cache on it


def test_the_tactile_group_is_validated_with_the_sensors_off():
    spec = SPECS["vt_gym/LiftGlass-v0"]
    for bad in ({"tactile_width": 0}, {"tactile_width": 100.5}, {"tactile_noise_std": -3.0}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            spec.with_overrides(tactile_enabled=False, **bad)


def test_errors_in_a_spec_file_name_the_file_and_the_parameter(tmp_path):
    text = task_files()[0].read_text().replace("max_episode_steps = ", "max_episode_steps = 0.5  # ", 1)
    path = tmp_path / "broken.toml"
    path.write_text(text)
    with pytest.raises(ValueError, match=r"broken\.toml: max_episode_steps must be an integer in \[1, 10000000\]"):
        load_task(path)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"reward_success_bonus": math.nan}, r"reward_success_bonus must be a number in \[0.0, 1e\+06\], got nan"),
        ({"max_finger_force_n": math.nan}, "max_finger_force_n must be a finite number in"),
        ({"max_ee_speed_m_s": -1}, r"max_ee_speed_m_s must be a finite number in \(0.0, 1.7\], got -1"),
        ({"gel_friction": -5}, r"gel_friction must be a number in \[0.0, 3.0\], got -5"),
        ({"reverse_on_slip": "yes"}, "reverse_on_slip must be true or false, got 'yes'"),
        ({"tactile_width": 100.5}, r"tactile_width must be an integer in \[8, 2048\], got 100.5"),
        ({"tactile_width": 0, "tactile_enabled": False}, "tactile_width must be an integer"),
        ({"tactile_noise_std": -3, "tactile_enabled": False}, r"tactile_noise_std must be a number in \[0, 30\]"),
        ({"variety": "banana"}, r"variety must be one of \['tomato', 'white_grape', 'black_grape'\]"),
    ],
)
def test_gym_make_refuses_the_holes_a_new_user_hits(kwargs: dict[str, Any], message: str):
    env_id = "vt_gym/DetachWhiteGrape-v0" if "variety" in kwargs else "vt_gym/LiftEgg-v0"
    with pytest.raises(ValueError, match=message):
        gym.make(env_id, **kwargs)


def test_gym_make_takes_whole_floats():
    env = gym.make("vt_gym/LiftEgg-v0", tactile_width=64.0, tactile_height=48, tactile_enabled=False, substeps=2.0)
    try:
        assert "tactile_left" not in env.observation_space.spaces
    finally:
        env.close()


# ----------------------------------------------------------------------------------------------------- controller
CONTROLLER_BASE: dict[str, Any] = {
    **load_defaults(),
    "control_dt": 1.0 / 60.0,
    "max_ee_step_m": 0.001,
    "max_width_step_m": 0.0005,
    "motion_direction": (0.0, 0.0, 1.0),
    "motion_speed_m_s": 0.005,
}


@pytest.mark.filterwarnings("ignore:.*limited to the per-step maximum")  # range ends beyond the per-step limits
@pytest.mark.parametrize("name", list(ControllerParams.constraints()))
def test_every_controller_parameter_is_validated(name: str):
    constraint = ControllerParams.constraints()[name]
    for value in _bad_values(constraint):
        with pytest.raises((ValueError, TypeError)) as error:
            PaperController(**{**CONTROLLER_BASE, name: value})
        assert name in str(error.value) and constraint.allowed() in str(error.value), (value, str(error.value))
    for value in _range_ends(constraint).values():
        assert getattr(PaperController(**{**CONTROLLER_BASE, name: value}), name) == value


def test_every_controller_keyword_but_the_sensor_keys_is_a_declared_parameter():
    assert set(PaperController.parameter_names()) - set(ControllerParams.constraints()) == {"sensor_keys"}


def test_controller_counts_refuse_whole_floats():
    with pytest.raises(ValueError, match="noise_frames must be an integer >= 1, got 100.0"):
        PaperController(**{**CONTROLLER_BASE, "noise_frames": 100.0})


def test_a_restart_direction_is_validated_too():
    controller = PaperController(**CONTROLLER_BASE)
    with pytest.raises(ValueError, match="motion_direction must be 3 finite numbers, not all zero"):
        controller.restart(motion_direction=(0.0, 0.0, 0.0))
