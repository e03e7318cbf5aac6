"""``vt-gym bench contact``: does the DIGIT show what the finger feels? Issue 25's contact figures, measured.

Two experiments on whatever env configuration it is given (env kwargs), so that the shipped model and an opt-in one
are measured the same way:

* **Closing on each object** (every single-object task): the paper's controller (``PaperController.from_env``)
  calibrates, takes its reference and closes at its 1.5 mm/s with touch detection. It stops closing once both
  sensors have fired; here the same closing command then continues until both pad forces reach ``grip_target_n``
  (8 N), the object breaks, or ``horizon_s`` passes, so that force and image are compared over the
  range the tasks grip at. Per frame: each pad's normal force on the object, each DIGIT frame's max and integrated
  indentation, the controller's touch decision and change ratio per finger, and each frame's saturated pixels.
* **A pressed sphere**: a free sphere (R 10 mm, sliding along the gel normal only) pushed into the left DIGIT of an
  env's own hand with 0.1-10 N; force, max indentation and contact radius beside the elastic-layer law
  ``F = pi R E* d^2 / t``, ``a = sqrt(2 R d)``, ``E* = E / (1 - nu^2)`` of the env's DigitConfig.

Frame ``j`` is the ``j``-th observation (0 = the reset's), as the controller's ``touch_steps`` count them.
"""

from __future__ import annotations

import datetime
import json
import math
import os
import shlex
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from vt_gym.policies import ControllerState, PaperController, notify_subtask_start
from vt_gym.reporting.bench_record import load_average, machine
from vt_gym.sim.gel_law import ELASTIC_LAYER, GEL_POISSON_RATIO, ElasticLayer
from vt_gym.sim.press_scene import PushedSphere
from vt_gym.specs.task_spec import load_task, task_files

SINGLE_OBJECT_KINDS = ("unplug", "lift", "detach")  # not "pick_from_bunch": a sequence of grapes, not one object
GRIP_TARGET_N = 8.0  # issue 25: the saturation target is stated at an 8 N press
FORCE_LEVELS_N = (1.0, 2.0, 4.0, 8.0)  # where the two fingers' indentations are compared at equal force
HORIZON_S = 20.0  # choice, set before measuring: 1.8 s of calibration, up to 6 s of closing to touch, room to 8 N
SPHERE_RADIUS_M = 0.01  # issue 25's sphere, R 10 mm
SPHERE_MASS_KG = 0.05  # choice: only its dynamics while settling depend on it (the world's gravity is cancelled)
PRESS_FORCES_N = (0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0)  # issue 25: 0.1-10 N
PRESS_SETTLE_STEPS = 30  # choice: 0.5 s at 60 Hz per force level; the press settles within 0.1 s
PRESS_AVERAGE_STEPS = 10  # the last frames of each level, averaged
PRESS_TASK = "vt_gym/LiftGlass-v0"  # any rigid task: its hand is lifted clear of the object for the press
PRESS_LIFT_M = 0.15  # the hand's height above the object's grasp point during the press
POISSON_RATIO = GEL_POISSON_RATIO  # the gel law's (vt_gym.sim.gel_law): silicone is nearly incompressible


def single_object_tasks() -> list[str]:
    """The env ids of every task of envs/*.toml on one object, unplug then lift then detach (as issue 25 lists)."""
    specs = [load_task(path) for path in task_files()]
    return [s.id for kind in SINGLE_OBJECT_KINDS for s in specs if s.kind == kind]


def saturated_fraction(rgb: np.ndarray) -> float:
    """Fraction of the frame's pixels with a channel at 0 or 255 (clipped by the optics)."""
    return float(np.any((rgb == 0) | (rgb == 255), axis=2).mean())


