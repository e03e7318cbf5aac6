"""RL Zoo hyperparameter files (baselines/sb3/<algo>.yml), read with the meaning rl_zoo3's ExperimentManager gives them.

One section per env id; ``default`` is only a fallback for an id without a section (RL Zoo merges nothing). Shared
values are YAML anchors and merge keys, which yaml.safe_load (RL Zoo's loader too) resolves. RL Zoo ``eval``s a
string ``policy_kwargs``; here only literals, ``dict(...)`` and torch classes (``nn.ReLU``) are read, so a file
cannot run code. RL Zoo keys that vt-gym's train does not implement (wrappers, VecNormalize, frame stacking, action
noise, callbacks, ...) are refused, not ignored; ``evaluate`` could not replay the env-side ones anyway: the model's
sidecar, which it rebuilds the env from, records only env kwargs.
"""

from __future__ import annotations

import ast
import copy
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from vt_gym.assets import asset_path

# RL Zoo's preprocessing (exp_manager.py): schedule keys take "lin_<initial value>"; these may be strings to evaluate.
SCHEDULE_KEYS = ("learning_rate", "clip_range", "clip_range_vf", "delta_std")
EXPRESSION_KEYS = ("policy_kwargs", "replay_buffer_kwargs")
UNSUPPORTED_KEYS = (
    "env_wrapper",
    "vec_env_wrapper",
    "frame_stack",
    "normalize",
    "callback",
    "monitor_kwargs",
    "noise_type",
    "noise_std",
    "replay_buffer_class",
)


@dataclass(frozen=True)
class ZooHyperparams:
    """One env section split as RL Zoo splits it: env and run settings, and the algorithm's constructor args."""

    policy: str
    n_timesteps: int | None
    n_envs: int
    env_kwargs: dict[str, Any]
    algo_kwargs: dict[str, Any]


class LinearSchedule:
    """RL Zoo's ``lin_<x>``: x times the remaining progress (1 -> 0); a class so saved models unpickle."""

    def __init__(self, initial_value: float) -> None:
        self.initial_value = float(initial_value)

    def __call__(self, progress_remaining: float) -> float:
        return progress_remaining * self.initial_value

    def __repr__(self) -> str:
        return f"lin_{self.initial_value}"


def hyperparams_path(algo: str) -> Path:
    return asset_path("baselines", "sb3", f"{algo}.yml")


def load_hyperparams_file(path: str | Path) -> dict[str, Any]:
    """The whole file as RL Zoo loads it (yaml.safe_load)."""
    with open(path) as fh:
        data = yaml.safe_load(fh) or {}
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a mapping of env ids to sections")
    return data


def hyperparams_for(algo: str, env_id: str, path: str | Path | None = None) -> dict[str, Any]:
    """The section RL Zoo would pick for ``env_id`` (its own, else ``default``), unprocessed; a copy."""
    path = path or hyperparams_path(algo)
    data = load_hyperparams_file(path)
    if env_id in data:
        return copy.deepcopy(data[env_id])
    if "default" in data:
        return copy.deepcopy(data["default"])
    raise ValueError(f"Hyperparameters not found for {algo}-{env_id} in {path}")


def split_hyperparams(hp: Mapping[str, Any]) -> ZooHyperparams:
    """Preprocess a section as RL Zoo does: schedules, kwargs expressions, train_freq lists; refuse unsupported keys."""
    unsupported = sorted(k for k in UNSUPPORTED_KEYS if hp.get(k))
    if unsupported:
        raise ValueError(
            f"vt-gym train does not implement the RL Zoo key(s) {unsupported}; "
            "train with python -m rl_zoo3.train instead"
        )
    rest = copy.deepcopy({k: v for k, v in hp.items() if k not in UNSUPPORTED_KEYS})  # SB3 edits policy_kwargs
    for key in SCHEDULE_KEYS:
        if isinstance(rest.get(key), str):
            rest[key] = _schedule(key, rest[key])
    for key in EXPRESSION_KEYS:
        if isinstance(rest.get(key), str):
            rest[key] = parse_kwargs_expression(rest[key])
    if isinstance(rest.get("train_freq"), list):
        rest["train_freq"] = tuple(rest["train_freq"])
    n_timesteps = rest.pop("n_timesteps", None)
    return ZooHyperparams(
        policy=rest.pop("policy", "MultiInputPolicy"),
        n_timesteps=None if n_timesteps is None else int(n_timesteps),
        n_envs=int(rest.pop("n_envs", 1)),
        env_kwargs=dict(rest.pop("env_kwargs", None) or {}),
        algo_kwargs=rest,
    )


def _schedule(key: str, text: str) -> LinearSchedule:
    kind, _, value = text.partition("_")
    if kind != "lin":
        raise ValueError(f"{key}: expected a number or 'lin_<initial value>', got {text!r}")
    return LinearSchedule(float(value))


def parse_kwargs_expression(text: str) -> Any:
    """Evaluate an RL Zoo kwargs string such as ``dict(net_arch=[64, 64], activation_fn=nn.ReLU)`` without ``eval``."""
    try:
        return _evaluate(ast.parse(text.strip(), mode="eval").body)
    except (SyntaxError, ValueError) as exc:
        raise ValueError(f"cannot read {text!r}: {exc}") from None


def _evaluate(node: ast.AST) -> Any:
    if isinstance(node, ast.Constant):
        return node.value
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub) and isinstance(node.operand, ast.Constant):
        return -node.operand.value
    if isinstance(node, (ast.List, ast.Tuple)):
        items = [_evaluate(e) for e in node.elts]
        return items if isinstance(node, ast.List) else tuple(items)
    if isinstance(node, ast.Dict) and None not in node.keys:
        return {_evaluate(k): _evaluate(v) for k, v in zip(node.keys, node.values)}
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "dict" and not node.args:
        if any(kw.arg is None for kw in node.keywords):
            raise ValueError("dict(**...) is not supported")
        return {kw.arg: _evaluate(kw.value) for kw in node.keywords}
    if isinstance(node, ast.Attribute):
        return _torch_class(node)
    raise ValueError(f"only literals, dict(...) and torch classes are allowed, got {ast.unparse(node)!r}")


def _torch_class(node: ast.Attribute) -> type:
    """``nn.X``, ``th.nn.X``, ``torch.optim.X``...: names RL Zoo's exp_manager has in scope; classes only, no calls."""
    import torch

    parts: list[str] = []
    while isinstance(node, ast.Attribute):
        parts.insert(0, node.attr)
        node = node.value
    roots: dict[str, Any] = {"nn": torch.nn, "th": torch, "torch": torch}
    if not isinstance(node, ast.Name) or node.id not in roots or any(p.startswith("_") for p in parts):
        raise ValueError(f"unknown name {ast.unparse(node)!r}")
    value: Any = roots[node.id]
    for part in parts:
        value = getattr(value, part, None)
    if not isinstance(value, type):
        raise ValueError(f"{'.'.join([node.id, *parts])} is not a torch class")
    return value

