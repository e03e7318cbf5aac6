"""``tactile_strip``: one episode in this process, its left-sensor key frames as a PNG strip, optionally a video.

The strip shows the frames at the controller's state changes (background, touch, holding, first slip) that the
paper's detection reacts to; the video streams every frame to disk as it comes, so memory stays flat.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from vt_gym.evaluation.episode import EpisodeJob, run_episode
from vt_gym.evaluation.plots import tactile_strip
from vt_gym.evaluation.policy_spec import resolve_policy
from vt_gym.evaluation.selection import NON_SPEC_KWARGS, check_env_kwargs, normalize_env_id, short_name, task_spec_of

VIDEO_CODECS = {".mp4": "mp4v", ".avi": "MJPG"}


@dataclass
class StripResult:
    png: Path
    video: Path | None
    record: dict[str, Any]


class _VideoSink:
    """Streams RGB frames into an OpenCV VideoWriter (opened lazily: the frame size is known at the first frame)."""

    def __init__(self, path: Path, fps: float) -> None:
        if path.suffix.lower() not in VIDEO_CODECS:
            raise ValueError(f"video must end in one of {sorted(VIDEO_CODECS)}, got {path.name!r}")
        self.path, self.fps, self.writer = path, fps, None

    def __call__(self, frame: np.ndarray) -> None:
        import cv2

        if self.writer is None:
            fourcc = cv2.VideoWriter_fourcc(*VIDEO_CODECS[self.path.suffix.lower()])
            self.writer = cv2.VideoWriter(str(self.path), fourcc, self.fps, (frame.shape[1], frame.shape[0]))
            if not self.writer.isOpened():
                raise OSError(f"OpenCV cannot write video {self.path}")
        self.writer.write(cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))

    def close(self) -> None:
        if self.writer is not None:
            self.writer.release()


def record_tactile_strip(
    env_id: str,
    out: str | Path,
    *,
    policy: str = "baseline",
    seed: int = 0,
    env_kwargs: Mapping[str, Any] | None = None,
    video: str | Path | None = None,
    force: bool = False,
) -> StripResult:
    """Run one episode of ``policy`` on ``env_id`` and save the left sensor's key frames to ``out`` (PNG)."""
    env_id = normalize_env_id(env_id)
    spec = resolve_policy(policy)
    kwargs = dict(env_kwargs or {})
    check_env_kwargs(env_id, {**spec.env_kwargs, **kwargs})
    png = Path(out)
    targets = [png] + ([Path(video)] if video else [])
    for path in targets:
        if path.exists() and not force:
            raise FileExistsError(f"{path} exists; pass --force (force=True) to overwrite it")
        path.parent.mkdir(parents=True, exist_ok=True)
    sink = None
    if video:
        sink = _VideoSink(Path(video), 1.0 / _control_dt(env_id, {**spec.env_kwargs, **kwargs}))
    try:
        result = run_episode(EpisodeJob(env_id, seed, spec, kwargs, capture_strip=True), on_frame=sink)
    finally:
        if sink is not None:
            sink.close()
    if not result.strip:
        raise ValueError(f"{env_id} produced no tactile frames (is tactile_enabled false?)")
    short = short_name(env_id)
    tactile_strip(result.strip, png, title=f"{short} seed {seed} ({spec.name})")
    return StripResult(png, Path(video) if video else None, result.record)


def _control_dt(env_id: str, env_kwargs: Mapping[str, Any]) -> float:
    """One video frame per control step (= one tactile frame), from the task spec with its overrides."""
    task = task_spec_of(env_id)
    return task.with_overrides(**{k: v for k, v in env_kwargs.items() if k not in NON_SPEC_KWARGS}).control_dt
