"""Inverse-dynamics node: joint-state estimates and plate wrenches in, joint torques out.

Subscribes ``/exo/joint_state_estimate`` (or the config's ``kinematics.input``) and
``/forceplate/<name>/wrench`` for every configured plate; publishes ``/exo/joint_torques``
(``effort`` in N m, joints then pelvis residuals as ``exo process`` writes them), stamped with
the estimate's stamp. An estimate waits until every plate has a sample at or after its time
(so the wrench is interpolated between the same samples as offline), or until that plate has
been silent for ``plate_timeout`` seconds. With plates it also writes each frame's measured
foot loads on ``/exo/ground_reaction/foot_r|foot_l`` while a reader is matched (the gait and
sizing nodes on their topics).

With ``grf: {source: estimated}`` no plate is subscribed: the ground reaction comes from the
floating-base dynamics, causally (``wearable_torques.EstimatedTorqueStep``: foot-kinematics
contact, Ren et al. 2008's split with the double-support duration predicted by the last one),
and the node also publishes ``/exo/joint_torque_uncertainty`` (``effort`` = torque std) and
``/exo/ground_reaction/foot_r|foot_l`` (WrenchStamped, world origin), both with the estimate's
stamp.
"""

from __future__ import annotations

import struct
import time
from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from exo_msgs.msg import JointStateEstimate
from geometry_msgs.msg import WrenchStamped
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState

from exo_core.errors import ConfigError, InputError
from exo_core.names import COORDINATES, FEET
from exo_dynamics.inverse_dynamics import InverseDynamics, TorqueResult
from exo_msgs_py import topics
from exo_msgs_py.cdr import CdrError, NamedArraysCdr, decode_wrench
from exo_pipeline.offline import TORQUE_NAMES
from exo_pipeline.plausibility import outside_anatomy
from exo_pipeline.steps import (
    StampGuard,
    TorqueGate,
    TorqueStep,
    all_finite,
    gate_applies,
    is_input_error,
    plate_buffers,
    upstream_estimate,
)
from exo_pipeline.wearable_torques import GRF_TOPIC, UNCERTAINTY_TOPIC, EstimatedTorqueStep
from exo_ros.base import ExoNode, copy_stamp, stamp_seconds
from exo_ros.diagnostics import OK, WARN
from exo_sensors.joint_filter import Estimate

NAME = "exo_inverse_dynamics"
DIRECT = "estimates (in-process from exo_joint_state)"
_REORDER = np.array([COORDINATES.index(c) for c in TORQUE_NAMES])


_LATENCY = struct.Struct("<qq")  # publish time, input stamp (ns)
HAND_IDLE = 0.05  # s without frames after which held frames go to the listeners