@dataclass
class ClosingTrace:
    """Per frame of one closing: arrays over frames ``j`` (first axis), fingers [left, right] (second axis)."""

    env_id: str
    control_dt: float
    force_n: list[tuple[float, float]] = field(default_factory=list)
    max_depth_m: list[tuple[float, float]] = field(default_factory=list)
    volume_m3: list[tuple[float, float]] = field(default_factory=list)  # the depth image integrated over the gel
    saturated: list[tuple[float, float]] = field(default_factory=list)
    ratio: list[tuple[float, float]] = field(default_factory=list)  # NaN once the controller has stopped detecting
    width_m: list[float] = field(default_factory=list)
    touch_steps: tuple[int | None, int | None] = (None, None)
    stop: str = ""
    damage_cause: str = ""

    def add(self, info: Mapping[str, Any], sensors: Sequence[Any]) -> None:
        left, right = (float(f) for f in info["finger_normal_forces_n"])
        self.force_n.append((left, right))
        self.width_m.append(float(info["gripper_width_m"]))
        frames = [s.last_frame for s in sensors]
        depths = [f.depth for f in frames]
        pixel_m2 = [s.config.sensing_width_m * s.config.sensing_height_m / (s.width * s.height) for s in sensors]
        self.max_depth_m.append(tuple(float(d.max()) for d in depths))
        self.volume_m3.append(tuple(float(d.sum(dtype=np.float64)) * a for d, a in zip(depths, pixel_m2)))
        self.saturated.append(tuple(saturated_fraction(f.rgb) for f in frames))

    def arrays(self) -> dict[str, np.ndarray]:
        return {name: np.asarray(getattr(self, name), dtype=float)
                for name in ("force_n", "max_depth_m", "volume_m3", "saturated", "ratio", "width_m")}


def record_closing(env: Any, seed: int = 0, *, grip_target_n: float = GRIP_TARGET_N, horizon_s: float = HORIZON_S,
                   max_frames: int | None = None) -> ClosingTrace:
    """Close on the env's object with the paper's controller, then on at its closing speed (module docstring).

    Stops at the first frame at which both pad forces have reached ``grip_target_n`` (so that the fingers are
    compared up to it), when the episode ends (the object breaks), at ``horizon_s`` or after ``max_frames`` frames.
    """
    base = env.unwrapped
    obs, info = env.reset(seed=seed)
    if len(base.sensors) != 2:
        raise ValueError("the contact bench needs both DIGITs: make the env with tactile_enabled=True")
    controller = PaperController.from_env(env)
    notify_subtask_start(controller, info)  # as the evaluation's runner tells it
    closing_width_step = -min(controller.closing_speed_m_s * controller.control_dt / controller.max_width_step_m, 1.0)
    closing = np.array([0.0, 0.0, 0.0, closing_width_step], dtype=np.float32)
    trace = ClosingTrace(env_id=base.spec.id if base.spec else str(base), control_dt=float(base.control_dt))
    trace.add(info, base.sensors)
    limit = int(round(horizon_s / trace.control_dt))
    if max_frames is not None:
        limit = min(limit, max_frames - 1)
    for j in range(limit + 1):
        detecting = controller.state <= ControllerState.CLOSE
        action = controller.act(obs) if detecting else closing
        trace.ratio.append(tuple(controller.ratios) if detecting else (math.nan, math.nan))
        if min(trace.force_n[j]) >= grip_target_n:
            trace.stop = f"both pads at {grip_target_n:g} N"
            break
        if j == limit:
            trace.stop = f"horizon ({len(trace.force_n)} frames)"
            break
        obs, _, terminated, truncated, info = env.step(action)
        notify_subtask_start(controller, info)
        trace.add(info, base.sensors)
        if terminated or truncated:
            trace.ratio.append((math.nan, math.nan))
            trace.damage_cause = str(info.get("damage_cause", ""))
            trace.stop = "episode ended" + (f": {trace.damage_cause}" if trace.damage_cause else "")
            break
    trace.touch_steps = tuple(controller.touch_steps)  # type: ignore[assignment]
    return trace


def _first(mask: np.ndarray) -> int | None:
    hits = np.flatnonzero(mask)
    return int(hits[0]) if hits.size else None


def depth_at_force(force: np.ndarray, depth: np.ndarray, level: float) -> float | None:
    """The indentation where the force first reaches ``level``, linear between the two frames around it."""
    k = _first(force >= level)
    if k is None:
        return None
    if k == 0 or force[k] == force[k - 1]:
        return float(depth[k])
    w = (level - force[k - 1]) / (force[k] - force[k - 1])
    return float(depth[k - 1] + w * (depth[k] - depth[k - 1]))


