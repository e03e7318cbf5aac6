"""``vt-gym calibrate-digit``: fit the simulated DIGIT's optics to a real one and write a named profile.

    vt-gym calibrate-digit --background capture.png [--background capture2.png ...]
                           [--press img1.png --press img2.png --ball-radius-m 0.004] --name mydigit [--force]

writes ``mydigit.toml`` and ``mydigit.png`` into the profile folder (vt_gym.tactile.profiles: $VT_GYM_DIGIT_PROFILES
or ~/.config/vt-gym/digits, or ``--out``); ``gym.make(id, tactile_profile="mydigit")`` then uses it. The fit is
vt_gym.tactile.calibration's.
"""

from __future__ import annotations

import argparse
import shlex
from pathlib import Path

import cv2


def add_parser(sub: argparse._SubParsersAction) -> None:
    cd = sub.add_parser("calibrate-digit", help="fit the DIGIT optics to your sensor's captures; write a profile "
                                                "that gym.make(..., tactile_profile=NAME) loads")
    cd.add_argument("--background", type=Path, action="append", required=True, metavar="IMAGE",
                    help="a no-contact capture (repeat: their mean is the background, their spread the noise std)")
    cd.add_argument("--press", type=Path, action="append", default=[], metavar="IMAGE",
                    help="a capture of a ball pressed into the gel (repeatable); fits the shading gain")
    cd.add_argument("--reference", type=Path, metavar="IMAGE",
                    help="the no-contact frame the presses are compared with (default: the background)")
    cd.add_argument("--ball-radius-m", type=float, help="radius of the pressed ball, m (needed with --press)")
    cd.add_argument("--name", required=True, help="profile name (letters, digits, _ - .)")
    cd.add_argument("--out", type=Path, help="folder to write to (default: the user's profile folder)")
    cd.add_argument("--force", action="store_true", help="overwrite an existing profile of that name")
    cd.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from vt_gym.tactile.backgrounds import read_image
    from vt_gym.tactile.calibration import calibrate
    from vt_gym.tactile.profiles import check_name, profile_text, user_dir

    name = check_name(args.name, "--name")
    folder = args.out or user_dir()
    toml_path, image_path = folder / f"{name}.toml", folder / f"{name}.png"
    existing = [str(p) for p in (toml_path, image_path) if p.exists()]
    if existing and not args.force:
        raise FileExistsError(f"{', '.join(existing)} exists; pass --force to overwrite")
    if args.press and args.ball_radius_m is None:
        raise ValueError("--press needs --ball-radius-m (the pressed ball's radius in metres)")
    result = calibrate([read_image(p) for p in args.background], [read_image(p) for p in args.press],
                       args.ball_radius_m, reference=None if args.reference is None else read_image(args.reference))
    folder.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(image_path), result.background[..., ::-1]):
        raise ValueError(f"cannot write {image_path}")
    command = "vt-gym calibrate-digit " + " ".join(
        [f"--background {shlex.quote(str(p))}" for p in args.background]
        + [f"--press {shlex.quote(str(p))}" for p in args.press]
        + ([f"--reference {shlex.quote(str(args.reference))}"] if args.reference is not None else [])
        + ([f"--ball-radius-m {args.ball_radius_m:g}"] if args.ball_radius_m is not None else [])
        + [f"--name {name}"])
    calibration = {
        "backgrounds": [str(p) for p in args.background],
        "presses": [str(p) for p in args.press],
        "reference": str(args.reference or ""),
        "ball_radius_m": args.ball_radius_m if args.ball_radius_m is not None else 0.0,
        "press_depths_m": [fit.depth_m for fit in result.presses],
        "press_gains": [fit.gain for fit in result.presses],
        "noise_std_estimated": result.noise_std is not None,
    }
    header = (f"DIGIT profile {name!r}, written by (docs/digit.md):\n  {command}\n"
              "Values fitted to the captures above (vt_gym.tactile.calibration); other DigitConfig fields keep "
              "their defaults.")
    digit = {"background": image_path.name, **result.digit_values()}
    toml_path.write_text(profile_text(digit, calibration, header))
    print(f"wrote {toml_path} and {image_path}")
    for key, value in digit.items():
        print(f"  {key} = {value}")
    if result.noise_std is None:
        print("  noise_std: not estimated (one capture shows no temporal noise); the default is kept")
    return 0
