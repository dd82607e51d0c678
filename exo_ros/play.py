"""``exo play``: publish a bag's messages (their raw CDR bytes) with their original timing.

With ``--loop`` every pass shifts the header stamps by the bag's length (plus one median
message period), so downstream stamp guards see time moving forward; ``--clock`` publishes
``/clock`` (rosgraph_msgs/Clock) with the bag time of each message, for ``use_sim_time``.
"""

from __future__ import annotations

import importlib
import struct
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from itertools import pairwise
from pathlib import Path
from typing import Any

from exo_io.bagio import BagError, RawMessage, read_raw
from exo_msgs_py import topics as topic_names
from exo_msgs_py.typestore import get_typestore
from exo_ros.base import output_qos

_STAMP = struct.Struct("<iI")  # little-endian CDR: header.stamp.sec, .nanosec after 4 bytes


def ros_class(msgtype: str) -> type:
    """The rclpy message class of a ``pkg/msg/Name`` type."""
    pkg, _, name = msgtype.split("/")
    try:
        return getattr(importlib.import_module(f"{pkg}.msg"), name)
    except (ImportError, AttributeError) as exc:
        raise BagError(f"message type {msgtype} is not installed for rclpy") from exc


def _has_leading_header(msgtype: str) -> bool:
    fields = get_typestore().fielddefs[msgtype][1]
    return bool(fields) and fields[0][1] == (2, "std_msgs/msg/Header")


def shift_stamp(msg: RawMessage, offset_ns: int) -> bytes:
    """The CDR bytes with ``header.stamp`` moved by ``offset_ns`` (messages whose first field
    is a ``std_msgs/Header``, little-endian CDR); other messages unchanged.
    """
    if not offset_ns or msg.raw[1] != 1 or not _has_leading_header(msg.msgtype):
        return msg.raw
    sec, nsec = _STAMP.unpack_from(msg.raw, 4)
    sec, nsec = divmod(sec * 1_000_000_000 + nsec + offset_ns, 1_000_000_000)
    out = bytearray(msg.raw)
    _STAMP.pack_into(out, 4, sec, nsec)
    return bytes(out)


ACK_TIMEOUT = 5.0  # s a fast replay waits for its readers' acknowledgements at most


@dataclass
class Player:
    """Publishers for a bag's topics on ``node``; :meth:`publish` sends one raw message."""

    node: Any
    clock: bool = False
    depth: int = 1000
    fast: bool = False  # set by :func:`play` for ``rate <= 0``
    publishers: dict[str, Any] = field(default_factory=dict)
    sent: dict[str, int] = field(default_factory=dict)
    _clock_pub: Any = None

    def publisher(self, topic: str, msgtype: str) -> Any:
        """The (reliable) publisher of ``topic``, created on first use."""
        pub = self.publishers.get(topic)
        if pub is None:
            pub = self.node.create_publisher(ros_class(msgtype), topic, output_qos(self.depth))
            self.publishers[topic] = pub
        return pub

    def publish(self, msg: RawMessage, offset_ns: int = 0) -> None:
        """Publish ``msg`` (stamp shifted by ``offset_ns``) and, with ``clock``, ``/clock``.
        With ``fast`` (as fast as possible), every half queue of a topic waits for its
        readers' acknowledgements, so that the writer's keep-last queue drops nothing a
        reader has not received (a reader slower than the loop may still overwrite its own).
        """
        pub = self.publisher(msg.topic, msg.msgtype)
        pub.publish(shift_stamp(msg, offset_ns))
        n = self.sent[msg.topic] = self.sent.get(msg.topic, 0) + 1
        if self.fast and n % max(self.depth // 2, 1) == 0:
            from rclpy.duration import Duration

            pub.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT))
        if self.clock:
            from rosgraph_msgs.msg import Clock

            if self._clock_pub is None:
                self._clock_pub = self.node.create_publisher(Clock, topic_names.CLOCK, 10)
            c = Clock()
            c.clock.sec, c.clock.nanosec = divmod(msg.log_ns + offset_ns, 1_000_000_000)
            self._clock_pub.publish(c)


def play(
    player: Player,
    bag: str | Path,
    rate: float = 1.0,
    loop: bool = False,
    topics: Sequence[str] | None = None,
    should_stop: Any = None,
    sleep: Any = time.sleep,
) -> int:
    """Publish the bag with its timing scaled by ``1/rate`` (``rate <= 0``: as fast as
    possible); returns the number of messages sent.
    """
    messages = list(read_raw(bag, topics))
    if not messages:
        return 0
    player.fast = rate <= 0
    t0 = messages[0].log_ns
    span = messages[-1].log_ns - t0
    gaps = sorted(b.log_ns - a.log_ns for a, b in pairwise(messages))
    period = next((g for g in gaps[len(gaps) // 2 :] if g > 0), 1_000_000)
    n, lap = 0, 0
    while True:
        offset = lap * (span + period)
        start = time.monotonic()
        for m in messages:
            if should_stop is not None and should_stop():
                return n
            if rate > 0:
                wait = start + (m.log_ns - t0) * 1e-9 / rate - time.monotonic()
                if wait > 0:
                    sleep(wait)
            player.publish(m, offset)
            n += 1
        lap += 1
        if not loop:
            return n
