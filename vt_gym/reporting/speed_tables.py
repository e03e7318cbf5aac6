"""Markdown tables of the committed speed measurements (benchmarks/*.json, written by ``vt-gym bench ... --out``).

Every table says where it was measured: the machine, the load, the date and the command are in the same file.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from vt_gym.reporting.data import read_json, reference_steps_per_s, short_task

BENCHMARKS = "benchmarks"


def _record(root: Path, name: str) -> dict[str, Any]:
    return read_json(root / BENCHMARKS / f"{name}.json")


def provenance(record: dict[str, Any]) -> str:
    """One line: the command, the date, the machine and the load it ran under."""
    m = record["machine"]
    load = record.get("load_average_at_start")
    load_text = f"load average {load[0]:.1f} at start" if load else "load not recorded"
    note = f"; {record['load']}" if record.get("load") else ""
    return (f"`{record['command']}`, {record['date_utc'][:10]}: {m['cpu_model']}, {m['cores']} cores, "
            f"Python {m['python']}, numpy {m['numpy']}, pybullet {m['pybullet']}, numba {m.get('numba')}; "
            f"{load_text}{note}.")


def _f(value: float | None, digits: int) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def speed_env(root: Path) -> str:
    """Whole env steps per task under the exploring policy and the paper's controller, DIGITs off and on."""
    record = _record(root, "env")
    w = record["workload"]
    reference = w.get("panda_gym_reference")  # `--panda-gym`: steps/s as a ratio to panda-gym's in the same run
    ratio_head, ratio_rule = (" x panda-gym |", "---|") if reference else ("", "")
    lines = ["| task | DIGITs | policy | ms/step | resets | ms/reset | env steps/s | RTF (min-max over runs) "
             f"| RTF with policy | policy ms/step | first reset [s] |{ratio_head}", "|---" * 11 + "|" + ratio_rule]
    for r in record["rows"]:
        ratio = f" {_f(r.get('ratio_to_panda_gym'), 2)} |" if reference else ""
        spread = (f" ({_f(r['real_time_factor_min'], 1)}-{_f(r['real_time_factor_max'], 1)})"
                  if r.get("runs", 1) > 1 and "real_time_factor_min" in r else "")
        lines.append(
            f"| {short_task(r['env_id'])} | {'on' if r['tactile'] else 'off'} | {r['policy']} "
            f"| {_f(r['ms_per_step'], 2)} | {r['resets']} | {_f(r['ms_per_reset'], 1)} "
            f"| {_f(r['control_steps_per_s'], 0)} | {_f(r['real_time_factor'], 1)}{spread} "
            f"| {_f(r['real_time_factor_with_policy'], 1)} | {_f(r['policy_ms_per_step'], 2)} "
            f"| {_f(r['first_reset_s'], 3)} |{ratio}")
    lines += ["", f"{w['simulated_s_per_run']:g} simulated s per row, {w['repeat']} run(s). {provenance(record)}"]
    if reference:
        rates = ", ".join(f"{run['control_steps_per_s']:.0f}" for run in reference)
        overall = reference_steps_per_s(reference)
        lines.append(f"panda-gym's PandaPickAndPlace-v3 under random actions (resets counted, no images), in the "
                     f"same run before, between and after the tasks: {rates} steps/s ({overall:.0f} over all); "
                     "x panda-gym = the row's env steps/s over the reference's in the runs just before and after "
                     "its task.")
    return "\n".join(lines)


