"""Actuator-sizing node: per inverse-dynamics frame, statistics and motor choice.

Publishes ``/exo/actuator_sizing`` (exo_msgs/ActuatorSizing, filled by
``sizing_report.fill_message``) after every completed right-leg stride, with the statistics
of the frames so far (stamped with the stride's end, as ``exo process`` does), and once more
over everything when the frames stop for ``idle_publish`` seconds (the end of a replayed bag:
``exo process``'s final message). The step is
:class:`exo_pipeline.live_steps.SizingStep` over ``exo_sizing.selection``.

Frames come from the inverse-dynamics node's topics (:mod:`exo_ros.frame_inputs`:
``/exo/joint_torques``, the estimate topic for the accelerations and, with force plates,
``/exo/ground_reaction/<foot>``), or in-process when ``exo run`` composes it with
``--frames in_process`` (the default; :meth:`take_frames`).
The step reduces each second of frames once (motor search and statistics) and sizes the
frames kept after every stride (about 40 ms a stride with a full 120-s history and
``config/actuators.yaml``; ``bench/sizing_cost.py``), too long for the executor that carries
the torques, so by default (``worker: true``) the step runs in a separate process (the second
core, at ``worker_nice``). The node puts the frames in batches every ``batch_period`` s on a
multiprocessing queue (its feeder thread writes them, so the timer never blocks) and
publishes what comes back; the frames sent but not yet stepped by the worker are reported as
its backlog.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import time
from collections import deque
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from exo_msgs.msg import ActuatorSizing
from rclpy.parameter import Parameter

from exo_core.errors import ConfigError
from exo_dynamics.inverse_dynamics import TorqueResult
from exo_msgs_py import topics
from exo_pipeline.live_steps import (
    SizingStep,
    foot_fz,
    packed_batch,
    sizing_fields,
    sizing_worker,
)
from exo_pipeline.sizing_outputs import DEFAULT_ACTUATORS
from exo_pipeline.steps import is_input_error
from exo_ros.base import ExoNode
from exo_ros.diagnostics import OK, WARN
from exo_ros.frame_inputs import FrameConsumer
from exo_ros.gait_phase_node import FRAMES, _time
from exo_sensors import gait_events as ge
from exo_sensors.joint_filter import Estimate
from exo_sizing.catalogue import load_actuators

NAME = "exo_actuator_sizing"
BEHIND = 2.0  # s: a worker this far behind the frames is reported (WARN)


class ActuatorSizingNode(FrameConsumer, ExoNode):
    """Actuator requirements and motor choice from the inverse-dynamics frames."""

    def __init__(self, config: Mapping[str, Any] | None = None, **kwargs: Any) -> None:
        super().__init__(NAME, config, **kwargs)
        path = self.param(
            "actuators",
            Parameter.Type.STRING,
            "actuator catalogue YAML (default: config/actuators.yaml)",
        ) or str(DEFAULT_ACTUATORS)
        history = self.param("history", 120.0, "s of frames the statistics cover (memory bound)")
        self.idle = self.param(
            "idle_publish",
            1.0,
            "s without frames after which the sizing of all frames so far is published (0: never)",
        )
        use_worker = self.param("worker", True, "size in a separate process (the second core)")
        period = self.param("batch_period", 0.05, "s between frame batches sent to the worker")
        nice = self.param(
            "worker_nice",
            10,
            "niceness the worker process adds to its own (0-19): sizing is not latency-bound, "
            "so it yields the cores to the torque path",
        )
        if not 0 <= nice <= 19:
            raise ConfigError(f"worker_nice must be 0-19, got {nice}")
        self.settings = load_actuators(Path(path))
        self.last_result: dict[str, Any] | None = None
        self.published = 0
        self.errors = 0
        self._batch: list[tuple[float, Any, Any, Any, float, float]] = []
        self._last_frame: tuple[float, Any] | None = None  # monotonic time, stamp
        self._idle_done = True
        self.pub = self.create_publisher(ActuatorSizing, topics.ACTUATOR_SIZING, self.output_qos)
        self.step: SizingStep | None = None
        self._conn: Any = None
        self._inbox: Any = None
        self._proc: Any = None
        self.sent = self.acked = 0  # frames handed to the worker, and stepped by it
        self._unacked: deque[tuple[float, int]] = deque()  # (monotonic time, sent) per batch
        if use_worker:
            ctx = multiprocessing.get_context("spawn")  # no fork of the DDS threads
            self._inbox = ctx.Queue()
            self._conn, child = ctx.Pipe(duplex=False)
            self._proc = ctx.Process(
                target=sizing_worker,
                args=(self._inbox, child, self.settings, history, nice),
                daemon=True,
            )
            self._proc.start()
            child.close()
        else:
            self.step = SizingStep(self.settings, history)
        self.create_timer(period, self._tick)
        self.subscribe_frames(accelerations=True)

    def on_frame(self, est: Estimate, out: TorqueResult, stamp: Any) -> None:
        """Queue one frame for the sizing step (inline mode: step it now)."""
        self.stats.received[FRAMES] += 1
        fz = [foot_fz(out.loads, leg) for leg in ge.LEGS]
        self.stats.used[FRAMES] += 1
        self._last_frame, self._idle_done = (time.monotonic(), stamp), False
        if self.step is None:
            self._batch.append((est.t, out.tau, est.qd, est.qdd, fz[0], fz[1]))
            return
        try:
            done = self.step.step(
                est.t, out.tau, est.qd, est.qdd, dict(zip(ge.LEGS, fz, strict=True))
            )
        except Exception as exc:  # bad input is counted, never fatal
            self.errors += 1
            self.stats.notes[f"sizing step failed: {type(exc).__name__}"] += 1
            if not is_input_error(exc):
                self.internal_error(exc, "in the sizing step")
            return
        if done is not None:
            end, res = done
            self._publish(end, sizing_fields(res), None)

    def _tick(self) -> None:
        """Forward the batch, publish finished sizings, detect the end of the frames."""
        idle = (
            self.idle > 0
            and not self._idle_done
            and self._last_frame is not None
            and time.monotonic() - self._last_frame[0] >= self.idle
        )
        if self._inbox is not None:
            if self._batch:
                self._inbox.put(packed_batch(self._batch))
                self.sent += len(self._batch)
                self._unacked.append((time.monotonic(), self.sent))
                self._batch = []
            if idle:
                self._inbox.put("final")
                self._idle_done = True
            while self._conn.poll():
                kind, *rest = self._conn.recv()
                if kind == "ack":
                    self.acked += rest[0]
                    while self._unacked and self._unacked[0][1] <= self.acked:
                        self._unacked.popleft()
                elif kind == "error":
                    self.errors += 1
                    self.stats.notes[f"final sizing skipped: {rest[0]}"] += 1
                else:
                    self._publish(*rest)
        elif idle and self.step is not None:
            self._idle_done = True
            try:
                res = self.step.size()
            except ValueError as exc:
                self.stats.notes[f"final sizing skipped: {exc}"] += 1
                return
            self._publish(None, sizing_fields(res), None)

    def _publish(self, end: float | None, fields: dict[str, Any], summary: Any) -> None:
        msg = ActuatorSizing(**fields)
        assert self._last_frame is not None
        msg.header.stamp = _time(end) if end is not None else self._last_frame[1]
        self.pub.publish(msg)
        self.published += 1
        self.last_result = summary or {
            "cycles": msg.cycles,
            "fits": sum(bool(m) for m in msg.motor),
            "joints": len(msg.joint),
        }

    def worker_lag(self) -> float:
        """Age (s) of the oldest batch the worker has not stepped yet (0: none)."""
        return time.monotonic() - self._unacked[0][0] if self._unacked else 0.0

    def destroy_node(self) -> None:
        """Stop the worker process, then destroy the node."""
        if self._proc is not None:
            with contextlib.suppress(OSError, ValueError):
                self._inbox.put(None)
            self._proc.join(2.0)
            if self._proc.is_alive():
                self._proc.terminate()
                self._proc.join(1.0)
            self._inbox.cancel_join_thread()  # the worker is gone: drop what it did not read
            self._inbox.close()
            self._conn.close()
            self._proc = None
        super().destroy_node()

    def health(self) -> tuple[int, str, list[tuple[str, str]]]:
        s = self.last_result
        worker = [("worker", "process" if self._proc is not None else "inline")]
        if self._proc is not None:
            backlog = self.sent - self.acked
            worker.append(("worker backlog frames", str(backlog)))
            if not self._proc.is_alive():
                return 2, "sizing worker process died", worker
            lag = self.worker_lag()
            if lag > BEHIND:
                return WARN, f"sizing worker {lag:.1f} s behind (frames queued, not lost)", worker
        if s is None:
            return WARN, "no sizing yet (needs a completed stride or idle frames)", worker
        ok = s["fits"] == s["joints"]
        values = [(k, str(v)) for k, v in s.items()]
        values += [*worker, ("sizings published", str(self.published))]
        if self.inputs is not None:
            values.append(("frames incomplete (dropped)", str(self.inputs.join.dropped)))
        return OK if ok else WARN, "ok" if ok else f"a motor fits {s['fits']}/{s['joints']}", values


def main(argv: list[str] | None = None) -> int:
    """``exo-actuator-sizing`` (``exo node actuator_sizing``): this node alone."""
    from exo_ros.commands import node_main

    return node_main("actuator_sizing", argv)
