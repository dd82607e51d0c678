"""Samples lost between a writer and this node, found from publication sequence numbers.

Every take from rmw carries the writer's publication sequence number. A jump past the next
number means samples were lost on the way: in transport, or overwritten in the reader's
keep-last queue before they were taken. Fast DDS reports the first as a ``message_lost``
event and the second nowhere (measured with these wheels), so the sequence is the one place
where both show. :class:`SequenceGaps` counts them as rejected samples of the topic
(:data:`GAP`), so that, per topic, samples sent = received + rejected.

:func:`with_message_info` adapts a message callback to the subscription's
``(message, info)`` form on both executors here.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from typing import Any

from exo_pipeline.steps import InputStats

GAP = "lost (gap in the publication sequence)"
SEVERAL_WRITERS = "sequence breaks while several writers were matched (not counted as lost)"
RESTARTED = "publication sequence restarted (a new writer)"

_MESSAGE_AND_INFO = inspect.Signature(
    [
        inspect.Parameter("msg", inspect.Parameter.POSITIONAL_ONLY),
        inspect.Parameter("info", inspect.Parameter.POSITIONAL_ONLY),
    ]
)


class SequenceGaps:
    """Counts the samples missing from one topic's publication sequence.

    ``writers`` (the matched writer count) is asked only at a break in the sequence: with
    several writers their numbers interleave, so a break is then noted, not counted, and the
    first break after they are down to one only sets the new baseline. Samples published
    before the first one seen are not counted (they may predate the match).
    """

    def __init__(self, stats: InputStats, topic: str, writers: Callable[[], int]) -> None:
        """Count into ``stats`` under ``topic``."""
        self.stats = stats
        self.topic = topic
        self.writers = writers
        self.last: int | None = None
        self._several = False

    def observe(self, seq: int | None) -> None:
        """One taken sample's publication sequence number (None: not provided)."""
        last = self.last
        if seq is None:
            return
        self.last = seq
        if last is None or seq == last + 1:
            return
        if self.writers() > 1:
            self._several = True
            self.stats.notes[f"{self.topic}: {SEVERAL_WRITERS}"] += 1
        elif self._several:
            self._several = False  # back to one writer: its numbers are the baseline now
        elif seq > last + 1:
            self.stats.reject(self.topic, GAP, seq - last - 1)
        else:
            self.stats.notes[f"{self.topic}: {RESTARTED}"] += 1


def with_message_info(callback: Callable[[Any], None], gaps: SequenceGaps) -> Callable[..., None]:
    """``callback(msg)`` as a subscription callback that also feeds ``gaps``.

    The returned callable declares ``(msg, info)``, so rclpy takes the message info with each
    message. rclpy's Python executors then call it with two arguments; its C++
    EventsExecutor (these Jazzy wheels) with one ``(msg, info)`` tuple. Both are accepted.
    """

    def on_sample(*args: Any) -> None:
        msg, info = args if len(args) == 2 else args[0]
        gaps.observe(info["publication_sequence_number"])
        callback(msg)

    on_sample.__signature__ = _MESSAGE_AND_INFO  # type: ignore[attr-defined]
    return on_sample
