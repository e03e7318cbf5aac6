"""Generated blocks in the docs' Markdown: ``<!-- generated: NAME -->`` ... ``<!-- end generated -->``.

``vt-gym docs`` rewrites every block from the committed data; ``vt-gym docs --check`` lists the blocks that differ
(tests/test_docs.py runs it), so a table in the docs cannot drift from the files it reports.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from vt_gym.reporting import (
    bunch_tables,
    contact_tables,
    drift_tables,
    grip_tables,
    optics_tables,
    results_tables,
    speed_tables,
    touch_stop_tables,
)
from vt_gym.specs.labels import fitted_and_predicted_markdown

BLOCK = re.compile(r"(<!-- generated: (?P<name>[\w-]+) -->\n)(?P<body>.*?)(<!-- end generated -->)", re.DOTALL)
DOC_GLOBS = ("README.md", "docs/**/*.md")


def fitted_and_predicted(root: Path) -> str:
    """The docs' list of fitted and predicted values, from the labels in envs/*.toml and baselines/*.toml."""
    return fitted_and_predicted_markdown()


GENERATORS: dict[str, Callable[[Path], str]] = {
    "table1": results_tables.table1,
    "table1-fidelity": results_tables.table1_fidelity,
    "table1-gel-models": results_tables.table1_gel_models,
    "table1-franka-grasp": results_tables.table1_franka_grasp,
    "table1-franka-grasp-ringed": results_tables.table1_franka_grasp_ringed,
    "table1-franka-grasp-width": results_tables.table1_franka_grasp_width,
    "table1-move-converged-solve": results_tables.table1_move_converged_solve,
    "table1-touch-stop-latency": touch_stop_tables.table1_touch_stop_latency,
    "compression-from-contact": touch_stop_tables.compression_from_contact,
    "table1-grip-pole-rings": results_tables.table1_grip_pole_rings,
    "table1-fruit-meshes": results_tables.table1_fruit_meshes,
    "robustness-franka-grasp": results_tables.robustness_franka_grasp,
    "robustness-franka-grasp-width": results_tables.robustness_franka_grasp_width,
    "robustness-move-converged-solve": results_tables.robustness_move_converged_solve,
    "robustness-rigid": results_tables.robustness_rigid,
    "robustness-fruits": results_tables.robustness_fruits,
    "robustness-summary": results_tables.robustness_summary,
    "bunch-stability": results_tables.bunch_stability,
    "bunch-time-step": results_tables.bunch_time_step,
    "bunch-ringed-berries": bunch_tables.bunch_ringed_berries,
    "detection": results_tables.detection,
    "detection-sweep": results_tables.detection_sweep,
    "detection-ratios": results_tables.detection_ratios,
    "detection-franka-grasp": results_tables.detection_franka_grasp,
    "detection-ratios-franka-grasp": results_tables.detection_ratios_franka_grasp,
    "learned": results_tables.learned,
    "learned-franka-grasp": results_tables.learned_franka_grasp,
    "shipped-models": results_tables.shipped_models,
    "speed-env": speed_tables.speed_env,
    "speed-tactile": speed_tables.speed_tactile,
    "speed-detector": speed_tables.speed_detector,
    "speed-franka-grasp": speed_tables.speed_franka_grasp,
    "speed-stick-band": speed_tables.speed_stick_band,
    "speed-bunch-time-step": speed_tables.speed_bunch_time_step,
    "speed-grip-pole-rings": speed_tables.speed_grip_pole_rings,
    "speed-bunch-grip-pole-rings": speed_tables.speed_bunch_grip_pole_rings,
    "speed-fem-profile": speed_tables.speed_fem_profile,
    "held-drift": drift_tables.held_drift,
    "contact": contact_tables.contact,
    "grip-force": grip_tables.grip,
    "fitted-and-predicted": fitted_and_predicted,
    "digit-optics": optics_tables.docs_block,
}


@dataclass(frozen=True)
class BlockDiff:
    path: Path
    name: str
    reason: str


def doc_files(root: Path) -> list[Path]:
    return sorted({p for pattern in DOC_GLOBS for p in root.glob(pattern) if p.is_file()})


def render(root: Path, name: str) -> str:
    """A block's body as the generator produces it now (ends with a newline)."""
    if name not in GENERATORS:
        raise KeyError(f"unknown generated block {name!r}; known: {sorted(GENERATORS)}")
    return GENERATORS[name](root).rstrip("\n") + "\n"


def blocks(text: str) -> list[tuple[str, str]]:
    """(name, body) of every generated block in ``text``."""
    return [(m["name"], m["body"]) for m in BLOCK.finditer(text)]


def update_text(root: Path, text: str) -> str:
    return BLOCK.sub(lambda m: m.group(1) + render(root, m["name"]) + m.group(4), text)


def check(root: Path) -> list[BlockDiff]:
    """Every generated block of the docs whose body differs from what its generator produces now."""
    diffs = []
    for path in doc_files(root):
        for name, body in blocks(path.read_text()):
            try:
                expected = render(root, name)
            except (KeyError, RuntimeError, OSError) as exc:
                diffs.append(BlockDiff(path.relative_to(root), name, f"cannot generate: {exc}"))
                continue
            if body != expected:
                diffs.append(BlockDiff(path.relative_to(root), name, "differs from the data"))
    return diffs


def update(root: Path) -> list[Path]:
    """Rewrite every generated block in place; the files that changed."""
    changed = []
    for path in doc_files(root):
        text = path.read_text()
        new = update_text(root, text)
        if new != text:
            path.write_text(new)
            changed.append(path.relative_to(root))
    return changed


def default_root() -> Path:
    """The checkout this package was imported from (docs and data live beside vt_gym/)."""
    return Path(__file__).resolve().parents[2]