def closing_figures(trace: ClosingTrace, grip_target_n: float = GRIP_TARGET_N,
                    levels_n: Sequence[float] = FORCE_LEVELS_N) -> dict[str, Any]:
    """Issue 25's per-object figures of one closing (lists are [left, right])."""
    a = trace.arrays()
    force, depth, dt = a["force_n"], a["max_depth_m"], trace.control_dt
    grip = force.mean(axis=1)
    out: dict[str, Any] = {"env_id": trace.env_id, "frames": len(grip), "stop": trace.stop,
                           "damage_cause": trace.damage_cause, "peak_grip_n": float(grip.max())}
    out["touch_step"] = list(trace.touch_steps)
    out["touch_force_n"] = [None if s is None else float(force[s, i]) for i, s in enumerate(trace.touch_steps)]
    out["touch_max_depth_m"] = [None if s is None else float(depth[s, i]) for i, s in enumerate(trace.touch_steps)]
    imprint = [_first(depth[:, i] > 0.0) for i in range(2)]
    felt = [_first(force[:, i] > 0.0) for i in range(2)]
    out["first_imprint_step"], out["first_force_step"] = imprint, felt
    lag = [None if i is None or f is None else i - f for i, f in zip(imprint, felt)]
    out["imprint_minus_force_steps"] = lag
    out["imprint_minus_force_s"] = [None if n is None else n * dt for n in lag]
    out["depth_at_first_force_m"] = [None if f is None else float(depth[f, i]) for i, f in enumerate(felt)]
    out["force_at_first_imprint_n"] = [None if s is None else float(force[s, i]) for i, s in enumerate(imprint)]
    matched = []
    for level in levels_n:
        left, right = (depth_at_force(force[:, i], depth[:, i], level) for i in range(2))
        ratio = left / right if left is not None and right else None
        matched.append({"force_n": level, "max_depth_m": [left, right], "ratio_left_right": ratio})
    out["equal_force"] = matched
    reached = bool(grip.max() >= grip_target_n)
    k = int(np.argmin(np.abs(grip - grip_target_n))) if reached else int(np.argmax(grip))
    out["saturation"] = {"frame": k, "grip_n": float(grip[k]), "reached_target": reached,
                         "fraction": [float(x) for x in a["saturated"][k]],
                         "no_contact_fraction": [float(x) for x in a["saturated"][0]]}
    out["curve"] = contact_curve(trace)
    return out


def contact_curve(trace: ClosingTrace, lead_frames: int = 3, stride: int = 3) -> dict[str, Any]:
    """Every ``stride``-th frame from just before the first force or imprint to the last, rounded (mN, 0.1 um,
    0.01 %): what a plot of force against indentation needs, small enough to commit."""
    a = trace.arrays()
    contact = _first((a["force_n"] > 0).any(axis=1) | (a["max_depth_m"] > 0).any(axis=1))
    start = len(a["width_m"]) if contact is None else max(0, contact - lead_frames)
    frames = np.arange(start, len(a["width_m"]), stride)
    if frames.size and frames[-1] != len(a["width_m"]) - 1:
        frames = np.append(frames, len(a["width_m"]) - 1)  # the last frame, the highest grip, always

    def rounded(values: np.ndarray, digits: int) -> list:
        return np.round(values[frames], digits).tolist()

    return {"frame": frames.tolist(), "force_n": rounded(a["force_n"], 3), "max_depth_m": rounded(a["max_depth_m"], 7),
            "saturated": rounded(a["saturated"], 4)}


# ---------------------------------------------------------------------------------------------- the pressed sphere
def law_depth_m(force_n: float, radius_m: float, young_pa: float, thickness_m: float,
                poisson: float = POISSON_RATIO) -> float:
    """The elastic-layer law's indentation at ``force_n``: d = sqrt(F t / (pi R E*)) (vt_gym.sim.gel_law)."""
    return ElasticLayer(young_pa, poisson, thickness_m).sphere_indentation_m(radius_m, force_n)


def pressed_radius_m(sphere_radius_m: float, config: Any) -> float:
    """The radius the law sees: the sphere's, combined with the gel's dome where the image has one (the elastic
    layer on a domed gel: 1 / R = 1 / R_sphere + 1 / R_dome, two paraboloids pressed together)."""
    dome = config.gel_dome_radius_m if config.gel_model == ELASTIC_LAYER else 0.0
    return sphere_radius_m if dome <= 0.0 else 1.0 / (1.0 / sphere_radius_m + 1.0 / dome)