class InverseDynamicsNode(ExoNode):
    """Torques by RNEA with plate loads, one per joint-state estimate."""

    def __init__(self, config: Mapping[str, Any] | None = None, **kwargs: Any) -> None:
        super().__init__(NAME, config, **kwargs)
        cfg = self.cfg
        self.estimated = cfg.grf.source == "estimated"
        plates = {} if self.estimated else cfg.plates
        if self.estimated and cfg.plates:
            self.get_logger().info("grf.source estimated: force plates are not subscribed")
        self.input_topic = cfg.kinematics_topic or topics.JOINT_STATE_ESTIMATE
        self.monitor.expected = (self.input_topic, *map(topics.forceplate_wrench, plates))
        self.plate_timeout = self.param(
            "plate_timeout", 0.05, "s of plate silence after which estimates stop waiting for it"
        )
        self.max_pending = self.param(
            "max_pending", 1000, "estimates waiting for plate data before the oldest is forced"
        )
        log = self.param(
            "latency_log",
            "",
            "file to append (publish time ns, input stamp ns) of every torque to, as int64 "
            "pairs (benchmarks: stamp-to-publication latency); empty = off",
        )
        # closed in destroy_node
        self._latency_log = Path(log).open("ab") if log else None  # noqa: SIM115
        biped = cfg.biped()
        self.plates = {n: b for n, b in plate_buffers(cfg, self.stats).items() if n in plates}
        self.torque_step = TorqueStep(biped, InverseDynamics(biped, plates), self.plates)
        self.step: Callable[[Estimate], TorqueResult] = self.torque_step
        if self.estimated:
            self.estimated_step = EstimatedTorqueStep(
                biped, cfg.grf.split, cfg.grf.heel_strike_delay, cfg.grf.toe_off_lead
            )
            self.step = self._estimated
            self.pub_std = self.create_publisher(
                JointState, UNCERTAINTY_TOPIC, self.output_qos
            )
            self.pub_grf = {
                f: self.create_publisher(WrenchStamped, GRF_TOPIC.format(foot=f), self.output_qos)
                for f in FEET
            }
            self._stamp: Any = None
        self.guard = StampGuard()
        # no torque from a settling filter or angles bridged too long (as offline)
        self.gate = (TorqueGate(cfg.filter)
                     if gate_applies(cfg.kinematics_source, cfg.kinematics_topic) else None)
        self.pending: deque[tuple[Estimate, Any]] = deque()
        now = time.monotonic()
        self._last_plate_rx = dict.fromkeys(cfg.plates, now)
        self.forced = 0  # estimates processed without waiting for every plate
        self.published = 0
        self.step_seconds = 0.0
        # In-process consumers of every frame (gait phase, sizing): (estimate, result, stamp).
        self.frame_listeners: list[Callable[[Estimate, TorqueResult, Any], None]] = []
        self.hold_after = self.param(
            "hold_frames_after",
            0.001,
            "s: while torques go out later than this after their input stamps (the suite behind "
            "its inputs), frames wait for the gait and sizing nodes until it has caught up, so "
            "the torque path catches up first (0: never; only for stamps within 1 s of this "
            "host's clock, not replayed bags or simulated time)",
        )
        self.hold_max = self.param(
            "hold_frames_max", 100, "frames held back at most (beyond, the oldest are handed on)"
        )
        if self.hold_after < 0 or self.hold_max < 0:
            raise ConfigError("hold_frames_after and hold_frames_max must be >= 0")
        self._held: deque[tuple[Estimate, TorqueResult, Any]] = deque()
        self.frames_held = 0  # frames that waited at least once
        self._last_frame = time.monotonic()
        self.pub = self.create_publisher(JointState, topics.JOINT_TORQUES, self.output_qos)
        # With plates, the measured foot loads too (for a gait or sizing node on its topics),
        # written only while a reader is matched.
        self.pub_loads = {} if self.estimated or not plates else {
            f: self.create_publisher(WrenchStamped, GRF_TOPIC.format(foot=f), self.output_qos)
            for f in FEET
        }
        self._est_loads: dict[str, Any] = {}  # the estimated-GRF step's last foot loads
        self.ros_tools = None  # /robot_description, /tf, foot wrenches (nodes/ros_tools.py)
        viewer_rate = self.param("viewer_rate", 100.0, "Hz of stamp time at most for /tf and "
                                 "the feet's loads (0: every frame)")
        if self.param("viewer_topics", True, "publish /robot_description (latched), /tf and "
                      "the feet's loads for RViz / Foxglove"):
            try:
                from exo_ros.ros_tools import RosTools
            except ImportError as exc:  # a venv built before tf2_msgs was: `make venv`
                self.get_logger().warning(f"viewer topics off: {exc} (run `make venv`)")
            else:
                # the world-origin foot loads are this node's own topics (pub_loads, pub_grf)
                self.ros_tools = RosTools(self, biped, self.output_qos, False, viewer_rate)
        self._torques_cdr = NamedArraysCdr(TORQUE_NAMES, 3)  # the torque message as CDR bytes
        self.estimate_sub: Any = self.create_subscription(
            JointStateEstimate, self.input_topic, self.on_estimate, self.output_qos
        )
        for name in plates:
            self.sensor_subscription(
                WrenchStamped,
                topics.forceplate_wrench(name),
                lambda raw, n=name: self.on_wrench_raw(n, raw),
                raw=True,
            )
        self.create_timer(max(min(self.plate_timeout, HAND_IDLE) / 2, 1e-3), self._on_timer)

    def _on_timer(self) -> None:
        """Estimates whose plates went silent (``plate_timeout``); held frames once idle."""
        if self.plates:
            self.drain()
        self._hand_idle()

    def on_wrench(self, name: str, msg: WrenchStamped) -> None:
        """Buffer a plate sample, then process the estimates it completes."""
        topic = topics.forceplate_wrench(name)
        before = self.stats.counts(topic)
        try:
            f, m = msg.wrench.force, msg.wrench.torque
            self.plates[name].add(stamp_seconds(msg.header.stamp), (f.x, f.y, f.z), (m.x, m.y, m.z))
        except Exception as exc:  # bad input is counted, never fatal
            self.failed(topic, exc, before)
            return
        self._last_plate_rx[name] = time.monotonic()
        self.drain()

    def on_wrench_raw(self, name: str, raw: bytes) -> None:
        """A plate sample as CDR bytes, decoded with two ``struct`` reads (about 4x cheaper
        than rclpy's deserialization into a message); bytes that are not little-endian CDR go
        to rclpy's deserializer, as the joint-state node's.
        """
        topic = topics.forceplate_wrench(name)
        before = self.stats.counts(topic)
        try:
            try:
                sample = decode_wrench(raw)
            except CdrError:
                try:
                    msg = deserialize_message(raw, WrenchStamped)
                except Exception as exc:  # rclpy's own error for bytes it cannot read
                    raise InputError(f"undecodable WrenchStamped: {exc}") from None
                f, m = msg.wrench.force, msg.wrench.torque
                sample = (stamp_seconds(msg.header.stamp), (f.x, f.y, f.z, m.x, m.y, m.z))
            self.plates[name].add_wrench(*sample)
        except Exception as exc:  # bad input is counted, never fatal
            self.failed(topic, exc, before)
            return
        self._last_plate_rx[name] = time.monotonic()
        self.drain()

    def on_estimate(self, msg: JointStateEstimate) -> None:
        """Validate an estimate (as offline does for an upstream topic) and queue it."""
        before = self.stats.counts(self.input_topic)
        try:
            est = upstream_estimate(
                msg, stamp_seconds(msg.header.stamp), self.guard, self.stats, self.input_topic
            )
        except Exception as exc:  # bad input is counted, never fatal
            self.failed(self.input_topic, exc, before)
            return
        if est is not None:
            self.pending.append((est, copy_stamp(msg.header.stamp)))
            self.drain()

    def take_direct(self) -> Callable[[Estimate, Any], None]:
        """Switch the estimate input to in-process calls: the topic subscription is dropped
        and the returned callable (for the joint-state node's ``in_process``) queues each
        estimate with the checks the topic path applies.
        """
        if self.estimate_sub is not None:
            self.destroy_subscription(self.estimate_sub)
            self.estimate_sub = None
        self.input_topic = DIRECT
        self.monitor.expected = (DIRECT, *self.monitor.expected[1:])
        return self.on_estimate_direct

    def on_estimate_direct(self, est: Estimate, stamp: Any) -> None:
        """An estimate handed over in-process (no DDS hop); counted like a topic sample."""
        self.stats.received[DIRECT] += 1
        if not all_finite(est.q, est.qd, est.qdd):
            self.stats.reject(DIRECT, "non-finite estimate")
            return
        reason = self.guard.check(est.t)
        if reason:
            self.stats.reject(DIRECT, reason)
            return
        self.stats.used[DIRECT] += 1
        self.pending.append((est, stamp))
        self.drain()

    def _waiting(self, t: float, now: float) -> bool:
        for name, buf in self.plates.items():
            if not buf.ready(t) and now - self._last_plate_rx[name] < self.plate_timeout:
                return True
        return False

    def drain(self) -> None:
        """Compute and publish every queued estimate whose plate data is complete."""
        now = time.monotonic()
        while self.pending:
            est, stamp = self.pending[0]
            if self._waiting(est.t, now):
                if len(self.pending) <= self.max_pending:
                    return
                self.forced += 1
            self.pending.popleft()
            self._stamp = stamp
            start = time.perf_counter()
            out = self.step(est)
            self.step_seconds = time.perf_counter() - start
            for what in outside_anatomy(est.q, est.qd):  # counted, as offline's warnings
                self.stats.notes[f"estimate: {what} (units, a mounting or a sign wrong?)"] += 1
            if self.gate is not None and not self.gate(est):
                # published as NaN (unknown), as offline: settling filter or bridged angles
                out = replace(out, tau=np.full(len(COORDINATES), np.nan))
            self.pub.publish(
                self._torques_cdr.encode(
                    stamp.sec, stamp.nanosec, est.q, est.qd, out.tau, index=_REORDER
                )
            )
            self.published += 1
            if self.ros_tools is not None:
                self.ros_tools.publish(est, self._est_loads if self.estimated else out.loads,
                                       stamp)
            now_ns, stamp_ns = time.time_ns(), stamp.sec * 1_000_000_000 + stamp.nanosec
            if self._latency_log is not None:
                self._latency_log.write(_LATENCY.pack(now_ns, stamp_ns))
            if self.pub_loads:
                self._publish_loads(out.loads, stamp)
            if self.frame_listeners:
                self._hand(est, out, stamp, now_ns - stamp_ns)
            for buf in self.plates.values():
                buf.prune(est.t)

    def _publish_loads(self, loads: Mapping[str, Any], stamp: Any) -> None:
        """``/exo/ground_reaction/<foot>``: a frame's plate loads (zero in swing)."""
        for foot, pub in self.pub_loads.items():
            if not pub.get_subscription_count():
                continue
            msg = WrenchStamped()
            msg.header.stamp, msg.header.frame_id = stamp, "world"
            ld = loads.get(foot)
            if ld is not None:
                f, m = msg.wrench.force, msg.wrench.torque
                f.x, f.y, f.z, m.x, m.y, m.z = (float(x) for x in ld.wrench)
            pub.publish(msg)

    def _hand(self, est: Estimate, out: TorqueResult, stamp: Any, lag_ns: int) -> None:
        """Give the frame listeners this frame, or hold it back while the suite is behind its
        inputs (``hold_frames_after``); when it is not, the oldest held frame goes along
        with the current one, so the held frames drain one a frame, in order.
        """
        held = self._held
        held.append((est, out, stamp))
        self._last_frame = time.monotonic()
        if self.hold_after > 0 and self.hold_after * 1e9 < lag_ns < 1e9:
            self.frames_held += 1
            n = len(held) - self.hold_max
        else:
            n = 2
        for _ in range(min(n, len(held))):
            self._hand_one()

    def _hand_one(self) -> None:
        est, out, stamp = self._held.popleft()
        for listener in self.frame_listeners:
            listener(est, out, stamp)

    def _hand_idle(self) -> None:
        """Hand every held frame on once no frame has come for ``HAND_IDLE`` s."""
        if self._held and time.monotonic() - self._last_frame >= HAND_IDLE:
            while self._held:
                self._hand_one()

    def _estimated(self, est: Estimate) -> TorqueResult:
        """The plate-free step: torques returned, their std and the foot loads published.

        The frame listeners get no loads (as offline without plates: gait events from foot
        kinematics, sizing without plate strikes).
        """
        try:
            res, _ = self.estimated_step(est)
        except Exception as exc:  # a failing step is counted, never fatal
            self.stats.notes[f"estimated ground reaction failed: {type(exc).__name__}"] += 1
            self._est_loads = {}
            if not is_input_error(exc):
                self.internal_error(exc, "in the plate-free ground reaction")
            return TorqueResult(np.full(len(COORDINATES), np.nan))
        std = JointState(
            name=list(TORQUE_NAMES),
            position=np.sqrt(np.nan_to_num(est.var_q[_REORDER], nan=0.0)).tolist(),
            velocity=np.sqrt(np.nan_to_num(est.var_qd[_REORDER], nan=0.0)).tolist(),
            effort=res.tau_std[_REORDER].tolist(),
        )
        std.header.stamp = self._stamp
        self.pub_std.publish(std)
        for foot, pub in self.pub_grf.items():
            msg = WrenchStamped()
            msg.header.stamp, msg.header.frame_id = self._stamp, "world"
            ld = res.loads.get(foot)
            if ld is not None:
                f, m = msg.wrench.force, msg.wrench.torque
                f.x, f.y, f.z, m.x, m.y, m.z = (float(x) for x in ld.wrench)
            pub.publish(msg)
        self._est_loads = res.loads
        return TorqueResult(res.tau)

    def health(self) -> tuple[int, str, list[tuple[str, str]]]:
        missing = dict(self.torque_step.missing_plate)
        unplaced = dict(self.torque_step.dynamics.unplaced)
        anatomy = {k: n for k, n in self.stats.notes.items() if k.startswith("estimate: ")}
        level = WARN if missing or self.forced or unplaced or anatomy else OK
        values = [
            ("torques published", str(self.published)),
            ("estimates waiting for plates", str(len(self.pending))),
            ("estimates forced past max_pending", str(self.forced)),
            ("last RNEA step (ms)", f"{self.step_seconds * 1e3:.3f}"),
            ("frames held for gait and sizing", str(len(self._held))),
            ("frames held back (total)", str(self.frames_held)),
        ]
        values += [(f"frames without plate {n}", str(c)) for n, c in missing.items()]
        values += [(f"plate {n} loads no foot could take (non-finite)", str(c))
                   for n, c in unplaced.items()]
        if self.gate is not None and self.gate.frames:
            values.append(("frames without torques: filter settling", str(self.gate.unsettled)))
            values += [(f"frames without torques: {c} bridged too long", str(n))
                       for c, n in self.gate.bridged.items()]
            if self.gate.bridged:
                level = max(level, WARN)
        if self.estimated:
            es = self.estimated_step
            values += [
                ("ground reaction", f"estimated, split {es.rule}"),
                ("support", "+".join(es.last_support.feet) or "none yet"),
                ("predicted double support (s)", f"{es.support.t_ds:.3f}"),
            ]
        values += [(f"plate {n} buffered samples", str(len(b.t))) for n, b in self.plates.items()]
        msg = "ok" if level == OK else "; ".join(
            [f"frames without plate load: {missing}"] * bool(missing)
            + [f"{sum(anatomy.values())} estimates outside anatomical ranges or rates"]
            * bool(anatomy)
            + [f"{self.forced} estimates forced past max_pending"] * bool(self.forced)
            + [f"{sum(unplaced.values())} plate loads no foot could take"] * bool(unplaced)
        )
        return level, msg, values

    def destroy_node(self) -> None:
        """Hand the held frames on, close the latency log (if any), destroy the node."""
        while self._held:
            try:
                self._hand_one()
            except Exception as exc:  # a listener already destroyed: counted, not raised
                self.stats.notes[f"held frame not handed on: {type(exc).__name__}"] += 1
        if self._latency_log is not None:
            self._latency_log.close()
            self._latency_log = None
        super().destroy_node()

    @staticmethod
    def effort_of(msg: JointState) -> np.ndarray:
        """The torques of a published message in ``COORDINATES`` order (for tests)."""
        names = list(msg.name)
        return np.array([msg.effort[names.index(c)] for c in COORDINATES])


def main(argv: list[str] | None = None) -> int:
    """``exo-inverse-dynamics`` (``exo node inverse_dynamics``): this node alone."""
    from exo_ros.commands import node_main

    return node_main("inverse_dynamics", argv)
