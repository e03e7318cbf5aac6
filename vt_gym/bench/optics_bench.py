"""The optics measured on known contacts: saturated pixels, ridge contrast against press depth, time per frame, and the
figure of our frames next to TACTO's (docs/digit.md).

    vt-gym bench optics --out docs/digit/optics_measurements.json

renders vt_gym.tactile.press_fields' contacts on the full sample grid with each optics model (``MODELS``); the bench
file holds the measurements (one row) with the machine and the date, and ``optics_figure.png`` is written beside it
(with TACTO's committed frames, docs/digit/tacto_*.png, written by docs/digit/tacto_frames.py). Times are the optics
alone (smoothing, shading, noise), not the contact geometry.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from vt_gym.bench.contact_bench import saturated_fraction
from vt_gym.tactile import press_fields
from vt_gym.tactile.backgrounds import fit_to_size, read_image
from vt_gym.tactile.config import DigitConfig, ImageGrid
from vt_gym.tactile.optics import DigitOptics, NoiseBank, to_unsigned

MODELS: dict[str, dict[str, Any]] = {
    "default (lambert_brightness, procedural)": {},
    "slopes, procedural": {"shading": "slopes"},
    "profile tacto_digit (slopes, real capture)": {"profile": "tacto_digit"},
}
HALF_SIZE_M = (0.005, 0.006)  # the punch and plug faces, as in docs/digit/tacto_frames.py
CONTACTS = {
    "ball R 10 mm, 1.5 mm deep": lambda x, y: press_fields.ball(x, y, 0.01, 0.0015),
    "flat punch, 2 mm deep": lambda x, y: press_fields.flat_punch(x, y, 0.002, HALF_SIZE_M),
    "ridged plug (2 mm pitch), 1 mm deep": lambda x, y: press_fields.ridged_plug(x, y, 0.001, half_size_m=HALF_SIZE_M),
    "ridged plug (2 mm pitch), 2 mm deep": lambda x, y: press_fields.ridged_plug(x, y, 0.002, half_size_m=HALF_SIZE_M),
}
RIDGE_DEPTHS_M = (0.0001, 0.0002, 0.0003, 0.0005, 0.001, 0.002)
FIGURE_CONTACTS = {  # name in docs/digit/tacto_<name>.png -> field
    "ball": CONTACTS["ball R 10 mm, 1.5 mm deep"],
    "flat": CONTACTS["flat punch, 2 mm deep"],
    "ridged_0.2mm": lambda x, y: press_fields.ridged_plug(x, y, 0.0002, half_size_m=HALF_SIZE_M),
    "ridged_1.0mm": CONTACTS["ridged plug (2 mm pitch), 1 mm deep"],
}


class Bench:
    """One optics model at 320x240 on its full sample grid."""

    def __init__(self, **config: Any):
        self.config = DigitConfig.create(**config)
        self.grid = ImageGrid.build(320, 240, self.config)
        self.optics = DigitOptics(self.grid, self.config)
        self.noise = NoiseBank(320, 240, self.config, np.random.default_rng(0))
        self.x, self.y = np.meshgrid(self.grid.xs_m, self.grid.ys_m)

    def clean(self, field: np.ndarray) -> np.ndarray:
        return to_unsigned(self.optics.render(self.optics.smooth(field), 0, 0))

    def frame(self, field: np.ndarray) -> np.ndarray:
        return self.noise.apply(self.optics.render(self.optics.smooth(field), 0, 0))


def saturated_percent(frame: np.ndarray) -> float:
    """Share of pixels with a channel at 0 or 255, in percent (the contact bench's measure)."""
    return 100.0 * saturated_fraction(frame)


def ridge_contrast(bench: Bench, depth_m: float) -> float:
    """Std (levels, mean over channels) across the ridges of the noise-free colour change in the plug's central
    6 x 6 mm, averaged along the ridges."""
    field = press_fields.ridged_plug(bench.x, bench.y, depth_m, half_size_m=HALF_SIZE_M)
    change = bench.clean(field).astype(np.float64) - bench.optics.background
    window = change[120 - 40:120 + 40, 160 - 40:160 + 40]
    return float(window.mean(axis=0).std(axis=0).mean())


def ms_per_frame(bench: Bench, field: np.ndarray, frames: int = 500, repeats: int = 5) -> float:
    """The lowest of ``repeats`` medians over ``frames`` frames (CPU time: the machine is shared)."""
    medians = []
    for _ in range(repeats):
        times = []
        for _ in range(frames):
            t0 = time.process_time()
            bench.frame(field)
            times.append(time.process_time() - t0)
        medians.append(float(np.median(times)))
    return 1000.0 * min(medians)


def measure() -> dict[str, Any]:
    rows = {}
    for name, config in MODELS.items():
        bench = Bench(**config)
        fields = {contact: make(bench.x, bench.y) for contact, make in CONTACTS.items()}
        for field in fields.values():  # the compiled kernels loaded, the noise banks drawn
            bench.frame(field)
        rows[name] = {
            "config": config,
            "saturated_percent": {c: round(saturated_percent(bench.frame(f)), 2) for c, f in fields.items()},
            "ridge_contrast_levels": {f"{1000 * d:g} mm": round(ridge_contrast(bench, d), 2) for d in RIDGE_DEPTHS_M},
            "ms_per_frame": {c: round(ms_per_frame(bench, f), 3) for c, f in list(fields.items())[:2]},
        }
    return {"image": [320, 240], "models": rows}


def figure(tacto_dir: Path) -> np.ndarray:
    """Rows: the contacts; columns: our default optics, the tacto_digit profile, TACTO (its frame turned like our
    capture). Noise-free, 320x240 each, BGR for cv2.imwrite."""
    columns = [("vt-gym default", Bench()), ("vt-gym tacto_digit", Bench(profile="tacto_digit"))]
    rows = []
    for name, make in FIGURE_CONTACTS.items():
        tiles = [bench.clean(make(bench.x, bench.y)) for _, bench in columns]
        tiles.append(fit_to_size(read_image(tacto_dir / f"tacto_{name}.png"), 320, 240))
        rows.append(np.concatenate([np.pad(t, ((2, 2), (2, 2), (0, 0)), constant_values=255) for t in tiles], 1))
    image = np.ascontiguousarray(np.concatenate(rows, 0)[..., ::-1])
    for k, label in enumerate([c[0] for c in columns] + ["TACTO"]):
        cv2.putText(image, label, (8 + 324 * k, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (255, 255, 255), 1, cv2.LINE_AA)
    return image
