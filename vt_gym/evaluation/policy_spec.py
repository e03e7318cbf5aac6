"""Turn a policy description ("baseline", a model .zip, "module:attr", a factory) into a picklable recipe.

Worker processes cannot receive a live policy bound to the parent's env, so the runner ships a :class:`PolicySpec`
and each worker builds the policy for its own env. SB3 models are loaded once per process and cached.
"""

from __future__ import annotations

import importlib
import json
import pickle
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

BUILTIN = ("baseline", "scripted")
SB3_ALGOS = ("ppo", "sac", "td3", "a2c", "ddpg")
SIDECAR_SUFFIX = ".json"  # model.zip -> model.json, written by vt_gym.evaluation.training

_MODEL_CACHE: dict[tuple[str, str], Any] = {}


@dataclass(frozen=True)
class PolicySpec:
    """What a worker needs to build a policy for its env.

    kind: "baseline" (PaperController.from_env), "scripted" (ScriptedGrasp.from_env), "sb3" (a saved model),
    "import" ("module:attr": a class with ``from_env``, a factory ``f(env)``, or an object with ``predict``) or
    "factory" (a picklable callable ``f(env)``). ``env_kwargs``: what the policy needs from the env (a model's
    training image size), applied under the user's own env kwargs.
    """

    kind: str
    target: Any = None
    name: str = ""
    algo: str = ""
    overrides: Mapping[str, Any] = field(default_factory=dict)
    env_kwargs: Mapping[str, Any] = field(default_factory=dict)

    def build(self, env: Any) -> Any:
        """A policy with ``predict`` (and optionally ``reset``) for ``env``."""
        if self.kind == "baseline":
            from vt_gym.policies import PaperController

            return PaperController.from_env(env, **self.overrides)
        if self.kind == "scripted":
            from vt_gym.policies import ScriptedGrasp

            return ScriptedGrasp.from_env(env, **self.overrides)
        if self.kind == "sb3":
            return _load_sb3(self.target, self.algo)
        obj = import_target(self.target) if self.kind == "import" else self.target
        if hasattr(obj, "from_env"):
            return obj.from_env(env, **self.overrides)
        if hasattr(obj, "predict") and not isinstance(obj, type):
            return obj
        if callable(obj):
            policy = obj(env, **self.overrides)
            if not hasattr(policy, "predict"):
                raise TypeError(f"policy factory {self.name} returned {type(policy).__name__}, which has no predict()")
            return policy
        raise TypeError(f"policy {self.name} is neither a factory f(env) nor an object with predict()")


def resolve_policy(
    policy: str | Callable[..., Any] | PolicySpec, overrides: Mapping[str, Any] | None = None
) -> PolicySpec:
    """Check a policy description in the parent process (clear errors early) and return its recipe."""
    overrides = dict(overrides or {})
    if isinstance(policy, PolicySpec):
        return policy
    if callable(policy) and not isinstance(policy, str):
        try:
            pickle.dumps(policy)
        except Exception as exc:  # noqa: BLE001 - any pickling failure means the same thing here
            raise TypeError(
                f"policy factory {policy!r} cannot be pickled to the worker processes ({exc}); use a module-level "
                "function or class, a 'module:attr' string, or workers=0 (run in this process)"
            ) from None
        name = getattr(policy, "__qualname__", type(policy).__name__)
        return PolicySpec("factory", policy, name=name, overrides=overrides)
    if not isinstance(policy, str) or not policy:
        raise TypeError(f"policy must be one of {BUILTIN}, a path to an SB3 .zip, 'module:attr' or a callable")
    if policy in BUILTIN:
        _check_overrides(policy, overrides)
        return PolicySpec(policy, name=policy, overrides=overrides)
    if policy.endswith(".zip") or Path(policy).is_file():
        return _sb3_spec(Path(policy))
    if ":" in policy:
        import_target(policy)  # fail now, not in every worker
        return PolicySpec("import", policy, name=policy, overrides=overrides)
    raise ValueError(
        f"policy {policy!r} is not recognised; allowed: {list(BUILTIN)}, a path to an SB3 model .zip, or "
        "'module:attr' naming an importable policy class/factory/object"
    )


def _check_overrides(kind: str, overrides: Mapping[str, Any]) -> None:
    import inspect

    from vt_gym.policies import PaperController, ScriptedGrasp

    cls = PaperController if kind == "baseline" else ScriptedGrasp
    allowed = [p for p in inspect.signature(cls.__init__).parameters if p != "self"]
    unknown = sorted(set(overrides) - set(allowed))
    if unknown:
        raise ValueError(f"unknown {kind} policy parameter(s) {unknown}; allowed: {allowed}")


def sidecar_path(model_path: Path) -> Path:
    return model_path.with_suffix(SIDECAR_SUFFIX)


def _sb3_spec(path: Path) -> PolicySpec:
    if not path.is_file():
        raise FileNotFoundError(f"policy model {str(path)!r} does not exist (expected an SB3 .zip from vt-gym train)")
    meta: dict[str, Any] = {}
    if sidecar_path(path).is_file():
        meta = json.loads(sidecar_path(path).read_text())
    algo = str(meta.get("algo", "")).lower()
    if algo and algo not in SB3_ALGOS:
        raise ValueError(f"{sidecar_path(path)}: algo must be one of {SB3_ALGOS}, got {algo!r}")
    algo = algo or _guess_algo(path)
    env_kwargs = dict(meta.get("env_kwargs", {}))
    return PolicySpec("sb3", str(path.resolve()), name=str(path), algo=algo, env_kwargs=env_kwargs)


def _guess_algo(path: Path) -> str:
    """No sidecar: try the algorithms that fit our continuous action space."""
    errors = []
    for algo in ("ppo", "sac"):
        try:
            _load_sb3(str(path.resolve()), algo)
            return algo
        except Exception as exc:  # noqa: BLE001 - report every failure together
            errors.append(f"{algo}: {exc}")
    raise ValueError(f"could not load {path} as PPO or SAC (add a sidecar {sidecar_path(path).name}): {errors}")


def _algo_class(algo: str) -> type:
    import stable_baselines3 as sb3

    if algo not in SB3_ALGOS:
        raise ValueError(f"algo must be one of {SB3_ALGOS}, got {algo!r}")
    return getattr(sb3, algo.upper())


def _load_sb3(path: str, algo: str) -> Any:
    key = (path, algo)
    if key not in _MODEL_CACHE:
        _MODEL_CACHE[key] = _algo_class(algo).load(path, device="cpu")
    return _MODEL_CACHE[key]


def import_target(target: str, what: str = "policy") -> Any:
    """The object ``package.module:attribute`` names; a ValueError that names ``what`` and the target otherwise."""
    module_name, _, attr = target.partition(":")
    if not module_name or not attr:
        raise ValueError(f"{what} {target!r} must look like 'package.module:attribute'")
    try:
        obj: Any = importlib.import_module(module_name)
    except ImportError as exc:
        raise ValueError(f"{what} {target!r}: cannot import module {module_name!r} ({exc})") from None
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise ValueError(f"{what} {target!r}: module {module_name!r} has no attribute {attr!r}")
        obj = getattr(obj, part)
    return obj
