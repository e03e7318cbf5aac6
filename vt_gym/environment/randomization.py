"""Domain randomisation, opt-in: each episode scales some of the object's physical parameters by factors drawn from
the env's ``np_random`` at reset, so a policy (or the baseline) meets a new object every episode.

``gym.make(id, randomize={"friction": (0.7, 1.3), "mass_kg": (0.8, 1.2)})`` or a ``[randomize]`` table in the task
spec (``friction = [0.7, 1.3]``): per parameter a factor range (low, high) on the spec's value, drawn uniformly. The
drawn values are in every ``info["randomized"]`` (and in the evaluation's ``episodes.jsonl``). The object's
parameters vary (the object is spawned anew; the robot persists across resets, vt_gym.sim.scene), and so can the
DIGITs' optics (OPTICS_FIELDS, by their flat names: ``tactile_noise_std = [0.7, 1.3]``): a scalar is scaled by one
factor, a vector (``tactile_light_intensities``, ``tactile_background_color_gains_rgb``) by one factor per entry,
drawn after the object's values and the sensors' noise seeds, so that the object's draws are those of an env
without optics randomisation.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from vt_gym.specs.task_spec import TaskSpec

# The optics a [randomize] table can vary (DigitConfig fields; flat names "tactile_<field>"): the sensor's brightness
# and tint, its LED strength (all together or per LED) and its noise.
OPTICS_FIELDS = ("background_brightness", "background_color_gains_rgb", "light_intensities", "shading_gain",
                 "noise_std")
OPTICS_PREFIX = "tactile_"


@dataclass(frozen=True)
class Randomization:
    """Factor ranges on the object's parameters; ``base`` holds the spec's values they scale."""

    ranges: dict[str, tuple[float, float]]
    base: dict[str, float]
    optics: dict[str, tuple[float, float]] = dataclasses.field(default_factory=dict)  # by flat name

    @classmethod
    def create(cls, spec: TaskSpec, ranges: Mapping[str, Sequence[float]] | None) -> Randomization | None:
        """The spec's ``[randomize]`` table updated by ``ranges`` (gym.make's), validated; None: no randomisation.
        Every error names the parameter and what is allowed."""
        if ranges is not None and not isinstance(ranges, Mapping):
            raise TypeError(f"randomize must map parameter names to (low, high) factor ranges, got {ranges!r}")
        ranges = {**spec.randomize, **(ranges or {})}
        if not ranges:
            return None
        allowed = object_values(spec)
        checked: dict[str, tuple[float, float]] = {}
        base: dict[str, float] = {}
        optics = {name: _optics_range(spec, name, ranges[name]) for name in sorted(ranges) if _is_optics(name)}
        for name in sorted(set(ranges) - set(optics)):
            if name not in allowed:
                raise TypeError(f"randomize: unknown or non-numeric object parameter {name!r} for {spec.id}; "
                                f"allowed: {sorted(allowed)} and the optics "
                                f"{[OPTICS_PREFIX + f for f in OPTICS_FIELDS]}")
            low, high = _factor_range(name, ranges[name])
            value = allowed[name]
            for factor in (low, high):  # both ends must be values the object accepts
                try:
                    spec.with_overrides(**{name: value * factor})
                except (TypeError, ValueError) as error:
                    raise ValueError(f"randomize: {name} x {factor:g} = {value * factor:g} is not allowed: {error}") \
                        from None
            checked[name], base[name] = (low, high), value
        return cls(checked, base, optics)

    def draw(self, rng: np.random.Generator) -> dict[str, float]:
        """This episode's object values: base x a factor uniform in its range, drawn in name order from ``rng``."""
        return {name: self.base[name] * float(rng.uniform(low, high)) for name, (low, high) in self.ranges.items()}

    def draw_optics(self, rng: np.random.Generator, digit: Any) -> tuple[Any, dict[str, Any]]:
        """This episode's DigitConfig and its drawn optics values (by flat name); no draw without optics ranges."""
        values: dict[str, Any] = {}
        for name, (low, high) in self.optics.items():
            field_name = name[len(OPTICS_PREFIX):]
            base = getattr(digit, field_name)
            if isinstance(base, tuple):
                values[name] = tuple(v * float(rng.uniform(low, high)) for v in base)
            else:
                values[name] = base * float(rng.uniform(low, high))
        if not values:
            return digit, {}
        changed = dataclasses.replace(digit, **{name[len(OPTICS_PREFIX):]: v for name, v in values.items()})
        return changed, {name: list(v) if isinstance(v, tuple) else v for name, v in values.items()}


def _is_optics(name: str) -> bool:
    return name.startswith(OPTICS_PREFIX) and name[len(OPTICS_PREFIX):] in OPTICS_FIELDS


def _optics_range(spec: TaskSpec, name: str, value: Any) -> tuple[float, float]:
    """A validated factor range on an optics field: both ends must give a DigitConfig the sensor accepts."""
    low, high = _factor_range(name, value)
    digit = spec.tactile_spec.digit
    field_name = name[len(OPTICS_PREFIX):]
    base = getattr(digit, field_name)
    for factor in (low, high):
        scaled = tuple(v * factor for v in base) if isinstance(base, tuple) else base * factor
        try:
            dataclasses.replace(digit, **{field_name: scaled})
        except (TypeError, ValueError) as error:
            raise ValueError(f"randomize: {name} x {factor:g} is not allowed: {error}") from None
    return low, high


def _factor_range(name: str, value: Any) -> tuple[float, float]:
    try:
        low, high = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"randomize: {name} must be a (low, high) pair of factors, got {value!r}") from None
    if not (math.isfinite(low) and math.isfinite(high) and 0.0 < low <= high):
        raise ValueError(f"randomize: {name} must be factors with 0 < low <= high, got ({low:g}, {high:g})")
    return low, high


def object_values(spec: TaskSpec) -> dict[str, float]:
    """The object's real-valued parameters and their values in this spec (defaults resolved by the object)."""
    obj = spec.make_object()
    names = [name for name, (group, _) in spec.override_names().items() if group == "object"]
    values: dict[str, float] = {}
    for name in names:
        value = spec.object_params.get(name)  # as the spec gives it, else as the object resolves it
        if value is None:
            value = obj.parameter_value(name)
        if isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value):
            values[name] = float(value)
    return values