def speed_tactile(root: Path) -> str:
    """One DIGIT pressed by a sphere (per image size and collision shape), then each task's frames under
    the exploring policy."""
    record = _record(root, "tactile")
    spheres = [r for r in record["rows"] if "env_id" not in r]
    tasks = [r for r in record["rows"] if "env_id" in r]
    lines = ["| size | sphere as | contact ms/frame | contact fps (CPU fps) | no-contact fps | rays/frame |",
             "|---|---|---|---|---|---|"]
    for r in spheres:
        lines.append(f"| {r['width']}x{r['height']} | {r['object']} | {r['contact_ms']:.2f} "
                     f"| {r['contact_fps']:.0f} ({r['contact_cpu_fps']:.0f}) | {r['no_contact_fps']:.0f} "
                     f"| {r['rays_per_contact_frame']:.0f} |")
    lines += ["", "| task | frames (in contact) | ms/frame median / p95 / max | run medians min-max (runs) "
              "| `DigitSensor()` ms median |", "|---|---|---|---|---|"]
    for r in tasks:
        a = r["all"]
        medians = r.get("run_medians_ms") or [a["median_ms"]]
        lines.append(f"| {short_task(r['env_id'])} | {r['frames']} ({r['contact_ratio']:.0%}) "
                     f"| {_f(a['median_ms'], 3)} / {_f(a['p95_ms'], 3)} / {_f(a['max_ms'], 2)} "
                     f"| {_f(min(medians), 3)}-{_f(max(medians), 3)} ({len(medians)}) "
                     f"| {_f(r['construction']['median_ms'], 2)} |")
    lines += ["", f"CPU time of the rendering thread, 320x240 unless stated. {provenance(record)}"]
    return "\n".join(lines)


def speed_detector(root: Path) -> str:
    """The paper's change detector per frame."""
    record = _record(root, "detector")
    lines = ["| frame | frames | ms/frame median | ms/frame best block | first call [s] |", "|---|---|---|---|---|"]
    for r in record["rows"]:
        lines.append(f"| {r['width']}x{r['height']} | {r['frames']} | {r['ms_per_frame']:.3f} "
                     f"| {r['ms_per_frame_min']:.3f} | {r['first_call_s']:.3f} |")
    lines += ["", provenance(record)]
    return "\n".join(lines)


def _versus_table(record: dict[str, Any], base_name: str, other_name: str) -> str:
    """A ``vt-gym bench env --versus`` record as a table: each row's step time in both configurations, their ratio."""
    w = record["workload"]
    rows = record["rows"]
    base = [r for r in rows if not r["env_kwargs"]]
    other = {(r["env_id"], r["policy"], r["tactile"]): r for r in rows if r["env_kwargs"]}
    lines = [f"| task | policy | ms/step {base_name} | ms/step {other_name} | {other_name} / {base_name} |",
             "|---|---|---|---|---|"]
    for r in base:
        g = other[(r["env_id"], r["policy"], r["tactile"])]
        lines.append(f"| {short_task(r['env_id'])} | {r['policy']} | {_f(r['ms_per_step'], 2)} "
                     f"| {_f(g['ms_per_step'], 2)} | {g['ms_per_step'] / r['ms_per_step']:.2f} |")
    versus = " ".join(f"{k}={v}" for k, v in w["versus_kwargs"].items())
    runs = "one run" if w["repeat"] == 1 else f"the median of {w['repeat']} runs"
    lines += ["", f"Both DIGITs on, {w['simulated_s_per_run']:g} simulated s per run, {runs} of each configuration, "
              f"taken in turn ({other_name} = {versus}). {provenance(record)}"]
    return "\n".join(lines)


def speed_franka_grasp(root: Path) -> str:
    """The same tasks and workloads timed with the shipped gripper (a move, 30 solver iterations) and with the Franka
    Hand's grasp and the converged contact solve (opt-in), run by run in turn (``vt-gym bench env --versus``)."""
    return _versus_table(_record(root, "gripper_grasp"), "move", "grasp")


def speed_stick_band(root: Path) -> str:
    """The FEM tasks timed with the pads' stick band (the default) and without it (PyBullet's friction alone)."""
    return _versus_table(_record(root, "stick_band"), "band", "no band")


def speed_grip_pole_rings(root: Path) -> str:
    """The detach tasks timed on the coarse meshes at 1/720 s (the defaults when it ran) and ringed around the grip
    poles at 1/1440 s (the defaults since), run by run in turn."""
    return _versus_table(_record(root, "grip_pole_rings"), "coarse, 1/720 s", "ringed, 1/1440 s")


def speed_bunch_grip_pole_rings(root: Path) -> str:
    """The bunch timed with its coarse berries (the default) and ringed around their grip poles (opt-in), run by run
    in turn."""
    return _versus_table(_record(root, "bunch_grip_pole_rings"), "coarse", "ringed")


def speed_bunch_time_step(root: Path) -> str:
    """The bunch timed at its 1/1440 s physics step (the default) and at the detach tasks' 1/720 s, run by run in
    turn: what the finer step its stability needs costs."""
    return _versus_table(_record(root, "bunch_time_step"), "1/1440 s", "1/720 s")


