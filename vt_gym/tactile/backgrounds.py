"""No-contact images from captures: the real DIGIT frame shipped with vt-gym or a user's own, fitted to the image size.

A DIGIT streams portrait frames (240 x 320, width x height: TACTO's capture); vt-gym's image is landscape with its
columns along the gel's long side (24 x 18 mm). A portrait capture for a landscape image is turned 90 degrees
clockwise (cv2.ROTATE_90_CLOCKWISE: the capture's top row becomes the image's right column; a choice, the camera's
mounting relative to our gel frame is not known), then resized to the image size when it differs (INTER_AREA to
shrink, INTER_LINEAR to enlarge). Licence and attribution of the shipped capture: vt_gym/tactile/data/README.md.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

DATA_DIR = Path(__file__).resolve().parent / "data"
DIGIT_CAPTURE = DATA_DIR / "tacto_bg_digit_240_320.jpg"


def capture_path(background: str) -> Path:
    """The file of a ``background`` value that is not "procedural": the shipped capture or a user's path."""
    return DIGIT_CAPTURE if background == "digit_capture" else Path(background).expanduser()


def read_image(path: str | Path) -> np.ndarray:
    """An image file as uint8 RGB (H, W, 3); a clear error if OpenCV cannot read it."""
    image = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if image is None:
        raise ValueError(f"cannot read the DIGIT background image {str(path)!r} (a PNG or JPEG file is expected)")
    return np.ascontiguousarray(image[..., ::-1])


def fit_to_size(image: np.ndarray, width: int, height: int) -> np.ndarray:
    """A capture turned to the image's orientation (portrait <-> landscape, see the module doc) and resized."""
    h, w = image.shape[:2]
    if (h > w) != (height > width) and h != w:
        image = cv2.rotate(image, cv2.ROTATE_90_CLOCKWISE)
        h, w = image.shape[:2]
    if (w, h) != (width, height):
        shrink = width * height < w * h
        image = cv2.resize(image, (width, height), interpolation=cv2.INTER_AREA if shrink else cv2.INTER_LINEAR)
    return np.ascontiguousarray(image)


def load_capture(background: str, width: int, height: int) -> np.ndarray:
    """The no-contact image of ``background`` ("digit_capture" or a path) at width x height, uint8 RGB."""
    return fit_to_size(read_image(capture_path(background)), width, height)
