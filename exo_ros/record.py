"""``exo record``: live topics to a rosbag2 (mcap), raw CDR bytes as received.

A topic is subscribed once discovery knows its type; the subscription is reliable when every
publisher of the topic is reliable, best effort otherwise (a reliable subscriber would not
match a best-effort sensor driver). The bag time of a message is its receive time.

Crash-safe: an mcap bag is written with :class:`~exo_io.mcap_bag.McapBagWriter`, whose
chunk in progress is ended and handed to the OS every ``flush_period`` (0.5 s; checked at each
message and on a timer a quarter of that), so a recorder killed with ``kill -9`` loses the
messages of the last ``flush_period`` or so and those still in DDS queues; ``exo bag recover``
makes such a bag whole (footer, ``metadata.yaml``, which is otherwise written at close). A
sqlite3 bag (rosbags' writer) is committed as often.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosbags.rosbag2 import Writer
from rosbags.rosbag2.errors import WriterError

from exo_io.bagio import STORAGE, BagError
from exo_io.mcap_bag import McapBagWriter
from exo_msgs_py.typestore import get_typestore
from exo_ros.base import output_qos, sensor_qos
from exo_ros.play import ros_class


class Recorder:
    """Subscribes ``topics`` on ``node`` as they appear and writes them to ``out``."""

    def __init__(
        self,
        node: Any,
        topics: Sequence[str],
        out: str | Path,
        storage: str = "mcap",
        flush_period: float = 0.5,
        fsync: bool = False,
    ) -> None:
        path = Path(out)
        if path.exists():
            raise BagError(f"output bag {path} already exists: remove it or choose another --out")
        if storage not in STORAGE:
            raise BagError(f"unknown storage {storage!r}; choose one of {sorted(STORAGE)}")
        self.node = node
        self.wanted = list(dict.fromkeys(topics))
        self.counts: dict[str, int] = {}
        self._conns: dict[str, Any] = {}
        self._subs: dict[str, Any] = {}
        self._ts = get_typestore()
        self._bag = McapBagWriter(path, fsync=fsync) if storage == "mcap" else _Sqlite3Bag(path)
        self.flush_period = flush_period
        self._flushed = time.monotonic()
        self.discover()
        self._timer = node.create_timer(0.2, self.discover)
        self._flush_timer = node.create_timer(flush_period / 4, self._flush_due)

    def _qos(self, topic: str) -> QoSProfile:
        infos = self.node.get_publishers_info_by_topic(topic)
        reliable = bool(infos) and all(
            i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos
        )
        return output_qos(1000) if reliable else sensor_qos(1000)

    def discover(self) -> None:
        """Subscribe every wanted topic whose type is now known."""
        if len(self._subs) == len(self.wanted):
            return
        known = dict(self.node.get_topic_names_and_types())
        for topic in self.wanted:
            if topic in self._subs or topic not in known:
                continue
            msgtype = known[topic][0]
            if msgtype not in self._ts.fielddefs:
                self.node.get_logger().warning(f"{topic}: type {msgtype} unknown; not recorded")
                self._subs[topic] = None
                continue
            self._conns[topic] = self._bag.add_typed_connection(topic, msgtype, self._ts)
            self.counts[topic] = 0
            self._subs[topic] = self.node.create_subscription(
                ros_class(msgtype),
                topic,
                lambda raw, t=topic: self._write(t, raw),
                self._qos(topic),
                raw=True,
            )

    def _write(self, topic: str, raw: bytes) -> None:
        self._bag.write(self._conns[topic], time.time_ns(), raw)
        self.counts[topic] += 1
        self._flush_due()

    def _flush_due(self) -> None:
        if time.monotonic() - self._flushed >= self.flush_period:
            self.flush()

    def flush(self) -> None:
        """Put everything received so far into the file (readable after a crash)."""
        self._flushed = time.monotonic()
        if self._bag.pending:
            self._bag.flush()

    def close(self) -> None:
        """Stop recording and finish the bag."""
        self.node.destroy_timer(self._timer)
        self.node.destroy_timer(self._flush_timer)
        for sub in self._subs.values():
            if sub is not None:
                self.node.destroy_subscription(sub)
        self._subs = dict.fromkeys(self._subs)
        self._bag.close()


class _Sqlite3Bag:
    """rosbags' sqlite3 writer with :class:`McapBagWriter`'s methods; :meth:`flush` commits
    (rosbags keeps one transaction open until close).
    """

    def __init__(self, path: Path) -> None:
        try:
            self._writer = Writer(path, version=9, storage_plugin=STORAGE["sqlite3"])
            self._writer.open()
        except WriterError as exc:
            raise BagError(f"cannot create bag {path}: {exc}") from exc
        self.pending = 0

    def add_typed_connection(self, topic: str, msgtype: str, typestore: Any) -> Any:
        return self._writer.add_connection(topic, msgtype, typestore=typestore)

    def write(self, conn: Any, log_ns: int, raw: bytes) -> None:
        self._writer.write(conn, log_ns, raw)
        self.pending += 1

    def flush(self) -> None:
        self._writer.storage.conn.commit()  # type: ignore[union-attr]  # the Sqlite3Writer
        self.pending = 0

    def close(self) -> None:
        self._writer.close()
