"""Frames per second of one DigitSensor on a real PyBullet scene: a sphere pressed into a gel pad.

Three objects of the same size are measured, because they take different geometry paths: a primitive sphere
(exact NumPy ray/primitive intersection), the same sphere as a convex mesh (its hull's faces rasterised in NumPy,
like the egg) and as a concave triangle mesh (PyBullet ``rayTestBatch``, what a mesh connector costs).
"contact" frames have the sphere pressed 1 mm into the gel and sliding on a small circle (the imprint moves every
frame); "no contact" frames have it hovering 0.2 mm above the gel, inside the sensing volume, so the candidate
search and geometry still run. The sphere is placed without a physics contact, so these frames take the geometric
overlap path (``gel_model="per_point_spring"``); the elastic layer's cost is in the worst-case episodes below. The
finger is like the robot's: a 3 mm pad with the housing behind it. One thread
(OpenCV threads set to 1, ``numThreads=1`` for the rays); ``fps`` is wall clock, ``cpu_fps`` is per CPU second of
this process (the number that matters on a busy machine).

The worst-case scenario (:func:`run_worst_case_bench`) runs real episodes of every task with the exploring policy
(random motion, the gripper closing hard: hard presses, slides, rocking plugs, squeezed fruit, resets) and times
every ``DigitSensor.render`` and every sensor construction (two per reset) in CPU time of the rendering thread;
the first frames of a process, which load the compiled kernels, are reported apart.
"""

from __future__ import annotations

import os
import platform
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager

import cv2
import numpy as np

from vt_gym.sim.client import BulletClient
from vt_gym.sim.gel_law import PER_POINT_SPRING
from vt_gym.sim.press_scene import PRESS_OBJECTS as OBJECTS
from vt_gym.sim.press_scene import press_scene
from vt_gym.tactile import sensor as sensor_module
from vt_gym.tactile.sensor import DigitSensor

SPHERE_RADIUS_M = 0.01
PRESS_DEPTH_M = 0.001
HOVER_M = 0.0002
SLIDE_RADIUS_M = 0.002


def _measure(sensor: DigitSensor, client: BulletClient, sphere: int, z: float, seconds: float) -> dict[str, float]:
    n, contact, rays = 0, 0, 0
    wall0, cpu0 = time.perf_counter(), time.process_time()
    while True:
        a = 0.05 * n
        client.resetBasePositionAndOrientation(
            sphere, [SLIDE_RADIUS_M * np.cos(a), SLIDE_RADIUS_M * np.sin(a), z], [0, 0, 0, 1])
        frame = sensor.render()
        n += 1
        contact += frame.contact
        rays += sensor.geometry.rays_last_frame
        wall = time.perf_counter() - wall0
        if wall >= seconds and n >= 20:
            break
    cpu = time.process_time() - cpu0
    return {"fps": n / wall, "cpu_fps": n / max(cpu, 1e-9), "frames": n, "contact_ratio": contact / n,
            "rays": rays / n}


def run_tactile_bench(sizes: tuple[tuple[int, int], ...] = ((320, 240), (640, 480), (160, 120)),
                      seconds: float = 3.0, objects: tuple[str, ...] = OBJECTS,
                      worst_case_steps: int = 300, repeat: int = 1) -> list[dict]:
    """Contact and no-contact fps per image size and object; ``seconds`` is the budget per size. Then, unless
    ``worst_case_steps`` is 0, the worst-case rows of :func:`run_worst_case_bench` (they carry an ``env_id``),
    ``repeat`` runs per task."""
    cv2.setNumThreads(1)
    rows = []
    for width, height in sizes:
        for obj in objects:
            if obj not in OBJECTS:
                raise ValueError(f"objects must be among {OBJECTS}, got {obj!r}")
            client, gel, sphere = press_scene(obj, SPHERE_RADIUS_M)
            try:
                # The sphere is placed, not pressed (no physics step, no contact force), so the geometric overlap path
                # is timed; the elastic layer's cost, which needs a pad force, is in the worst-case episodes.
                sensor = DigitSensor(client, gel, width=width, height=height, seed=0, gel_model=PER_POINT_SPRING)
                each = seconds / (2 * len(objects))
                _measure(sensor, client, sphere, SPHERE_RADIUS_M - PRESS_DEPTH_M, min(0.1, each))  # warm-up
                on = _measure(sensor, client, sphere, SPHERE_RADIUS_M - PRESS_DEPTH_M, each)
                off = _measure(sensor, client, sphere, SPHERE_RADIUS_M + HOVER_M, each)
            finally:
                client.disconnect()
            rows.append({
                "width": width, "height": height, "object": obj,
                "contact_fps": on["fps"], "contact_cpu_fps": on["cpu_fps"], "contact_ms": 1e3 / on["fps"],
                "no_contact_fps": off["fps"], "no_contact_cpu_fps": off["cpu_fps"],
                "rays_per_contact_frame": on["rays"], "contact_ratio": on["contact_ratio"],
                "no_contact_ratio": off["contact_ratio"], "frames": on["frames"] + off["frames"],
                "machine": _machine(),
            })
    if worst_case_steps > 0:
        rows += run_worst_case_bench(worst_case_steps, repeat=repeat)
    return rows


