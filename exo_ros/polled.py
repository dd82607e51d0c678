"""Topics taken in batches from a timer instead of one executor event per sample.

A topic that is only counted (the joint-state node's ``monitored_imus``) need not wake the
executor for each sample: :class:`PolledTopic` creates the subscription on the node's handle
without registering it with the executor, and :meth:`PolledTopic.drain` takes every waiting
sample as CDR bytes. With shared memory this halves what a 1 kHz IMU sample costs the
subscriber (``bench/receive_cost.py --poll 0.01``: about 20 against 40 us).

Each take carries the writer's publication sequence number, so a sample lost anywhere (in
transport, or overwritten in the keep-last queue between two drains) shows as a gap and is
counted as rejected (:class:`exo_ros.sequence.SequenceGaps`, as on the event
path).

The subscription uses rclpy's own binding (``_rclpy.Subscription``, as
``Node.create_subscription`` does), so it shows in the ROS graph like any other.
"""

from __future__ import annotations

from typing import Any

from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.type_support import check_is_valid_msg_type

from exo_pipeline.steps import InputStats
from exo_ros.sequence import SequenceGaps


class PolledTopic:
    """A subscription drained on demand; samples counted in ``stats.received``, sequence
    gaps in ``stats.rejected`` (reason ``sequence.GAP``).
    """

    def __init__(
        self, node: Node, msg_type: Any, topic: str, qos: QoSProfile, stats: InputStats
    ) -> None:
        check_is_valid_msg_type(msg_type)  # imports the type support
        with node.handle:
            self._handle = _rclpy.Subscription(
                node.handle, msg_type, topic, qos.get_c_qos_profile()
            )
        self.msg_type = msg_type
        self.topic = topic
        self.stats = stats
        self.gaps = SequenceGaps(stats, topic, self._handle.get_publisher_count)

    def drain(self) -> int:
        """Take every waiting sample; return how many were taken."""
        take, msg_type, observe = self._handle.take_message, self.msg_type, self.gaps.observe
        n = 0
        while (got := take(msg_type, True)) is not None:
            observe(got[1]["publication_sequence_number"])
            n += 1
        if n:
            self.stats.received[self.topic] += n
        return n

    def close(self) -> None:
        """Take what is left, then destroy the subscription."""
        self.drain()
        self._handle.destroy_when_not_in_use()
