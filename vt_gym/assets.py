"""Find the data folders (urdf/, envs/, baselines/) in an installed wheel and in a source checkout alike.

A wheel carries them inside the package as ``vt_gym/_data/<folder>``; an editable install or a plain checkout
has them at the repository's top level next to ``vt_gym/``. One function hides the difference.
"""

from __future__ import annotations

from pathlib import Path

_PACKAGE_DIR = Path(__file__).resolve().parent
DATA_FOLDERS = ("urdf", "envs", "baselines")


def data_root(folder: str) -> Path:
    """The directory holding one of the shipped data folders."""
    if folder not in DATA_FOLDERS:
        raise ValueError(f"folder must be one of {DATA_FOLDERS}, got {folder!r}")
    for candidate in (_PACKAGE_DIR / "_data" / folder, _PACKAGE_DIR.parent / folder):
        if candidate.is_dir():
            return candidate
    raise FileNotFoundError(
        f"vt-gym data folder {folder!r} not found in {_PACKAGE_DIR / '_data'} or {_PACKAGE_DIR.parent}; "
        "reinstall the package"
    )


def asset_path(folder: str, *parts: str) -> Path:
    """Path of a shipped file, e.g. ``asset_path("urdf", "digit_fingers.urdf.xml")``; raises if it is missing."""
    path = data_root(folder).joinpath(*parts)
    if not path.exists():
        raise FileNotFoundError(f"vt-gym asset not found: {path}")
    return path
