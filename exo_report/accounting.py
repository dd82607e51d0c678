"""The input accounting of an ``exo process`` run, kept in its output bag.

Written as one ``diagnostic_msgs/DiagnosticArray`` on ``/diagnostics`` at the last frame's
stamp, with the key/values of the live suite's input monitor
(:mod:`exo_ros.diagnostics`): ``<topic> received``, ``<topic> used``,
``<topic> rejected``, ``<topic> rejected: <reason>`` and ``note: <text>``; a second status
holds the run's notes (one value per note).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from exo_msgs_py import topics

DIAGNOSTICS = topics.DIAGNOSTICS
ARRAY = topics.DIAGNOSTIC_ARRAY_MSG
STATUS = topics.DIAGNOSTIC_STATUS_MSG
KEY_VALUE = topics.KEY_VALUE_MSG
INPUTS = "exo process: inputs"
NOTES = "exo process: notes"


@dataclass
class TopicCount:
    """Samples of one input topic: received, used, rejected, and why."""

    received: int = 0
    used: int = 0
    rejected: int = 0
    reasons: dict[str, int] = field(default_factory=dict)


@dataclass
class Accounting:
    """Per input topic counts and the notes of a run."""

    topics: dict[str, TopicCount] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)


def _status(w: Any, name: str, message: str, values: Iterable[tuple[str, str]]) -> Any:
    st = w.new(STATUS)
    st.name, st.message, st.hardware_id = name, message, "exo process"
    for k, v in values:
        kv = w.new(KEY_VALUE)
        kv.key, kv.value = k, v
        st.values.append(kv)
    return st


def write_accounting(w: Any, res: Any) -> None:
    """Write the accounting of a ``Result`` (no-op without frames) with a ``BagWriter``."""
    if not res.estimates:
        return
    s = res.stats
    values: list[tuple[str, str]] = []
    for topic in s.topics():
        values += [(f"{topic} received", str(s.received[topic])),
                   (f"{topic} used", str(s.used[topic])),
                   (f"{topic} rejected", str(s.n_rejected(topic)))]
        values += [(f"{topic} rejected: {r}", str(n)) for r, n in s.rejected[topic].items()]
    values += [(f"note: {n}", str(c)) for n, c in s.notes.items()]
    notes = list(res.notes)
    notes += [f"plate {p} had no sample near {n} kinematic frames (no load applied)"
              for p, n in res.missing_plate.items()]
    notes += [f"not an input of this configuration, ignored: {t} ({n})"
              for t, n in sorted(res.ignored_topics.items())]
    msg = w.new(ARRAY)
    rejected = sum(s.n_rejected(t) for t in s.topics())
    msg.status = [
        _status(w, INPUTS, f"{rejected} samples rejected" if rejected else "ok", values),
        _status(w, NOTES, f"{len(notes)} notes", [(str(i + 1), n) for i, n in enumerate(notes)]),
    ]
    w.write(DIAGNOSTICS, ARRAY, float(res.estimates[-1].t), msg)


def read_accounting(bag: str | Path) -> Accounting | None:
    """The last accounting in a bag's ``/diagnostics`` (an ``exo process`` output, or a live
    recording's input monitor), or None when there is none.
    """
    from exo_io.bagio import bag_topics, read_bag

    if DIAGNOSTICS not in bag_topics(bag):
        return None
    last: dict[str, Any] = {}
    for m in read_bag(bag, [DIAGNOSTICS]):
        for st in m.msg.status:
            if any(kv.key.endswith(" received") for kv in st.values) or st.name == NOTES:
                last[st.name if st.name == NOTES else "inputs"] = st
    if not last:
        return None
    acc = Accounting()
    if "inputs" in last:
        for kv in last["inputs"].values:
            key, value = kv.key, kv.value
            if key.startswith("note: "):
                acc.notes.append(f"{key[6:]} ({value}x)")
                continue
            topic, sep, what = key.partition(" rejected: ")
            if sep:
                acc.topics.setdefault(topic, TopicCount()).reasons[what] = int(value)
                continue
            topic, _, what = key.rpartition(" ")
            if what in ("received", "used", "rejected") and value.lstrip("-").isdigit():
                setattr(acc.topics.setdefault(topic, TopicCount()), what, int(value))
    if NOTES in last:
        acc.notes += [kv.value for kv in last[NOTES].values]
    return acc
