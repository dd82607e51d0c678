"""Inverse-dynamics frames put back together from the topics that carry them (no rclpy here).

The gait and sizing steps take one frame at a time: time, coordinates, velocities,
accelerations, torques and the vertical load on each foot. A node that runs apart from the
inverse-dynamics node gets these from ``/exo/joint_torques`` (coordinates, velocities,
torques), the estimate topic (accelerations) and ``/exo/ground_reaction/<foot>`` (loads);
:class:`FrameJoin` joins the parts of one frame by their common stamp.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

MAX_PENDING = 1000  # stamps waiting for their other parts at most (beyond, the oldest go)


@dataclass
class FrameJoin:
    """Parts of a frame by stamp (int ns); a frame is complete when every part has come.

    Each topic delivers its stamps in order, so frames complete in stamp order; a stamp still
    incomplete when a later one completes never will be (a part was rejected or lost) and is
    dropped, counted in ``dropped``.
    """

    parts: Sequence[str]
    pending: dict[int, dict[str, Any]] = field(default_factory=dict)
    dropped: int = 0
    joined: int = 0

    def add(self, part: str, stamp_ns: int, value: Any) -> dict[str, Any] | None:
        """Store one part; the frame's parts (part -> value) once it is complete."""
        slot = self.pending.setdefault(stamp_ns, {})
        slot[part] = value
        if len(slot) < len(self.parts):
            if len(self.pending) > MAX_PENDING:
                del self.pending[min(self.pending)]
                self.dropped += 1
            return None
        del self.pending[stamp_ns]
        stale = [k for k in self.pending if k < stamp_ns]
        for k in stale:
            del self.pending[k]
        self.dropped += len(stale)
        self.joined += 1
        return slot