def contact_radius_m(depth: np.ndarray, pixel_m: tuple[float, float], blur_sigma_m: float) -> float:
    """Contact radius from the depth image's second moment: a = sqrt(3 (<r^2> - 2 sigma^2)).

    For a paraboloidal indentation of radius a the depth-weighted <r^2> is a^2 / 3, and the gel's Gaussian
    smoothing (sigma, DigitConfig.gel_smoothing_sigma_m) adds 2 sigma^2; a threshold on the blurred image would
    count the blur's tail as contact.
    """
    total = float(depth.sum(dtype=np.float64))
    if total <= 0.0:
        return 0.0
    rows, cols = np.indices(depth.shape)
    y, x = rows * pixel_m[1], cols * pixel_m[0]
    yc, xc = float((y * depth).sum()) / total, float((x * depth).sum()) / total
    r2 = float((((x - xc) ** 2 + (y - yc) ** 2) * depth).sum()) / total
    return math.sqrt(3.0 * max(r2 - 2.0 * blur_sigma_m**2, 0.0))


def press_sphere(env: Any, seed: int = 0, forces_n: Sequence[float] = PRESS_FORCES_N,
                 settle_steps: int = PRESS_SETTLE_STEPS, average_steps: int = PRESS_AVERAGE_STEPS) -> dict[str, Any]:
    """Push a free R 10 mm sphere into the left DIGIT of ``env``'s hand (lifted clear of its object) at each force."""
    base = env.unwrapped
    env.reset(seed=seed)
    scene, sensor = base.scene, base.sensors[0]
    scene.robot.reset(scene.grasp_point_m() + np.array([0.0, 0.0, PRESS_LIFT_M]), scene.robot.width_target_m)
    scene.start_episode()
    origin, rotation = sensor.gel_pose()
    normal = rotation[:, 2]
    sphere = PushedSphere(scene.client, SPHERE_RADIUS_M, SPHERE_MASS_KG, origin + normal * SPHERE_RADIUS_M, normal)
    push = {"force_n": 0.0}

    def hook(_grip: Any, _dt: float) -> None:
        sphere.push(-normal * push["force_n"])

    scene.add_substep_hook(hook)
    cfg = sensor.config
    pixel = (cfg.sensing_width_m / sensor.width, cfg.sensing_height_m / sensor.height)
    young, thickness = cfg.gel_young_modulus_pa, cfg.gel_thickness_m
    pressed_radius = pressed_radius_m(SPHERE_RADIUS_M, cfg)
    rows = []
    for target in forces_n:
        push["force_n"] = float(target)
        hook(None, 0.0)
        samples = []
        for k in range(settle_steps):
            scene.step()
            frame = sensor.render()
            if k >= settle_steps - average_steps:
                depth = frame.depth
                peak = float(depth.max())
                samples.append((float(scene.robot.finger_contact(sphere.body)[0][0]), peak,
                                contact_radius_m(depth, pixel, cfg.gel_smoothing_sigma_m),
                                math.sqrt(float((depth > 0.01 * peak).sum()) * pixel[0] * pixel[1] / math.pi)
                                if peak > 0 else 0.0, saturated_fraction(frame.rgb)))
        force, peak, radius, radius_threshold, saturated = (float(v) for v in np.mean(samples, axis=0))
        d_law = law_depth_m(force, pressed_radius, young, thickness) if force > 0 else 0.0
        a_law = ElasticLayer.sphere_contact_radius_m(pressed_radius, d_law)
        rows.append({"push_n": float(target), "force_n": force, "max_depth_m": peak, "radius_m": radius,
                     "radius_1pct_m": radius_threshold, "saturated_fraction": saturated,
                     "law_depth_m": d_law, "law_radius_m": a_law,
                     "depth_ratio": peak / d_law if d_law > 0 else None,
                     "radius_ratio": radius / a_law if a_law > 0 else None})
    sphere.remove()
    return {"env_id": base.spec.id if base.spec else str(base), "sphere_radius_m": SPHERE_RADIUS_M,
            "law_radius_of_curvature_m": pressed_radius,
            "young_modulus_pa": young, "poisson_ratio": POISSON_RATIO, "gel_thickness_m": thickness,
            "effective_modulus_pa": young / (1.0 - POISSON_RATIO**2),
            "gel_smoothing_sigma_m": cfg.gel_smoothing_sigma_m, "rows": rows}


