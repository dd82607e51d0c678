"""The inverse-dynamics frames of a gait or sizing node, from topics.

A node running apart from the inverse-dynamics node (alone, in another process, or composed
with ``exo run --frames topics``) subscribes ``/exo/joint_torques`` (coordinates, velocities,
torques), optionally the estimate topic (accelerations, for sizing) and, with force plates,
``/exo/ground_reaction/<foot>`` (the measured loads the inverse-dynamics node publishes for a
matched reader). :class:`exo_pipeline.frames.FrameJoin` joins them by stamp; each complete
frame goes to the node's ``on_frame`` exactly as the in-process hand-off gives it.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from exo_msgs.msg import JointStateEstimate
from geometry_msgs.msg import WrenchStamped
from sensor_msgs.msg import JointState

from exo_core.names import COORDINATES, FEET
from exo_dynamics.contact import GroundLoad
from exo_dynamics.inverse_dynamics import TorqueResult
from exo_msgs_py import topics
from exo_pipeline.frames import FrameJoin
from exo_sensors.joint_filter import Estimate

FrameCallback = Callable[[Estimate, TorqueResult, Any], None]
_ZERO = np.zeros(len(COORDINATES))


def _ns(stamp: Any) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def _order(names: list[str]) -> np.ndarray:
    """Indices putting a message's named arrays in ``COORDINATES`` order."""
    return np.array([names.index(c) for c in COORDINATES])


class FrameInputs:
    """Subscriptions of one node that rebuild the inverse-dynamics frames."""

    def __init__(
        self,
        node: Any,
        callback: FrameCallback,
        accelerations: bool,
        loads: bool,
        estimate_topic: str = topics.JOINT_STATE_ESTIMATE,
    ) -> None:
        self.node, self.callback = node, callback
        self.loads = loads
        parts = ["torques", *(["estimate"] * accelerations), *(list(FEET) if loads else [])]
        self.join = FrameJoin(parts)
        self._order: tuple[list[str], np.ndarray] | None = None
        qos = node.output_qos
        self.subs = [node.create_subscription(
            JointState, topics.JOINT_TORQUES, self.on_torques, qos)]
        self.topics = [topics.JOINT_TORQUES]
        if accelerations:
            self.estimate_topic = estimate_topic
            self.subs.append(node.create_subscription(
                JointStateEstimate, estimate_topic, self.on_estimate, qos))
            self.topics.append(estimate_topic)
        for foot in FEET if loads else ():
            topic = topics.GROUND_REACTION.format(foot=foot)
            self.subs.append(node.create_subscription(
                WrenchStamped, topic, lambda m, f=foot: self.on_load(f, m), qos))
            self.topics.append(topic)

    def _idx(self, names: Any) -> np.ndarray:
        names = list(names)
        if self._order is None or self._order[0] != names:
            self._order = (names, _order(names))
        return self._order[1]

    def _add(self, topic: str, part: str, stamp: Any, value: Any) -> None:
        stats = self.node.stats
        stats.received[topic] += 1
        before = stats.counts(topic)
        stats.used[topic] += 1
        slot = self.join.add(part, _ns(stamp), value)
        if slot is None:
            return
        q, qd, tau = slot["torques"]
        qdd = slot.get("estimate", _ZERO)
        est = Estimate(_ns(stamp) * 1e-9, q, qd, qdd, _ZERO, _ZERO, _ZERO)
        loads = {}
        for foot in FEET if self.loads else ():
            f, m = slot[foot]
            loads[foot] = GroundLoad(topics.GROUND_REACTION.format(foot=foot), f, m, _ZERO[:3])
        try:
            self.callback(est, TorqueResult(tau, loads), stamp)
        except Exception as exc:  # bad input is counted, never fatal
            self.node.failed(topic, exc, before)

    def on_torques(self, msg: JointState) -> None:
        """Coordinates, velocities and torques of one frame."""
        try:
            i = self._idx(msg.name)
            value = (np.asarray(msg.position)[i], np.asarray(msg.velocity)[i],
                     np.asarray(msg.effort)[i])  # fmt: skip
        except Exception as exc:  # bad input is counted, never fatal
            self.node.stats.received[topics.JOINT_TORQUES] += 1
            self.node.stats.reject(topics.JOINT_TORQUES, f"bad message: {type(exc).__name__}")
            return
        self._add(topics.JOINT_TORQUES, "torques", msg.header.stamp, value)

    def on_estimate(self, msg: JointStateEstimate) -> None:
        """Accelerations of one frame."""
        try:
            qdd = np.asarray(msg.acceleration)[self._estimate_idx(msg.name)]
        except Exception as exc:  # bad input is counted, never fatal
            self.node.stats.received[self.estimate_topic] += 1
            self.node.stats.reject(self.estimate_topic, f"bad message: {type(exc).__name__}")
            return
        self._add(self.estimate_topic, "estimate", msg.header.stamp, qdd)

    def _estimate_idx(self, names: Any) -> np.ndarray:
        names = list(names)
        cached = getattr(self, "_est_order", None)
        if cached is None or cached[0] != names:
            self._est_order = cached = (names, _order(names))
        return cached[1]

    def on_load(self, foot: str, msg: WrenchStamped) -> None:
        """One foot's load of one frame (force, moment about the world origin)."""
        f, m = msg.wrench.force, msg.wrench.torque
        value = (np.array([f.x, f.y, f.z]), np.array([m.x, m.y, m.z]))
        self._add(topics.GROUND_REACTION.format(foot=foot), foot, msg.header.stamp, value)

    def close(self) -> None:
        """Drop the subscriptions (the frames come in-process instead)."""
        for sub in self.subs:
            self.node.destroy_subscription(sub)
        self.subs = []
        self.topics = []


class FrameConsumer:
    """Mixin of a node that takes inverse-dynamics frames in :meth:`on_frame` (gait phase,
    sizing): its frame subscriptions, or in-process calls once the suite takes them.
    """

    inputs: FrameInputs | None = None

    def subscribe_frames(self: Any, accelerations: bool) -> None:
        """Subscribe the frame topics (the loads only with force plates in use)."""
        cfg = self.cfg
        self.inputs = FrameInputs(
            self,
            self.on_frame,
            accelerations=accelerations,
            loads=bool(cfg.plates) and cfg.grf.source != "estimated",
            estimate_topic=cfg.kinematics_topic or topics.JOINT_STATE_ESTIMATE,
        )
        self.monitor.expected = tuple(self.inputs.topics)

    def take_frames(self: Any) -> FrameCallback:
        """Switch to in-process frames: the subscriptions go; returns :meth:`on_frame`."""
        if self.inputs is not None:
            self.inputs.close()
            self.inputs = None
        self.monitor.expected = ()
        return self.on_frame
