"""The paper's Table I quantities as events of one subtask, from what the env measures and whatever the policy.

Policy-agnostic definitions (the rule-based baseline and a learned policy are measured alike):

- ``contact``: the first control step in which both fingers touch the object (a contact force, or the object
  indenting the finger's DIGIT gel), the physical touch the real robot could not see;
- ``grip``: from contact on, the first step in which the gripper's width target does not decrease: the policy has
  stopped closing on the object. Its width and time are those of the last closing step before it (what the policy
  saw when it decided to stop; the contact step's if it never closed), the reference of % compression. For the
  paper's controller this is its tactile touch: it stops the gripper there (with ``gel_model="per_point_spring"``
  sometimes a step or two before both fingers carry a contact force);
- ``tighten``: every later run of steps in which the width target decreases again. The paper's controller tightens
  once per detected slip, so tightenings are Table I's slip count for it, and a slips-equivalent for any policy;
- ``compression_pct``: 100 (grip width - current width) / grip width (the contact width until a grip exists).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

CLOSING_EPS_M = 1e-12  # a width target lower by more than this than the step before counts as closing


@dataclass
class SubtaskRecord:
    """One subtask of an episode (a single-object task has one; the grape bunch one per berry)."""

    index: int
    name: str
    start_time_s: float | None = None
    end_time_s: float | None = None
    outcome: str = "pending"  # pending | running | success | damaged | dropped | unstable | failed
    contact_time_s: float | None = None
    contact_width_m: float | None = None
    grip_time_s: float | None = None
    grip_width_m: float | None = None
    final_width_m: float | None = None
    tightenings: int = 0
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def duration_s(self) -> float | None:
        if self.start_time_s is None or self.end_time_s is None:
            return None
        return self.end_time_s - self.start_time_s

    @property
    def touch_width_m(self) -> float | None:
        """The reference of % compression: the grip, or the contact for a policy that never stopped closing."""
        return self.contact_width_m if self.grip_width_m is None else self.grip_width_m

    @property
    def touch_time_s(self) -> float | None:
        return self.contact_time_s if self.grip_time_s is None else self.grip_time_s

    def compression_pct(self, width_m: float | None = None) -> float | None:
        reference = self.touch_width_m
        width = self.final_width_m if width_m is None else width_m
        if not reference or width is None:
            return None
        return 100.0 * (reference - width) / reference

    def as_dict(self) -> dict[str, Any]:
        return {
            "index": self.index, "name": self.name, "outcome": self.outcome, "success": self.outcome == "success",
            "start_time_s": self.start_time_s, "end_time_s": self.end_time_s, "duration_s": self.duration_s,
            "contact_time_s": self.contact_time_s, "contact_width_m": self.contact_width_m,
            "grip_time_s": self.grip_time_s, "grip_width_m": self.grip_width_m, "final_width_m": self.final_width_m,
            "touch_time_s": self.touch_time_s, "touch_width_m": self.touch_width_m,
            "compression_pct": self.compression_pct(), "tightenings": self.tightenings, **self.extra,
        }


class GraspEventTracker:
    """Turns each control step's width, width target and finger forces into contact/grip/tighten events."""

    def __init__(self, record: SubtaskRecord, width_target_m: float) -> None:
        self.record = record
        self._last_target = width_target_m
        self._last_closing: tuple[float, float] | None = None  # (time, width) of the latest closing step
        self._was_closing = False

    def update(self, time_s: float, width_m: float, width_target_m: float, both_in_contact: bool) -> list[str]:
        """The names of the events of this step, in the order they happened."""
        r, events = self.record, []
        closing = width_target_m < self._last_target - CLOSING_EPS_M
        if r.contact_time_s is None and both_in_contact:
            r.contact_time_s, r.contact_width_m = time_s, width_m
            events.append("contact")
        if r.contact_time_s is not None and r.grip_time_s is None and not closing:
            r.grip_time_s, r.grip_width_m = self._last_closing or (r.contact_time_s, r.contact_width_m)
            events.append("grip")
        elif r.grip_time_s is not None and closing and not self._was_closing:
            r.tightenings += 1
            events.append("tighten")
        r.final_width_m = width_m
        if closing:
            self._last_closing = (time_s, width_m)
        self._last_target, self._was_closing = width_target_m, closing
        return events
