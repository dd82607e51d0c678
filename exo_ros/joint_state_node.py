"""Joint-state estimation node: measured angles, IMUs or markers in, estimates out.

Publishes ``/exo/joint_states`` (position, velocity) and ``/exo/joint_state_estimate``
(position, velocity, acceleration and variances), stamped with the input's stamp. The input
follows ``kinematics.source`` as ``exo process`` does:

* ``joint_states``: ``/joint_states/measured`` through :class:`exo_sensors.joint_filter.KalmanBank`
  (``steps.new_estimator``), the causal filter of ``kinematics.filter: kalman``;
* ``imu``: ``/imu/<segment>`` (sensor_msgs/Imu) validated by ``sensor_inputs.ImuCollector`` and
  grouped into fusion steps by ``sensor_inputs.ImuSteps`` as offline (samples within
  ``sensors.sync_tolerance`` of a step's first stamp, one per sensor); a step is fused by the
  configured estimator (``ChainEKF`` ...) as soon as every mounted sensor is in it, or when a
  sample that cannot join it arrives, or ``imu_flush`` s after its first sample arrived (a
  sensor that dropped out);
* ``markers``: ``/mocap/markers`` (exo_msgs/MarkerSet) validated by
  ``sensor_inputs.MarkerCollector``, each frame turned into coordinates by
  ``markers.reconstruct`` (no gap filling: that needs the samples after the gap) and filtered
  by the Kalman bank.

An ``in_process`` callable (the suite sets it to the inverse-dynamics node's
``on_estimate_direct``) receives every estimate directly, beside the topic publication.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from exo_msgs.msg import JointStateEstimate, MarkerSet
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import Imu, JointState

from exo_core.errors import ConfigError
from exo_core.names import COORDINATES
from exo_msgs_py import topics
from exo_msgs_py.cdr import CdrError, NamedArraysCdr, decode_joint_state
from exo_pipeline.sensor_inputs import (
    MARKER_SET,
    ImuCollector,
    ImuStep,
    ImuSteps,
    ImuTrial,
    MarkerCollector,
    note_missing,
    parse_markers,
    parse_sensors,
)
from exo_pipeline.steps import JointStateStep, all_finite, joint_input
from exo_ros.base import ExoNode, copy_stamp, sensor_qos, stamp_seconds
from exo_ros.diagnostics import ERROR, OK, WARN
from exo_ros.polled import PolledTopic
from exo_sensors.chain_ekf import ChainEKF
from exo_sensors.imu_model import default_mounts
from exo_sensors.joint_filter import Estimate
from exo_sensors.markers import reconstruct

NAME = "exo_joint_state"


class JointStateNode(ExoNode):
    """Joint-state estimation from measured joint angles, IMUs or markers."""

    def __init__(self, config: Mapping[str, Any] | None = None, **kwargs: Any) -> None:
        super().__init__(NAME, config, **kwargs)
        cfg = self.cfg
        self.source = cfg.kinematics_source
        if cfg.filter.method != "kalman" and self.source != "imu":
            self.get_logger().info(
                f"kinematics.filter {cfg.filter.method!r} is offline-only; live nodes run "
                "the causal 'kalman' filter with the same jerk_psd and noise_std"
            )
        self.joint_step = JointStateStep(cfg.filter)  # segments, settling: as offline
        self.joints = joint_input(cfg, self.stats)
        imus = self.param(
            "monitored_imus",
            Parameter.Type.STRING_ARRAY,
            "IMU segments whose /imu/<segment> topics are only counted in /diagnostics "
            "(load for benchmarks; kinematics.source: imu subscribes the mounted ones itself)",
        )
        poll = self.param(
            "monitor_poll",
            0.01,
            "s between batch takes of the monitored IMU topics (0: one executor event a sample)",
        )
        monitored_depth = self.param(
            "monitored_qos_depth", 1000, "keep-last depth of the polled monitored IMU topics"
        )
        if poll < 0 or monitored_depth < 1:
            raise ConfigError("monitor_poll must be >= 0 and monitored_qos_depth >= 1")
        self.imu_flush = self.param(
            "imu_flush", 0.02, "s after which an incomplete IMU step is fused without the rest"
        )
        self.in_process: Callable[[Estimate, Any], None] | None = None
        self.last_estimate: Estimate | None = None
        self.non_finite = 0
        self.estimator: Any = None
        self._resets_reported = 0  # chain EKF re-initialisations already in a report
        # Both outputs go out as CDR bytes laid out once (exo_msgs_py.cdr): a few us a frame.
        self._states_cdr = NamedArraysCdr(COORDINATES, 3)
        self._estimate_cdr = NamedArraysCdr(COORDINATES, 6)
        self._no_effort = np.full(len(COORDINATES), np.nan)
        self.pub_states = self.create_publisher(JointState, topics.JOINT_STATES, self.output_qos)
        self.pub_estimate = self.create_publisher(
            JointStateEstimate, topics.JOINT_STATE_ESTIMATE, self.output_qos
        )
        if self.source == "imu":
            self._setup_imu()
        elif self.source == "markers":
            self.mmap = parse_markers(cfg.markers)
            self.markers = MarkerCollector(self.stats, self.mmap)
            self.monitor.expected = (topics.MOCAP_MARKERS,)
            self.sensor_subscription(MarkerSet, topics.MOCAP_MARKERS, self.on_markers)
        else:
            self.monitor.expected = (topics.JOINT_STATES_MEASURED,)
            self.sensor_subscription(
                JointState, topics.JOINT_STATES_MEASURED, self.on_measured, raw=True
            )
        self.polled: list[PolledTopic] = []
        for seg in imus or ():
            topic = topics.imu(seg)
            if poll > 0:
                qos = sensor_qos(monitored_depth)
                self.polled.append(PolledTopic(self, Imu, topic, qos, self.stats))
            else:
                self.sensor_subscription(
                    Imu, topic, lambda _raw, t=topic: self._count(t), raw=True
                )
        if self.polled:
            self.create_timer(poll, self._drain_polled)

    def _setup_imu(self) -> None:
        sc = parse_sensors(self.cfg.sensors)
        mounts = sc.mounts or default_mounts(self.cfg.biped(), topics.IMU_SEGMENTS)
        if not sc.mounts:
            self.stats.notes["sensors.imu: no mountings in config, defaults used"] += 1
        self.sensor_cfg, self.mounts = sc, mounts
        if sc.smoother != "none":
            self.get_logger().info(
                f"sensors.smoother {sc.smoother!r} is offline-only; the live EKF stays causal"
            )
        self.imus = ImuCollector(self.stats, set(sc.mounts) or None,
                                 reject_implausible=self.cfg.kinematics_implausible == "reject")
        # the steps of offline's ImuCollector.steps, each fused once complete
        self.imu_steps = ImuSteps(sc.sync_tolerance, complete=len(mounts))
        self.monitor.expected = tuple(topics.imu(s) for s in mounts)
        for seg in mounts:
            self.sensor_subscription(Imu, topics.imu(seg), lambda m, s=seg: self.on_imu(s, m))
        self.create_timer(max(self.imu_flush / 2, 1e-3), self._flush_stale)

    def _count(self, topic: str) -> None:
        self.stats.received[topic] += 1

    def _drain_polled(self) -> None:
        for p in self.polled:
            p.drain()

    def destroy_node(self) -> None:
        """Count the polled topics' last samples, then destroy the node."""
        for p in self.polled:
            p.close()
        self.polled = []
        super().destroy_node()

    def on_measured(self, raw: bytes) -> None:
        """Decode a JointState (CDR bytes), step the filter, publish both outputs with the
        measurement's stamp.
        """
        before = self.stats.counts(topics.JOINT_STATES_MEASURED)
        try:
            try:
                sec, nanosec, names, position = decode_joint_state(raw)
            except CdrError:  # not little-endian CDR: let rclpy decode it
                msg = deserialize_message(raw, JointState)
                sec, nanosec = msg.header.stamp.sec, msg.header.stamp.nanosec
                names, position = tuple(msg.name), np.array(msg.position, float)
            stamp = Time(sec=sec, nanosec=nanosec)
            t = stamp_seconds(stamp)
            z = self.joints.parse(t, names, list(position))
            if z is None:
                return
            est = self._filter(t, z, self.joints.guard.resumed)
        except Exception as exc:  # bad input is counted, never fatal
            self.failed(topics.JOINT_STATES_MEASURED, exc, before)
            return
        self.publish(est, stamp)

    def _filter(self, t: float, z: np.ndarray, restart: str | None) -> Estimate:
        """The joint-state step; a new segment is logged and counted."""
        step = self.joint_step
        n = len(step.segments)
        est = step.step(t, z, restart)
        if len(step.segments) > n and n:
            seg = step.segments[-1]
            kind = "stamp gap" if seg.reason.startswith("stamp gap") else seg.reason[:18]
            self.stats.notes[f"filter segments restarted: {kind.strip()}"] += 1
            self.get_logger().warning(
                f"new joint-state filter segment at {seg.start:.3f} s: {seg.reason}"
            )
        return est

    def on_markers(self, msg: MarkerSet) -> None:
        """Validate a marker frame, reconstruct its coordinates, filter, publish."""
        topic = topics.MOCAP_MARKERS
        before = self.stats.counts(topic)
        try:
            t = stamp_seconds(msg.header.stamp)
            n = len(self.markers.t)
            self.markers.add(topic, MARKER_SET, t, msg)
            if len(self.markers.t) == n:
                return  # rejected (counted)
            frame = self.markers.frames.pop()
            self.markers.t.pop()
            z = reconstruct(self.mmap, dict(zip(self.mmap.names, frame, strict=True)))
            if not np.isfinite(z).all():
                self.stats.notes[f"{topic}: frames with a coordinate occluded"] += 1
            est = self._filter(t, z, self.markers.guard.resumed)
        except Exception as exc:  # bad input is counted, never fatal
            self.failed(topic, exc, before)
            return
        self.publish(est, copy_stamp(msg.header.stamp))

    def on_imu(self, seg: str, msg: Imu) -> None:
        """Validate an IMU sample and add it to the current fusion step (fused when complete,
        or when this sample cannot join it).
        """
        topic = topics.imu(seg)
        before = self.stats.counts(topic)
        try:
            t = stamp_seconds(msg.header.stamp)
            reading = self.imus.validate(topic, t, msg)
            if reading is None:
                return  # rejected (counted)
        except Exception as exc:  # bad input is counted, never fatal
            self.failed(topic, exc, before)
            return
        meta = (copy_stamp(msg.header.stamp), time.monotonic())  # kept if it starts a step
        for step in self.imu_steps.add(t, seg, reading, meta):
            self._fuse(step)

    def _flush_stale(self) -> None:
        p = self.imu_steps.pending
        if p is not None and time.monotonic() - p[2][1] >= self.imu_flush:
            self.stats.notes["IMU steps fused incomplete after imu_flush"] += 1
            self._fuse(self.imu_steps.flush())

    def _fuse(self, step: ImuStep | None) -> None:
        if step is None:
            return
        t, readings, (stamp, _) = step
        note_missing(self.stats, readings, self.mounts)
        try:
            if self.estimator is None:
                trial = ImuTrial([(t, readings)], self.sensor_cfg, self.mounts)
                self.estimator = trial.estimator(self.cfg.biped())
            est = self.estimator.step(t, readings)
        except Exception as exc:  # a failing step is counted, never fatal
            self.stats.notes[f"IMU fusion step failed: {type(exc).__name__}"] += 1
            return
        self.publish(est, stamp)

    def publish(self, est: Estimate, stamp: Any) -> None:
        """Publish both outputs of one estimate (and hand it on in-process)."""
        self.last_estimate = est
        if not all_finite(est.q):
            self.non_finite += 1
        sec, nanosec = stamp.sec, stamp.nanosec
        # Encoded and written only for a matched reader (1 us to ask, about 10 us saved each):
        # with volatile durability a sample written with no reader reaches no one.
        if self.pub_states.get_subscription_count():
            self.pub_states.publish(
                self._states_cdr.encode(sec, nanosec, est.q, est.qd, self._no_effort)
            )
        if self.pub_estimate.get_subscription_count():
            self.pub_estimate.publish(
                self._estimate_cdr.encode(
                    sec, nanosec, est.q, est.qd, est.qdd, est.var_q, est.var_qd, est.var_qdd
                )
            )
        if self.in_process is not None:
            self.in_process(est, stamp)

    def health(self) -> tuple[int, str, list[tuple[str, str]]]:
        est = self.last_estimate
        if est is None:
            return WARN, "no estimate yet", []
        tracking = np.isfinite(est.q)
        std = np.sqrt(est.var_q[tracking]) if tracking.any() else np.array([np.nan])
        level = OK if tracking.all() else WARN
        msg = (
            "ok"
            if tracking.all()
            else (
                "not tracked yet: "
                + ", ".join(c for c, k in zip(COORDINATES, tracking, strict=True) if not k)
            )
        )
        values = [
            ("coordinates tracked", f"{int(tracking.sum())}/{len(COORDINATES)}"),
            ("max position std", f"{float(np.max(std)):.3g}"),
            ("frames with a non-finite estimate", str(self.non_finite)),
            ("last stamp (s)", f"{est.t:.6f}"),
        ]
        chain = getattr(self.estimator, "ekf", self.estimator)
        if isinstance(chain, ChainEKF):
            c_level, c_msg, c_values = self._chain_health(chain)
            values += c_values
            if c_level > OK:
                msg = c_msg if level == OK else f"{msg}; {c_msg}"
                level = max(level, c_level)
        return level, msg, values

    def _chain_health(self, chain: ChainEKF) -> tuple[int, str, list[tuple[str, str]]]:
        """The chain EKF's innovation check: WARN for a re-initialisation since the last
        report or a sensor silent for the whole window, ERROR while one is diverged with
        ``reinit`` off.
        """
        h = chain.health
        worst, nis = h.worst
        values = [(f"innovation NIS/dof {s}", f"{v:.2f}") for s, v in sorted(h.nis.items())]
        values += [
            ("innovation bound (NIS/dof)", f"{h.bound:g}"),
            ("re-initialisations", str(h.resets)),
            ("last re-initialisation (s)", "-" if h.last_reset is None else f"{h.last_reset:.3f}"),
            ("last re-initialisation sensor", h.last_reset_sensor or "-"),
        ]
        level, problems = OK, []
        if h.resets > self._resets_reported:
            level = WARN
            problems.append(
                f"{h.resets - self._resets_reported} re-initialisation(s) after diverged "
                f"innovations (last: {h.last_reset_sensor})"
            )
            self._resets_reported = h.resets
        elif h.diverged:
            level = ERROR
            problems.append(f"innovations diverged on {worst} (NIS/dof {nis:.0f})")
        settled = h.t - chain.monitor.since >= chain.monitor.window
        silent = sorted(s for s, v in h.nis.items() if settled and not np.isfinite(v))
        if silent:
            level = max(level, WARN)
            problems.append("not tested (silent, or back for less than the window): "
                            + ", ".join(silent))
        return level, "; ".join(problems), values


def main(argv: list[str] | None = None) -> int:
    """``exo-joint-states`` (``exo node joint_state``): this node alone."""
    from exo_ros.commands import node_main

    return node_main("joint_state", argv)