@contextmanager
def _timed_sensors(frames: list[tuple[float, bool]], builds: list[float]) -> Iterator[None]:
    """Record (CPU s, contact) of every DigitSensor.render and the CPU s of every DigitSensor() while active."""
    cls = sensor_module.DigitSensor
    render, init = cls.render, cls.__init__

    def timed_render(self: DigitSensor) -> sensor_module.TactileFrame:
        t = time.thread_time()
        frame = render(self)
        frames.append((time.thread_time() - t, frame.contact))
        return frame

    def timed_init(self: DigitSensor, *args, **kwargs) -> None:
        t = time.thread_time()
        init(self, *args, **kwargs)
        builds.append(time.thread_time() - t)

    cls.render, cls.__init__ = timed_render, timed_init
    try:
        yield
    finally:
        cls.render, cls.__init__ = render, init


def _stats_ms(seconds: list[float]) -> dict[str, float]:
    if not seconds:
        return {"n": 0, "median_ms": float("nan"), "p95_ms": float("nan"), "max_ms": float("nan")}
    ms = np.asarray(seconds) * 1e3
    return {"n": len(ms), "median_ms": float(np.median(ms)), "p95_ms": float(np.percentile(ms, 95)),
            "max_ms": float(ms.max())}


def _explore(env_id: str, steps: int, seed: int) -> tuple[list[tuple[float, bool]], list[float]]:
    """(frames, constructions) timed over ``steps`` env steps of the exploring policy from a fresh env."""
    import gymnasium as gym

    from vt_gym.evaluation.rollout import Rollout
    from vt_gym.policies import RandomExploration

    frames: list[tuple[float, bool]] = []
    builds: list[float] = []
    with _timed_sensors(frames, builds):
        env = gym.make(env_id, tactile_enabled=True)
        try:
            rollout = Rollout(env, RandomExploration(seed=seed))  # (its reset between episodes forgets nothing)
            rollout.reset(seed)
            rollout.run_steps(steps)
        finally:
            env.close()
    return frames, builds


def run_worst_case_bench(steps: int = 300, env_ids: tuple[str, ...] | None = None, seed: int = 0,
                         warmup_steps: int = 40, repeat: int = 1) -> list[dict]:
    """Per task: ms per DigitSensor frame (all, contact) and per sensor construction, over ``steps`` env steps of
    the exploring policy with both DIGITs on (320x240), ``repeat`` runs of the same seeded steps.

    A first pass of ``warmup_steps`` per task loads the compiled kernels (once per process; the slowest frame and
    construction of that pass are ``first_frame_ms``/``first_construction_ms``), then each task is timed afresh.
    The runs go round the tasks (task 1, task 2, ..., then again), so that a slow spell of a shared VM falls on
    several tasks rather than on all runs of one; the statistics pool every run's frames, and ``run_medians_ms``
    gives each run's median (their spread is the VM's run-to-run variation).
    """
    import vt_gym

    if repeat < 1:
        raise ValueError(f"repeat must be >= 1, got {repeat}")
    cv2.setNumThreads(1)
    ids = env_ids or tuple(vt_gym.ENV_IDS)
    first = {env_id: _explore(env_id, warmup_steps, seed + 1) for env_id in ids}
    runs: dict[str, list[tuple[list[tuple[float, bool]], list[float]]]] = {env_id: [] for env_id in ids}
    for _ in range(repeat):
        for env_id in ids:
            runs[env_id].append(_explore(env_id, steps, seed))
    rows = []
    for env_id in ids:
        frames = [f for run, _ in runs[env_id] for f in run]
        builds = [b for _, run_builds in runs[env_id] for b in run_builds]
        contact = [t for t, c in frames if c]
        warm_frames, warm_builds = first[env_id]
        rows.append({
            "env_id": env_id, "frames": len(frames), "contact_ratio": len(contact) / max(1, len(frames)),
            "runs": repeat, "run_medians_ms": [_stats_ms([t for t, _ in run])["median_ms"] for run, _ in runs[env_id]],
            "all": _stats_ms([t for t, _ in frames]), "contact": _stats_ms(contact),
            "construction": _stats_ms(builds),
            "first_frame_ms": 1e3 * max((t for t, _ in warm_frames), default=0.0),
            "first_construction_ms": 1e3 * max(warm_builds, default=0.0), "machine": _machine(),
        })
    return rows