# ---------------------------------------------------------------------------------------------- one configuration
def press_task_kwargs(press_task: str, env_kwargs: Mapping[str, Any]) -> dict[str, Any]:
    """The configuration's kwargs that the sphere's task takes: an object parameter of another task (the rough
    connector's ``ridges_collide``) says nothing about a sphere on the gel, and the press leaves it out (gym.make's
    own kwargs are kept)."""
    from vt_gym.evaluation.selection import NON_SPEC_KWARGS, task_spec_of

    names = task_spec_of(press_task).override_names()
    return {key: value for key, value in env_kwargs.items() if key in names or key in NON_SPEC_KWARGS}


def measure_configuration(label: str, tasks: Sequence[str] | None = None, seed: int = 0,
                          env_kwargs: Mapping[str, Any] | None = None, *, grip_target_n: float = GRIP_TARGET_N,
                          horizon_s: float = HORIZON_S, press_task: str | None = PRESS_TASK,
                          max_frames: int | None = None, press_forces_n: Sequence[float] = PRESS_FORCES_N,
                          note: str | None = None, progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Every object's closing figures and the pressed sphere for one env configuration, labelled ``label``.

    ``press_task`` None skips the sphere; ``max_frames`` caps each closing (a quick check).
    """
    import gymnasium as gym

    kwargs = dict(env_kwargs or {})
    load_at_start = load_average()
    objects = []
    for env_id in tasks or single_object_tasks():
        env = gym.make(env_id, **kwargs)
        try:
            objects.append(closing_figures(record_closing(env, seed, grip_target_n=grip_target_n,
                                                          horizon_s=horizon_s, max_frames=max_frames),
                                           grip_target_n))
        finally:
            env.close()
        if progress:
            o = objects[-1]
            progress(f"  {env_id}: {o['frames']} frames, {o['stop']}; touch at {o['touch_force_n']} N")
    sphere = None
    if press_task is not None:
        press_kwargs = press_task_kwargs(press_task, kwargs)
        env = gym.make(press_task, **press_kwargs)
        try:
            sphere = {**press_sphere(env, seed, press_forces_n), "env_kwargs": press_kwargs}
        finally:
            env.close()
    return {"label": label, "env_kwargs": kwargs, "seed": seed, "grip_target_n": grip_target_n,
            "horizon_s": horizon_s, "objects": objects, "sphere": sphere,
            "date_utc": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
            "command": shlex.join(["vt-gym", *sys.argv[1:]]), "machine": machine(),
            "load_average_at_start": load_at_start, "load_average_at_end": load_average(),
            "load": note or os.environ.get("VT_GYM_BENCH_LOAD_NOTE")}


def merge_configuration(rows: Sequence[Mapping[str, Any]], new: Mapping[str, Any]) -> list[dict[str, Any]]:
    """``rows`` with ``new`` in place of the configuration of the same label (appended if there is none)."""
    out = [dict(r) for r in rows if r.get("label") != new["label"]]
    index = next((i for i, r in enumerate(rows) if r.get("label") == new["label"]), len(out))
    out.insert(index, dict(new))
    return out


def bench_contact(label: str, tasks: Sequence[str] | None, seed: int, env_kwargs: Mapping[str, Any], *,
                  out: Path | None = None, note: str | None = None) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """``vt-gym bench contact``: measure one configuration and merge it into the rows of ``out`` (if it exists);
    returns (rows, workload) for the bench file."""
    new = measure_configuration(label, tasks, seed, env_kwargs, note=note,
                                progress=lambda text: print(text, file=sys.stderr))
    rows = merge_configuration(json.loads(out.read_text())["rows"] if out is not None and out.exists() else [], new)
    workload = {"configurations": [r["label"] for r in rows], "grip_target_n": GRIP_TARGET_N,
                "force_levels_n": list(FORCE_LEVELS_N), "horizon_s": HORIZON_S, "press_forces_n": list(PRESS_FORCES_N),
                "press_task": PRESS_TASK}
    return rows, workload
