"""Calibrated DIGIT profiles: a TOML file of DigitConfig values (and the no-contact image beside it), loaded by name.

``vt-gym calibrate-digit ... --name mydigit`` writes ``mydigit.toml`` and ``mydigit.png`` into the user's profile
folder; ``gym.make(id, tactile_profile="mydigit")`` (or ``DigitConfig.create(profile="mydigit")``) loads it. A name is
looked up in the user's folder first (``$VT_GYM_DIGIT_PROFILES``, else ``$XDG_CONFIG_HOME/vt-gym/digits``, else
``~/.config/vt-gym/digits``), then among the profiles shipped in vt_gym/tactile/data/profiles.

File format: a ``[digit]`` table of DigitConfig field names and values (``background`` relative to the file's
folder), and a ``[calibration]`` table recording how it was made (read by people, not by the loader).
"""

from __future__ import annotations

import json
import os
import re
import sys
from pathlib import Path
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

PROFILES_ENV = "VT_GYM_DIGIT_PROFILES"
SHIPPED_DIR = Path(__file__).resolve().parent / "data" / "profiles"
NAME_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")


def user_dir() -> Path:
    """The folder ``calibrate-digit`` writes to and the loader looks in first."""
    if os.environ.get(PROFILES_ENV):
        return Path(os.environ[PROFILES_ENV]).expanduser()
    config_home = os.environ.get("XDG_CONFIG_HOME") or Path.home() / ".config"
    return Path(config_home) / "vt-gym" / "digits"


def search_dirs() -> tuple[Path, ...]:
    return (user_dir(), SHIPPED_DIR)


def available() -> dict[str, Path]:
    """Every profile found, name -> file (a user's profile hides a shipped one of the same name)."""
    found: dict[str, Path] = {}
    for folder in reversed(search_dirs()):
        if folder.is_dir():
            found.update({path.stem: path for path in sorted(folder.glob("*.toml"))})
    return dict(sorted(found.items()))


def check_name(name: Any, what: str = "name") -> str:
    if not isinstance(name, str) or not NAME_PATTERN.match(name):
        raise ValueError(f"{what} must be a profile name of letters, digits, '_', '-' or '.' (at most 64, not "
                         f"starting with '.', '_' or '-'), got {name!r}")
    return name


def find_profile(name: str, what: str = "profile") -> Path:
    """The file of profile ``name``; an unknown name raises ValueError listing the profiles found and where."""
    check_name(name, what)
    for folder in search_dirs():
        path = folder / f"{name}.toml"
        if path.is_file():
            return path
    found = ", ".join(available()) or "none"
    raise ValueError(f"{what}: no DIGIT profile named {name!r} in {', '.join(str(d) for d in search_dirs())}; "
                     f"profiles found: {found} (write one with `vt-gym calibrate-digit --name {name} ...`)")


def load_profile(name: str, what: str = "profile") -> dict[str, Any]:
    """The DigitConfig values of profile ``name`` (``background`` made absolute), without ``profile`` itself."""
    path = find_profile(name, what)
    with path.open("rb") as handle:
        data = tomllib.load(handle)
    values = dict(data.get("digit", {}))
    if not values:
        raise ValueError(f"{what}: DIGIT profile {path} has no [digit] table")
    values.pop("profile", None)
    background = values.get("background")
    if isinstance(background, str) and background not in ("procedural", "digit_capture"):
        values["background"] = str((path.parent / background).resolve())
    return values


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(float(value)) if isinstance(value, float) else str(value)
    if isinstance(value, str):
        return json.dumps(value)  # a TOML basic string for these texts
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {value!r} to a profile")


def profile_text(digit: dict[str, Any], calibration: dict[str, Any], header: str) -> str:
    """The TOML text of a profile: a comment header, [digit] and [calibration]."""
    lines = [f"# {line}" if line else "#" for line in header.splitlines()]
    lines += ["", "[digit]"] + [f"{key} = {_toml_value(value)}" for key, value in digit.items()]
    lines += ["", "[calibration]"] + [f"{key} = {_toml_value(value)}" for key, value in calibration.items()]
    return "\n".join(lines) + "\n"
