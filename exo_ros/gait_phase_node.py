"""Gait node: per inverse-dynamics frame, gait events and the gait/activity phase.

Publishes ``/exo/gait_events`` (one exo_msgs/GaitEvent per event, stamped with the frame
that confirmed it; ``event_time`` is when it happened) and ``/exo/gait_phase`` (one
exo_msgs/GaitPhase per frame, stamped with the frame's input stamp). The step is
:class:`exo_pipeline.live_steps.GaitStep`: the plate, foot-kinematics and sit-to-stand
detectors of :mod:`exo_sensors` and the causal ``GaitPhaseEstimator``.

The frames come from the inverse-dynamics node's topics (:mod:`exo_ros.frame_inputs`:
``/exo/joint_torques`` and, with force plates, ``/exo/ground_reaction/<foot>``), or, composed
by ``exo run`` with ``--frames in_process`` (the default), as direct calls of
:meth:`GaitPhaseNode.on_frame` (:meth:`take_frames` drops the subscriptions).
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Mapping
from typing import Any

from builtin_interfaces.msg import Time
from exo_msgs.msg import GaitEvent, GaitPhase

from exo_dynamics.inverse_dynamics import TorqueResult
from exo_msgs_py import topics
from exo_msgs_py.cdr import GaitPhaseCdr
from exo_pipeline.live_steps import GaitFrame, GaitStep
from exo_ros.base import ExoNode
from exo_ros.diagnostics import OK, WARN
from exo_ros.frame_inputs import FrameConsumer
from exo_sensors import gait_events as ge
from exo_sensors.joint_filter import Estimate

NAME = "exo_gait_phase"
FRAMES = "inverse-dynamics frames"


def _time(seconds: float) -> Time:
    ns = round(max(seconds, 0.0) * 1e9)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


class GaitPhaseNode(FrameConsumer, ExoNode):
    """Gait events and phase from the inverse-dynamics frames."""

    def __init__(self, config: Mapping[str, Any] | None = None, **kwargs: Any) -> None:
        super().__init__(NAME, config, **kwargs)
        self.publish_phase = self.param(
            "publish_phase",
            True,
            "publish /exo/gait_phase for every frame (written only while a reader is matched)",
        )
        plates = bool(self.cfg.plates) and self.cfg.grf.source != "estimated"
        self.gait = GaitStep(self.cfg.biped(), use_plates=plates)  # estimated: not subscribed
        self.event_counts: Counter[str] = Counter()
        self.last: GaitFrame | None = None
        self.pub_events = self.create_publisher(GaitEvent, topics.GAIT_EVENTS, self.output_qos)
        self.pub_phase = self.create_publisher(GaitPhase, topics.GAIT_PHASE, self.output_qos)
        self._phase_cdr = GaitPhaseCdr()
        self.subscribe_frames(accelerations=False)

    def on_frame(self, est: Estimate, out: TorqueResult, stamp: Any) -> None:
        """Step the detectors on one frame; publish its events and phase."""
        before = self.stats.counts(FRAMES)
        self.stats.received[FRAMES] += 1
        try:
            g = self.gait.step(est.t, est.q, est.qd, out.loads)
        except Exception as exc:  # bad input is counted, never fatal
            self.failed(FRAMES, exc, before)
            return
        self.stats.used[FRAMES] += 1
        self.last = g
        for e in g.events:
            m = GaitEvent(leg=e.leg, event=e.event, source=e.source, latency=float(e.latency))
            m.header.stamp = stamp
            m.event_time = _time(e.time)
            self.pub_events.publish(m)
            self.event_counts[f"{e.source} {e.leg} {e.event}"] += 1
        # Encoded and written only for a matched reader, as the joint-state node's outputs:
        # with volatile durability a phase written with no reader reaches no one.
        if self.publish_phase and self.pub_phase.get_subscription_count():
            self.pub_phase.publish(phase_bytes(g, stamp, self._phase_cdr))

    def health(self) -> tuple[int, str, list[tuple[str, str]]]:
        g = self.last
        if g is None:
            return WARN, "no frames yet (from the inverse-dynamics node)", []
        values = [
            ("phase source", self.gait.source),
            ("activity", g.activity),
            ("heel strikes (phase source)", str(self.gait.strikes)),
            ("cadence (steps/min)", f"{g.cadence:.1f}"),
        ]
        values += [(f"events: {k}", str(n)) for k, n in sorted(self.event_counts.items())]
        if self.inputs is not None:
            values.append(("frames incomplete (dropped)", str(self.inputs.join.dropped)))
        return OK, "ok", values


def phase_bytes(g: GaitFrame, stamp: Any, cdr: GaitPhaseCdr) -> bytes:
    """The serialized GaitPhase of one frame (as ``gait_outputs.write_gait`` fills it
    offline), without an rclpy message object (:mod:`exo_msgs_py.cdr`).
    """
    ph = [g.phases[leg] for leg in ge.LEGS]
    return cdr.encode(
        stamp.sec,
        stamp.nanosec,
        g.activity,
        g.activity_phase,
        float(g.activity_fraction),
        ge.LEGS,
        [p.phase for p in ph],
        [p.sub_phase for p in ph],
        [float(p.cycle_fraction) for p in ph],
        [float(p.stride_time) for p in ph],
        float(g.cadence) if math.isfinite(g.cadence) else 0.0,
    )


def main(argv: list[str] | None = None) -> int:
    """``exo-gait-phase`` (``exo node gait_phase``): this node alone."""
    from exo_ros.commands import node_main

    return node_main("gait_phase", argv)
