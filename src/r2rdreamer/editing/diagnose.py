"""Why candidates are rejected, in words a user can act on.

Every rejected candidate carries a ``Rejection``: its reason (one of ``REASONS``) and a detail
naming what failed (the objects, the joint and its limit, the segment). Plans and failures
count the details; ``advice`` turns the commonest into one line each with the config setting
to change.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

from r2rdreamer.editing.segments import GRASP, PLACE, Segment

REASONS = ("overlap", "off_table", "out_of_region", "out_of_order", "out_of_view", "unreachable", "joint_jump",
           "collision")

_HINTS = {
    "overlap": "widen those objects' editing.sampling.objects (or regions) ranges, or lower editing.sampling.clearance",
    "off_table": "keep the placements on the table: narrow editing.sampling.objects x / y, or set editing.sampling.table",
    "out_of_region": "the object's group is placed by another object's region: give both regions that fit together",
    "out_of_order": "redrawn inside the sampler, so costly only when plans fail: then give the two objects of "
                    "that editing.sampling.order rule regions that lie in its order",
    "out_of_view": "narrow the placements or editing.variation.camera_*, or lower editing.sampling.min_in_view",
    "unreachable": "narrow that object's editing.sampling.objects / regions x, y or yaw towards the source pose",
    "joint_jump": "a moved skill keeps its source timing: narrow that object's yaw range, or raise "
                  "editing.motion.max_joint_step",
    "joint_jump_motion": "the motion still steps too far after editing.motion.retime_rounds slow-downs (or IK "
                         "changed branch): raise retime_rounds or max_joint_step, or narrow that object's yaw range",
    "collision": "add transit heights to editing.motion.lifts, or narrow the placements of the objects involved",
}


@dataclass(frozen=True)
class Rejection:
    """Why one candidate failed: ``reason`` (one of ``REASONS``) and ``detail`` (what, where)."""

    reason: str
    detail: str = ""

    @property
    def key(self) -> str:
        """The reason and detail as one counted key, ``"joint_jump: panda_joint7 in ..."``."""
        return f"{self.reason}: {self.detail}" if self.detail else self.reason


class SegmentLabels:
    """Readable names of the segments of ``with_gaps(parse)`` ("the grasp of pot", "the motion
    to the placement of onion"), by position."""

    def __init__(self, segments: list[Segment], name: Callable[[int], str]) -> None:
        self.segments, self.name = segments, name

    def _skill(self, s: Segment) -> str:
        what = "grasp" if s.kind == GRASP else "placement"
        return f"the {what} of {self.name(s.object)}" if s.object is not None else f"the {what} at frame {s.event}"

    def of(self, j: int) -> str:
        s = self.segments[j]
        if s.is_skill:
            return self._skill(s)
        nxt = next((t for t in self.segments[j + 1:] if t.is_skill), None)
        return f"the motion to {self._skill(nxt)}" if nxt is not None else "the motion after the last skill"

    def ending_at(self, frame: int) -> str:
        """The placement whose last source frame is ``frame``."""
        s = next((s for s in self.segments if s.kind == PLACE and s.end - 1 == frame), None)
        return self._skill(s) if s is not None else f"frame {frame}"


def advice(details: Mapping[str, int], top: int = 3) -> list[str]:
    """Up to ``top`` lines, commonest first: ``"joint_jump: panda_joint7 ... (12 candidates): <hint>"``."""
    lines = []
    for key, n in sorted(details.items(), key=lambda kv: (-kv[1], kv[0]))[:top]:
        reason, _, detail = key.partition(": ")
        motion = reason == "joint_jump" and " in the motion " in detail
        hint = _HINTS.get("joint_jump_motion" if motion else reason, "")
        lines.append(f"{key} ({n} candidate{'s' if n != 1 else ''})" + (f": {hint}" if hint else ""))
    return lines
