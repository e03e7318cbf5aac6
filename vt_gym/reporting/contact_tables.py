"""Markdown tables of the committed contact measurements (benchmarks/contact.json, ``vt-gym bench contact``).

One row per object and measured configuration (``--label``), so that the shipped model and an opt-in one stand side
by side against issue 25's targets; then the pressed sphere beside the elastic-layer law.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from vt_gym.reporting.data import read_json, short_task

CONTACT_FILE = "benchmarks/contact.json"
OBJECT_TARGETS = ("target", "", "> 0 and <= 0.3", "within one step", "0.9-1.1", "< 2 %")


def _pair(values: Sequence[float | None], fmt: str, scale: float = 1.0) -> str:
    return " / ".join("-" if v is None else format(v * scale if scale != 1.0 else v, fmt) for v in values)


def _lag(o: dict[str, Any]) -> str:
    s, n = o["imprint_minus_force_s"], o["imprint_minus_force_steps"]
    if all(v is None for v in n):
        return "-"
    return f"{_pair(s, '+.2f')} s ({_pair(n, '+d')})"


def _ratios(o: dict[str, Any]) -> str:
    return " / ".join("-" if m["ratio_left_right"] is None else f"{m['ratio_left_right']:.2f}"
                      for m in o["equal_force"])


def _saturation(o: dict[str, Any]) -> str:
    s = o["saturation"]
    where = f"at {s['grip_n']:.1f} N" if s["reached_target"] else f"highest grip {s['grip_n']:.1f} N"
    return f"{_pair(s['fraction'], '.1f', 100.0)} % ({where})"


def objects_table(record: dict[str, Any]) -> str:
    """Per object and configuration: touch force, imprint vs force, indentation ratio, saturated pixels."""
    levels = record["rows"][0]["objects"][0]["equal_force"] if record["rows"] and record["rows"][0]["objects"] else []
    level_text = " / ".join(f"{m['force_n']:g}" for m in levels)
    lines = [f"| object | configuration | pad force at touch L / R [N] | first imprint - first force L / R "
             f"| max indentation L / R at equal force ({level_text} N) | saturated pixels L / R, 8 N grip |",
             "|---|---|---|---|---|---|", "| " + " | ".join(OBJECT_TARGETS) + " |"]
    by_object: dict[str, list[tuple[str, dict[str, Any]]]] = {}
    for configuration in record["rows"]:
        for o in configuration["objects"]:
            by_object.setdefault(o["env_id"], []).append((configuration["label"], o))
    for env_id, entries in by_object.items():
        for label, o in entries:
            lines.append(f"| {short_task(env_id)} | {label} | {_pair(o['touch_force_n'], '.2f')} | {_lag(o)} "
                         f"| {_ratios(o)} | {_saturation(o)} |")
    return "\n".join(lines)


def sphere_table(record: dict[str, Any]) -> str:
    """The pressed sphere per push and configuration, measured beside the law."""
    lines = ["| push [N] | configuration | force [N] | max indentation [mm] | law [mm] | measured / law "
             "| contact radius [mm] | law [mm] | measured / law | saturated pixels |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    configurations, same_press = [], []
    for c in record["rows"]:
        if not c.get("sphere"):
            continue
        # a configuration whose kwargs the press leaves out (an object parameter) pressed what another one did
        kwargs = c["sphere"].get("env_kwargs", c["env_kwargs"])
        twin = next((d for d in configurations if d["sphere"].get("env_kwargs", d["env_kwargs"]) == kwargs), None)
        if twin is None:
            configurations.append(c)
        else:
            same_press.append(f"- {c['label']}: the same press as {twin['label']} (the sphere's task takes "
                              f"none of its other kwargs).")
    if not configurations:
        return "\n".join(lines)
    for k in range(len(configurations[0]["sphere"]["rows"])):
        for c in configurations:
            r = c["sphere"]["rows"][k]
            lines.append(
                f"| {r['push_n']:g} | {c['label']} | {r['force_n']:.2f} | {r['max_depth_m'] * 1e3:.3f} "
                f"| {r['law_depth_m'] * 1e3:.3f} | {_pair([r['depth_ratio']], '.2f')} | {r['radius_m'] * 1e3:.2f} "
                f"| {r['law_radius_m'] * 1e3:.2f} | {_pair([r['radius_ratio']], '.2f')} "
                f"| {r['saturated_fraction'] * 100:.1f} % |")
    lines.append("")
    for c in configurations:
        s = c["sphere"]
        lines.append(f"- {c['label']}: law with E = {s['young_modulus_pa'] / 1e6:g} MPa, nu = {s['poisson_ratio']:g}, "
                     f"E* = {s['effective_modulus_pa'] / 1e6:.3f} MPa, t = {s['gel_thickness_m'] * 1e3:g} mm, "
                     f"R = {s['sphere_radius_m'] * 1e3:g} mm{_dome_text(s)}; pressed into the left DIGIT of "
                     f"{short_task(s['env_id'])}'s hand.")
    return "\n".join(lines + same_press)


def _provenance(c: dict[str, Any]) -> str:
    m = c["machine"]
    load = c.get("load_average_at_start")
    load_text = f"load average {load[0]:.1f} at start" if load else "load not recorded"
    kwargs = ", ".join(f"`{k}={v}`" for k, v in c["env_kwargs"].items()) or "none (the defaults when measured)"
    note = f"; {c['load']}" if c.get("load") else ""
    return (f"- {c['label']}: env kwargs {kwargs}; seed {c['seed']}. `{c['command']}`, {c['date_utc'][:10]}: "
            f"{m['cpu_model']}, {m['cores']} cores, pybullet {m['pybullet']}; "
            f"{load_text}{note}.")


def contact_markdown(record: dict[str, Any]) -> str:
    return "\n".join([objects_table(record), "", sphere_table(record), "",
                      "Configurations:", "", *(_provenance(c) for c in record["rows"])])


def contact(root: Path) -> str:
    """The docs' contact block, from benchmarks/contact.json."""
    return contact_markdown(read_json(root / CONTACT_FILE))


def _dome_text(sphere: dict) -> str:
    """The radius the law used when the gel is domed (1 / R = 1 / R_sphere + 1 / R_dome), if it differs."""
    radius = sphere.get("law_radius_of_curvature_m", sphere["sphere_radius_m"])
    if abs(radius - sphere["sphere_radius_m"]) < 1e-12:
        return ""
    return f" (with the gel's dome: R = {radius * 1e3:.2f} mm)"
