"""Per-episode metrics of the paper's Table I (duration, % compression, slips) plus outcome flags and traces.

Computed only from what the env exposes (its ``info`` dicts) and what the policy reports about itself, so the
rule-based baseline and a learned policy are measured the same way; the baseline's own touch/slip bookkeeping is
used where it exists because that is what the paper measured.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

REFERENCE_STATE = 1  # ControllerState.REFERENCE: the paper's clock starts when state 1 starts
TRACE_DECIMALS = 4  # force trace rounding in the JSON lines (0.1 mN), keeps episodes.jsonl small


@dataclass
class EpisodeRecord:
    """One evaluated episode; ``asdict`` of it is one line of episodes.jsonl."""

    env_id: str
    seed: int | None
    policy: str
    success: bool
    damaged: bool
    damage_cause: str
    dropped: bool
    unstable: bool
    truncated: bool
    steps: int
    simulated_s: float
    duration_s: float
    touch_width_m: float | None
    touch_time_s: float | None
    final_width_m: float
    compression_pct: float | None
    slips: int | None
    peak_squeeze_force_n: float
    episode_return: float
    wall_time_s: float = math.nan
    make_time_s: float = math.nan
    real_time_factor: float = math.nan
    control_dt: float = math.nan
    parameters: dict[str, Any] = field(default_factory=dict)
    unstable_cause: str = ""
    ee_force_norm_n: list[float] = field(default_factory=list)
    controller_state: list[int] | None = None
    # Multi-target episodes (PickGrapeFromBunch-v0): one dict per picked berry with its own duration_s,
    # compression_pct and slips (the paper's bunch row is over berries); None for single-object tasks.
    targets: list[dict[str, Any]] | None = None

    def as_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> EpisodeRecord:
        names = {f.name for f in dataclasses.fields(cls)}
        return cls(**{k: v for k, v in data.items() if k in names})


def states_per_step(state_log: Sequence[tuple[int, float, Any]], steps: int) -> list[int]:
    """The controller state that produced each of ``steps`` actions, from ``PaperController.state_log``.

    A log entry ``(i, t, s)`` means frame ``i`` is the first handled by ``s``; entries sharing an index are
    frame-free states passed through in one step, so the last of them is the one that acted.
    """
    out: list[int] = []
    log = sorted(state_log, key=lambda e: e[0])  # stable: keeps the order of entries sharing an index
    j, current = 0, int(log[0][2]) if log else -1
    for i in range(steps):
        while j < len(log) and log[j][0] <= i:
            current = int(log[j][2])
            j += 1
        out.append(current)
    return out


def _reference_start_s(policy: Any) -> float | None:
    for _, t, state in getattr(policy, "state_log", ()):
        if int(state) == REFERENCE_STATE:
            return float(t)
    return None


def episode_metrics(
    infos: Sequence[Mapping[str, Any]],
    policy: Any,
    *,
    env_id: str = "",
    seed: int | None = None,
    policy_name: str = "",
    truncated: bool = False,
    episode_return: float = 0.0,
    parameters: Mapping[str, Any] | None = None,
    wall_time_s: float = math.nan,
    make_time_s: float = math.nan,
    control_dt: float = math.nan,
) -> EpisodeRecord:
    """Metrics of one finished episode.

    ``infos``: the ``info`` dict of every ``env.step`` in order (the reset info may be first; it is recognised by
    ``time_s == 0`` and left out of the traces). ``policy``: after the episode; a PaperController contributes
    ``state_log``, ``touch_width_m`` and ``slip_count``, any other policy is measured from ``info`` alone.
    """
    steps_infos = [i for i in infos if float(i.get("time_s", 0.0)) > 0.0]
    if not steps_infos:
        raise ValueError("episode_metrics needs the info of at least one env.step")
    last = steps_infos[-1]
    simulated_s = float(last["time_s"])
    start = _reference_start_s(policy)
    duration_s = simulated_s - start if start is not None else simulated_s
    if hasattr(policy, "touch_width_m") and hasattr(policy, "state_log"):
        touch_width, touch_time = policy.touch_width_m, policy.touch_time_s
    else:
        touch_width, touch_time = last.get("contact_width_m"), last.get("contact_time_s")
    final_width = float(last["gripper_width_m"])
    compression = 100.0 * (touch_width - final_width) / touch_width if touch_width else None
    slips = getattr(policy, "slip_count", None)
    log = getattr(policy, "state_log", None)
    return EpisodeRecord(
        env_id=env_id,
        seed=seed,
        policy=policy_name,
        success=bool(last["success"]),
        damaged=bool(last["damaged"]),
        damage_cause=str(last.get("damage_cause", "")),
        dropped=bool(last["dropped"]),
        unstable=bool(last["unstable"]),
        truncated=bool(truncated),
        steps=len(steps_infos),
        simulated_s=simulated_s,
        duration_s=duration_s,
        touch_width_m=None if touch_width is None else float(touch_width),
        touch_time_s=None if touch_time is None else float(touch_time),
        final_width_m=final_width,
        compression_pct=compression,
        slips=None if slips is None else int(slips),
        peak_squeeze_force_n=float(last.get("peak_squeeze_force_n", math.nan)),
        episode_return=float(episode_return),
        wall_time_s=float(wall_time_s),
        make_time_s=float(make_time_s),
        real_time_factor=simulated_s / wall_time_s if wall_time_s and wall_time_s > 0 else math.nan,
        control_dt=float(control_dt),
        parameters=dict(parameters or {}),
        unstable_cause=str(last.get("unstable_cause", "")),
        ee_force_norm_n=[round(float(i["ee_force_norm_n"]), TRACE_DECIMALS) for i in steps_infos],
        controller_state=states_per_step(log, len(steps_infos)) if log else None,
        targets=target_metrics(last, policy),
    )


def target_metrics(last_info: Mapping[str, Any], policy: Any) -> list[dict[str, Any]] | None:
    """Per-berry metrics of a multi-target episode from the env's ``info["picks"]`` and the controller's ``targets``.

    duration_s: from the start of state 1 for that berry (the paper's clock; for a policy without the paper's states,
    from the moment the gripper reached the berry's pre-grasp) to its detachment. compression_pct: against the width
    at that berry's touch (the controller's tactile touch, else the env's first two-finger contact).
    """
    picks = last_info.get("picks")
    if picks is None:
        return None
    ctl: list[dict[str, Any]] = list(getattr(policy, "targets", []))
    if hasattr(policy, "current_target"):
        ctl.append(policy.current_target())
    out = []
    for i, pick in enumerate(picks):
        c = ctl[i] if i < len(ctl) else {}
        touch = c.get("touch_width_m") or pick.get("contact_width_m")
        final = float(pick["final_width_m"])
        start = float(pick["start_time_s"]) + float(c.get("reference_offset_s") or 0.0)
        out.append({
            "berry": pick.get("berry"),
            "duration_s": float(pick["detach_time_s"]) - start,
            "compression_pct": 100.0 * (touch - final) / touch if touch else None,
            "slips": c.get("slips"),
            "touch_width_m": touch,
            "final_width_m": final,
            "peak_compression_strain": pick.get("peak_compression_strain"),
            "peak_stem_tension_n": pick.get("peak_stem_tension_n"),
            "grasp_angle_deg": pick.get("grasp_angle_deg"),
        })
    return out
