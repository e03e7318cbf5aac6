"""Evaluation of any policy on the vt-gym tasks against the paper's Table I; SB3 training; side-by-side comparison.

Entry points: :func:`evaluate` (runner), :func:`compare`, :func:`train`, :func:`episode_metrics`. Imports are lazy
so ``import vt_gym.evaluation`` does not pull in matplotlib or torch.
"""

from __future__ import annotations

from typing import Any

from vt_gym.evaluation.metrics import EpisodeRecord, episode_metrics

__all__ = ["EpisodeRecord", "compare", "episode_metrics", "evaluate", "train"]


def __getattr__(name: str) -> Any:
    if name == "evaluate":
        from vt_gym.evaluation.runner import evaluate

        return evaluate
    if name == "compare":
        from vt_gym.evaluation.comparison import compare

        return compare
    if name == "train":
        from vt_gym.evaluation.training import train

        return train
    raise AttributeError(f"module 'vt_gym.evaluation' has no attribute {name!r}")
