"""``/diagnostics`` content of the exo nodes: input rates, rejected samples, filter health.

:class:`InputMonitor` turns an :class:`~exo_pipeline.steps.InputStats` into rates over the
last reporting period; :func:`status` builds one ``diagnostic_msgs/DiagnosticStatus``.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

from exo_pipeline.steps import InputStats

OK = 0  # DiagnosticStatus levels as ints (the message field is a byte)
WARN = 1
ERROR = 2


@dataclass
class InputMonitor:
    """Per-topic rates and newly rejected samples between two reports."""

    stats: InputStats
    expected: tuple[str, ...] = ()  # topics whose silence is a warning
    _last_t: float | None = None
    _last_received: dict[str, int] = field(default_factory=dict)
    _last_rejected: dict[str, int] = field(default_factory=dict)

    def report(self, now: float) -> tuple[int, str, list[tuple[str, str]]]:
        """(level, message, key/values) since the previous report at wall time ``now`` (s)."""
        st = self.stats
        dt = None if self._last_t is None else max(now - self._last_t, 1e-9)
        self._last_t = now
        level, problems = OK, []
        values: list[tuple[str, str]] = []
        for topic in sorted(set(st.topics()) | set(self.expected)):
            rec, rej = st.received[topic], st.n_rejected(topic)
            rate = None if dt is None else (rec - self._last_received.get(topic, 0)) / dt
            new_rej = rej - self._last_rejected.get(topic, 0)
            self._last_received[topic], self._last_rejected[topic] = rec, rej
            values += [
                (f"{topic} rate (Hz)", "-" if rate is None else f"{rate:.1f}"),
                (f"{topic} received", str(rec)),
                (f"{topic} used", str(st.used[topic])),
                (f"{topic} rejected", str(rej)),
            ]
            values += [(f"{topic} rejected: {r}", str(n)) for r, n in st.rejected[topic].items()]
            if new_rej:
                level = max(level, WARN)
                problems.append(f"{new_rej} rejected on {topic}")
            if topic in self.expected and rate == 0.0:
                level = max(level, WARN)
                problems.append(f"no data on {topic}")
        values += [(f"note: {n}", str(c)) for n, c in st.notes.items()]
        return level, "; ".join(problems) or "ok", values


def status(
    name: str,
    hardware_id: str,
    level: int,
    message: str,
    values: Iterable[tuple[str, str]] | Mapping[str, Any],
) -> DiagnosticStatus:
    """A DiagnosticStatus with string key/values."""
    items = values.items() if isinstance(values, Mapping) else values
    return DiagnosticStatus(
        level=bytes([level]),
        name=name,
        message=message,
        hardware_id=hardware_id,
        values=[KeyValue(key=str(k), value=str(v)) for k, v in items],
    )
