"""TACTO's frames of the contacts of docs/digit.md, rendered by TACTO itself (run in an environment with TACTO).

    python3 -m venv /tmp/tacto-venv && /tmp/tacto-venv/bin/pip install tacto "networkx>=2.6" "PyOpenGL==3.1.7"
    PYOPENGL_PLATFORM=egl /tmp/tacto-venv/bin/python docs/digit/tacto_frames.py

TACTO (github.com/facebookresearch/tacto, MIT) renders a depth map of the gel with its three LEDs in pyrender
(``Renderer.render_from_depth``), adds half the change to its real DIGIT background (the capture vt-gym ships,
vt_gym/tactile/data) and its Gaussian noise (std 7). The contacts are vt_gym.tactile.press_fields' formulas on
TACTO's gel grid (20 mm across the 240 columns, 30 mm along the 320 rows). Writes, next to this file, uint8 RGB PNGs
in TACTO's portrait orientation: tacto_<contact>.png (noise-free, for the figure) and tacto_ball4mm_press<k>.png
(with TACTO's noise, seeded: the ball presses the shipped profile ``tacto_digit`` is calibrated on).
"""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

import cv2  # noqa: E402
import numpy as np  # noqa: E402

np.float = float  # TACTO 0.0.3 still uses the alias NumPy removed in 1.24

import tacto  # noqa: E402

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
_spec = importlib.util.spec_from_file_location("press_fields", ROOT / "vt_gym" / "tactile" / "press_fields.py")
press_fields = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(press_fields)

WIDTH, HEIGHT = 240, 320  # TACTO's DIGIT image, portrait
# contact name -> field on TACTO's gel grid; the same shapes as docs/digit.md's figure (vt_gym.bench.optics_bench)
CONTACTS = {
    "ball": lambda x, y: press_fields.ball(x, y, 0.01, 0.0015),
    "flat": lambda x, y: press_fields.flat_punch(x, y, 0.002, half_size_m=(0.005, 0.006)),
    "ridged_0.2mm": lambda x, y: press_fields.ridged_plug(x, y, 0.0002, half_size_m=(0.005, 0.006)),
    "ridged_1.0mm": lambda x, y: press_fields.ridged_plug(x, y, 0.001, half_size_m=(0.005, 0.006)),
}
# ball presses for the calibration: radius 4 mm, (centre in gel x, y, depth), metres
BALL_RADIUS_M = 0.004
PRESSES = [((0.0, 0.0), 0.0005), ((0.002, -0.003), 0.001), ((-0.002, 0.004), 0.0015)]


def main() -> None:
    background = cv2.imread(str(ROOT / "vt_gym" / "tactile" / "data" / "tacto_bg_digit_240_320.jpg"))
    renderer = tacto.Renderer(width=WIDTH, height=HEIGHT, background=background,
                              config_path=tacto.get_digit_config_path())
    # TACTO's gel: columns along its y (20 mm), rows along its z (30 mm); our x runs along the rows here so that
    # the ridges and the punch are turned with the image (vt_gym turns TACTO's frames 90 degrees clockwise).
    cols = np.linspace(-0.01, 0.01, WIDTH)
    rows = np.linspace(-0.015, 0.015, HEIGHT)
    y, x = np.meshgrid(cols, -rows)  # gel x against TACTO's rows (turned clockwise: its bottom row is our left column)
    for name, field in CONTACTS.items():
        color, _ = renderer.render_from_depth(field(x, y).astype(np.float64), noise=False)
        cv2.imwrite(str(HERE / f"tacto_{name}.png"), color[..., ::-1])
    np.random.seed(0)  # TACTO draws its noise from NumPy's global generator
    for k, (centre, depth) in enumerate(PRESSES):
        field = press_fields.ball(x, y, BALL_RADIUS_M, depth, centre)
        color, _ = renderer.render_from_depth(field.astype(np.float64), noise=True)
        cv2.imwrite(str(HERE / f"tacto_ball4mm_press{k}.png"), color[..., ::-1])
    color, _ = renderer.render_from_depth(np.zeros((HEIGHT, WIDTH)), noise=False)
    cv2.imwrite(str(HERE / "tacto_no_contact.png"), color[..., ::-1])


if __name__ == "__main__":
    main()
