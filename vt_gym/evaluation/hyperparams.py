"""RL-Zoo style hyperparameter files (baselines/sb3/<algo>.yml): a ``default`` section and optional per-env-id ones.

PyYAML is used when installed; SB3 does not depend on it, so a small reader of the YAML subset our files use
(nested block mappings, scalars, inline ``[a, b]`` lists, ``#`` comments) stands in for it. A test checks that both
read our files identically. Unlike RL Zoo, an env section is merged over ``default`` (one place per shared value).
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from vt_gym.assets import asset_path

_INT = re.compile(r"^[-+]?[0-9]+$")
_FLOAT = re.compile(r"^[-+]?([0-9]+\.[0-9]*|\.[0-9]+)([eE][-+]?[0-9]+)?$")


def hyperparams_path(algo: str) -> Path:
    return asset_path("baselines", "sb3", f"{algo}.yml")


def load_yaml(path: str | Path, *, use_pyyaml: bool = True) -> dict[str, Any]:
    text = Path(path).read_text()
    if use_pyyaml:
        try:
            import yaml
        except ImportError:
            pass
        else:
            return yaml.safe_load(text) or {}
    return parse_yaml_subset(text, str(path))


def parse_yaml_subset(text: str, source: str = "<yaml>") -> dict[str, Any]:
    """Block mappings by indentation, plain/quoted scalars and flow lists of scalars; anything else is an error."""
    root: dict[str, Any] = {}
    stack: list[tuple[int, dict[str, Any]]] = [(-1, root)]
    for lineno, raw in enumerate(text.splitlines(), 1):
        line = _strip_comment(raw).rstrip()
        if not line.strip():
            continue
        indent = len(line) - len(line.lstrip(" "))
        key, sep, value = line.strip().partition(":")
        if not sep or not key:
            raise ValueError(f"{source}:{lineno}: expected 'key: value', got {raw.strip()!r}")
        while indent <= stack[-1][0]:
            stack.pop()
        parent = stack[-1][1]
        key = _scalar(key.strip())
        value = value.strip()
        if value:
            parent[key] = _value(value, source, lineno)
        else:
            parent[key] = {}
            stack.append((indent, parent[key]))
    return root


def _strip_comment(line: str) -> str:
    quote = None
    for i, ch in enumerate(line):
        if ch in "'\"" and quote in (None, ch):
            quote = None if quote else ch
        elif ch == "#" and quote is None and (i == 0 or line[i - 1] in " \t"):
            return line[:i]
    return line


def _value(text: str, source: str, lineno: int) -> Any:
    if text.startswith("["):
        if not text.endswith("]"):
            raise ValueError(f"{source}:{lineno}: unterminated list {text!r}")
        inner = text[1:-1].strip()
        return [_scalar(v.strip()) for v in inner.split(",")] if inner else []
    if text.startswith(("{", "&", "*", "!", "|", ">")):
        raise ValueError(f"{source}:{lineno}: YAML feature not supported by the fallback reader: {text!r}")
    return _scalar(text)


def _scalar(text: str) -> Any:
    if len(text) >= 2 and text[0] == text[-1] and text[0] in "'\"":
        return text[1:-1]
    low = text.lower()
    if low in ("null", "~", ""):
        return None
    if low in ("true", "false"):
        return low == "true"
    if _INT.match(text):
        return int(text)
    if _FLOAT.match(text):
        return float(text)
    return text


def _merge(base: Mapping[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, Mapping) and isinstance(out.get(k), Mapping) else v
    return out


def hyperparams_for(algo: str, env_id: str, path: str | Path | None = None) -> dict[str, Any]:
    """``default`` merged with the ``env_id`` section (if any) of baselines/sb3/<algo>.yml (or ``path``)."""
    data = load_yaml(path or hyperparams_path(algo))
    unknown_top = [k for k in data if k != "default" and not str(k).startswith("vt_gym/")]
    if unknown_top:
        raise ValueError(f"{path or hyperparams_path(algo)}: sections must be 'default' or env ids, got {unknown_top}")
    return _merge(data.get("default") or {}, data.get(env_id) or {})