def format_worst_case(rows: list[dict]) -> str:
    """A Markdown table of the worst-case rows."""
    lines = ["| task | frames (contact) | ms/frame median / p95 / max | run medians | contact frames median / p95 / "
             "max | DigitSensor() ms median / max (n) | first frames / construction ms |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        a, c, b = r["all"], r["contact"], r["construction"]
        medians = " ".join(f"{m:.3f}" for m in r.get("run_medians_ms", [a["median_ms"]]))
        lines.append(
            f"| {r['env_id'].split('/')[-1]} | {r['frames']} ({r['contact_ratio']:.0%}) "
            f"| {a['median_ms']:.3f} / {a['p95_ms']:.3f} / {a['max_ms']:.2f} | {medians} "
            f"| {c['median_ms']:.3f} / {c['p95_ms']:.3f} / {c['max_ms']:.2f} "
            f"| {b['median_ms']:.2f} / {b['max_ms']:.2f} ({b['n']}) "
            f"| {r['first_frame_ms']:.1f} / {r['first_construction_ms']:.1f} |")
    if rows:
        lines.append(f"\nExploring policy, both DIGITs at 320x240, CPU ms of the rendering thread; "
                     f"machine: {rows[0]['machine']}.")
    return "\n".join(lines)


def _machine() -> str:
    return " ".join(x for x in (platform.machine(), platform.processor(), f"{os.cpu_count()} cpu") if x)


def format_bench(rows: list[dict]) -> str:
    """Markdown tables of the bench rows: the pressed spheres, then the worst cases (if any)."""
    worst = [r for r in rows if "env_id" in r]
    rows = [r for r in rows if "env_id" not in r]
    spheres = _format_spheres(rows)
    return spheres + ("\n\n" + format_worst_case(worst) if worst else "")


def _format_spheres(rows: list[dict]) -> str:
    head = ("| size | object | contact fps (cpu fps) | ms/frame | no-contact fps (cpu fps) | rays/frame |\n"
            "|---|---|---|---|---|---|")
    lines = [head]
    for r in rows:
        lines.append(
            f"| {r['width']}x{r['height']} | {r['object']} | {r['contact_fps']:.0f} ({r['contact_cpu_fps']:.0f}) "
            f"| {r['contact_ms']:.2f} | {r['no_contact_fps']:.0f} ({r['no_contact_cpu_fps']:.0f}) "
            f"| {r['rays_per_contact_frame']:.0f} |"
        )
    if rows:
        lines.append(f"\nOne sensor, one thread; sphere r = {SPHERE_RADIUS_M * 1e3:.0f} mm pressed "
                     f"{PRESS_DEPTH_M * 1e3:.0f} mm (contact) or {HOVER_M * 1e3:.1f} mm above (no contact); "
                     f"machine: {rows[0]['machine']}.")
    return "\n".join(lines)


if __name__ == "__main__":
    if sys.argv[1:2] == ["worst"]:  # python -m vt_gym.bench.tactile_bench worst [steps] [env ids...]
        print(format_worst_case(run_worst_case_bench(int(sys.argv[2]) if len(sys.argv) > 2 else 300,
                                                     tuple(sys.argv[3:]) or None)))
    else:
        print(format_bench(run_tactile_bench()))
