"""The live suite's viewer topics (:mod:`exo_pipeline.tf_outputs`, the same bytes as offline):
``/robot_description`` latched (transient-local, reliable, depth 1), and per estimate ``/tf``
of every URDF joint and the two centre-of-pressure frames, each foot's load about its centre
of pressure (``/exo/ground_reaction/<foot>/cop``; the world-origin
``/exo/ground_reaction/<foot>`` too when the node has no estimated-GRF publisher of it) and
the load arrows (``/exo/ground_reaction/markers``). Messages go out as CDR bytes, at most
``rate`` frames per second of stamp time (a viewer draws at about 60 Hz; a frame costs about
0.2 ms), every frame when ``rate`` is 0, and only while a reader is matched (volatile
durability: a sample written to no reader reaches no one).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from geometry_msgs.msg import WrenchStamped
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import MarkerArray

from exo_dynamics.model import Biped
from exo_io.bagio import new_message
from exo_msgs_py.typestore import get_typestore
from exo_pipeline import tf_outputs as tfo
from exo_sensors.joint_filter import Estimate

LATCHED = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
_TYPES = {tfo.TF_MESSAGE: TFMessage, tfo.WRENCH: WrenchStamped, tfo.MARKER_ARRAY: MarkerArray}


class RosTools:
    """Publishers of the viewer topics on ``node``; :meth:`publish` once per frame."""

    def __init__(self, node: Node, biped: Biped, qos: Any, world_wrenches: bool,
                 rate: float = 0.0) -> None:
        """``world_wrenches``: also publish the contract's world-origin foot loads; ``rate``:
        frames per second at most (0: every frame).
        """
        self.biped = biped
        self.period_ns = round(1e9 / rate) if rate > 0 else 0
        self._last_ns: int | None = None
        self.records = tfo.ViewerRecords(biped, get_typestore(), new_message, world_wrenches)
        self.pub_description = node.create_publisher(String, tfo.ROBOT_DESCRIPTION, LATCHED)
        self.pub_description.publish(String(data=biped.urdf))
        zero = self.records.frame(0, biped.to_pin(np.zeros(biped.model.nq)), {})
        self.pubs = {topic: node.create_publisher(_TYPES[msgtype], topic, qos)
                     for topic, msgtype, _ in zero}

    def publish(self, est: Estimate, loads: Mapping[str, Any], stamp: Any) -> None:
        """The records at ``est`` with ``loads`` (foot -> object with a world ``.wrench``)."""
        if not any(p.get_subscription_count() for p in self.pubs.values()):
            return
        stamp_ns = int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)
        last = self._last_ns
        if last is not None and 0 <= stamp_ns - last < 0.9 * self.period_ns:
            return  # throttled; 10 % slack for a jittered stream at the rate itself (a stamp
            # going back, a replay restarting, publishes)
        self._last_ns = stamp_ns
        wrenches = {f: ld.wrench for f, ld in loads.items() if hasattr(ld, "wrench")}
        for topic, _, raw in self.records.frame(stamp_ns, self.biped.to_pin(est.q), wrenches):
            self.pubs[topic].publish(raw)