def fem_profile_summary(row: dict[str, Any]) -> dict[str, float]:
    """A ``vt-gym bench fem`` row's windows pooled: means per control step and per physics substep, and the CR
    solve's share of the profiled substep; {} for a row without a window."""
    windows = row["windows"]
    if not windows:
        return {}

    def mean(key: str) -> float:
        return sum(w[key] for w in windows) / len(windows)

    solves = sum(w["cr_solves"] for w in windows)
    return {
        "env_step_ms": mean("env_step_ms"),
        "physics_ms_per_control_step": mean("physics_ms_per_control_step"),
        "profiled_step_ms_per_substep": mean("profiled_step_ms_per_substep"),
        "cr_ms_per_substep": mean("cr_ms_per_substep"),
        "collision_ms_per_substep": mean("collision_ms_per_substep"),
        "cr_share": mean("cr_ms_per_substep") / mean("profiled_step_ms_per_substep"),
        "cr_iterations_mean": (sum(w["cr_iterations_mean"] * w["cr_solves"] for w in windows) / solves
                               if solves else 0.0),
        "cr_solves_at_cap_share": sum(w["cr_solves_at_cap"] for w in windows) / solves if solves else 0.0,
        "pad_contact_points_mean": sum(sum(w["pad_contact_points"]) / 2 for w in windows) / len(windows),
    }


def fem_profile_markdown(data: dict[str, Any]) -> str:
    """One row per configuration, fruit and workload: where its control step and its physics substep go."""
    lines = ["| configuration | fruit | policy | env.step [ms] | stepSimulation [ms per control step] | substep, "
             "profiled [ms] | CR solve [ms] (share) | CR iterations (at the cap) | soft-rigid collision [ms] | "
             "contact points per pad |", "|---" * 10 + "|"]
    for r in data["rows"]:
        s = fem_profile_summary(r)
        head = f"| {r['label']} | {short_task(r['env_id'])} | {r['policy']} |"
        if not s:
            lines.append(f"{head} ended at {r['ended_at_s']:.1f} s, before a window |" + " - |" * 6)
            continue
        lines.append(
            f"{head} {s['env_step_ms']:.1f} | {s['physics_ms_per_control_step']:.1f} "
            f"({100 * s['physics_ms_per_control_step'] / s['env_step_ms']:.0f} %) "
            f"| {s['profiled_step_ms_per_substep']:.3f} | {s['cr_ms_per_substep']:.3f} ({100 * s['cr_share']:.0f} %) "
            f"| {s['cr_iterations_mean']:.0f} ({100 * s['cr_solves_at_cap_share']:.0f} %) "
            f"| {s['collision_ms_per_substep']:.3f} | {s['pad_contact_points_mean']:.1f} |")
    return "\n".join(lines)


def speed_fem_profile(root: Path) -> str:
    """The docs block ``speed-fem-profile`` (benchmarks/fem_profile.json, ``vt-gym bench fem``)."""
    record = _record(root, "fem_profile")
    w = record["workload"]
    starts = "; ".join(f"{policy} at {', '.join(f'{s:g}' for s in times)} s"
                       for policy, times in w["window_starts_s"].items())
    configurations = {r["label"]: " ".join(f"{k}={v}" for k, v in r["env_kwargs"].items()) or "the defaults"
                      for r in record["rows"]}
    configured = "; ".join(f"{label}: {kwargs}" for label, kwargs in configurations.items())
    return "\n".join([
        fem_profile_markdown(record), "",
        f"Seed {record['rows'][0]['seed']}, both DIGITs on. Windows of {w['window_steps']} control steps ({starts} of "
        f"simulated time), each timed unprofiled (env.step, stepSimulation) and then profiled for as many steps "
        f"(Bullet's timers: a substep's inclusive time, its conjugate-residual solve and the soft-rigid collision "
        f"pass); the contact points per pad are those at a window's end, averaged over the windows. Bullet's CR "
        f"solver stops at {w['cr_iteration_cap']} iterations. Configurations ({configured}), each measured by "
        f"`vt-gym bench fem [--label L --env-kwarg K=V ...] --out benchmarks/fem_profile.json`; the last: "
        f"{provenance(record)}"])
