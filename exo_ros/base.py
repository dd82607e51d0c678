"""What every exo node shares: config parameters, QoS, stamps, ``/diagnostics``.

A node subclasses :class:`ExoNode`, calls ``super().__init__(name, config, ...)``, declares its
own parameters with :meth:`ExoNode.param`, creates its subscriptions with :attr:`sensor_qos` or
:attr:`output_qos`, hands messages to the step functions of :mod:`exo_pipeline.steps`, and
implements :meth:`ExoNode.health` for the filter-health part of its diagnostics.
"""

from __future__ import annotations

import time
import traceback
from collections import Counter
from collections.abc import Mapping
from typing import Any

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import ParameterDescriptor, ParameterType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
)

from exo_io import config_schema
from exo_io.config import PipelineConfig, parse_config
from exo_msgs_py import topics
from exo_pipeline.steps import InputStats, is_input_error
from exo_ros import gc_pauses, params
from exo_ros.diagnostics import InputMonitor, status
from exo_ros.sequence import SequenceGaps, with_message_info

TRACEBACK_PERIOD = 10.0
"""Seconds between two logged tracebacks of the same exception type in one node."""
LOST = "lost in transport (DDS message_lost)"
LOST_NOTED = "DDS message_lost reports (counted as sequence gaps)"
_TYPES = {
    bool: ParameterType.PARAMETER_BOOL,
    int: ParameterType.PARAMETER_INTEGER,
    float: ParameterType.PARAMETER_DOUBLE,
    str: ParameterType.PARAMETER_STRING,
}


def _keep_last(depth: int, reliability: ReliabilityPolicy) -> QoSProfile:
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=reliability,
                      durability=DurabilityPolicy.VOLATILE)


def sensor_qos(depth: int) -> QoSProfile:
    """Sensor-data QoS (best effort, volatile, keep last ``depth``): a late sample is worth
    less than the next one, and a slow subscriber must never stall the sensor driver.
    """
    return _keep_last(depth, ReliabilityPolicy.BEST_EFFORT)


def output_qos(depth: int) -> QoSProfile:
    """Reliable, volatile, keep last ``depth``: estimates and torques feed controllers and
    recorders that must see every sample; a reliable publisher also serves best-effort
    subscribers.
    """
    return _keep_last(depth, ReliabilityPolicy.RELIABLE)


def stamp_seconds(stamp: Any) -> float:
    """A ``builtin_interfaces/Time`` as float seconds, exactly as the offline reader does
    (integer nanoseconds times 1e-9).
    """
    return (int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)) * 1e-9


def copy_stamp(stamp: Any) -> Time:
    """A copy of an input stamp, for the outputs it produced."""
    return Time(sec=stamp.sec, nanosec=stamp.nanosec)


class ExoNode(Node):
    """An rclpy node with the pipeline config as parameters and a diagnostics publisher.

    ``config`` is the pipeline mapping (``params.read_yaml``); each of its leaves becomes a
    read-only parameter (``subject.mass`` ...) whose default is the YAML value, so a
    ``--ros-args -p`` or ``--params-file`` override wins. Config keys that arrive only
    through a parameter file are declared as well.
    """

    def __init__(
        self,
        name: str,
        config: Mapping[str, Any] | None = None,
        *,
        context: Any = None,
        cli_args: list[str] | None = None,
        expected_inputs: tuple[str, ...] = (),
    ) -> None:
        super().__init__(name, context=context, cli_args=cli_args)
        flat = params.flatten(config or {})
        from_files = {
            n: p.value for n, p in self._parameter_overrides.items() if params.is_config_name(n)
        }
        for n in sorted(set(flat) | set(from_files)):
            default = flat.get(n, from_files.get(n))
            self.declare_parameter(
                n,
                default,
                ParameterDescriptor(
                    description=config_schema.describe(n),
                    read_only=True,
                    dynamic_typing=True,  # YAML may write 65 or 65.0
                ),
            )
        values = {n: self.get_parameter(n).value for n in sorted(set(flat) | set(from_files))}
        self.config_mapping = params.unflatten(values)
        self.cfg: PipelineConfig = parse_config(self.config_mapping, f"node {name} parameters")
        depth = self.param("sensor_qos_depth", 100, "keep-last depth of sensor subscriptions")
        self.sensor_qos = sensor_qos(depth)
        self.output_qos = output_qos(
            self.param("output_qos_depth", 100, "keep-last depth of reliable outputs")
        )
        self.stats = InputStats()
        self._traceback_at: dict[str, float] = {}
        self._traceback_hidden: Counter[str] = Counter()
        self._warned = self.stats.snapshot()
        self.monitor = InputMonitor(self.stats, expected_inputs)
        period = self.param("diagnostics_period", 1.0, "seconds between /diagnostics reports")
        self._diag_pub = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, 10)
        self._diag_timer = self.create_timer(period, self.publish_diagnostics)
        self.monitor.report(time.monotonic())

    def param(self, name: str, default: Any, description: str, read_only: bool = True) -> Any:
        """Declare a typed parameter with a descriptor and return its value (``default`` may
        be a ``Parameter.Type`` for a typed parameter without a value; it then reads None).
        """
        if isinstance(default, Parameter.Type):
            ptype = default.value
        else:
            ptype = _TYPES.get(type(default), ParameterType.PARAMETER_NOT_SET)
        self.declare_parameter(
            name,
            default,
            ParameterDescriptor(
                type=ptype,
                description=description,
                read_only=read_only,
            ),
        )
        value = self.get_parameter_or(name, None).value
        return value

    def sensor_subscription(
        self, msg_type: Any, topic: str, callback: Any, raw: bool = False
    ) -> Any:
        """A best-effort sensor subscription that counts every sample lost on the way.

        Each sample's publication sequence number goes to a :class:`SequenceGaps`: a gap
        (lost in transport, or overwritten in the keep-last queue while the executor was
        behind, which Fast DDS reports nowhere) is counted as rejected samples of ``topic``.
        DDS ``message_lost`` events count as rejected (``lost in transport``) only while
        several writers are matched (their numbers interleave and gaps are not counted);
        with one writer the gaps already hold them, and the event is noted.
        """
        sub: Any = None

        def writers() -> int:
            return sub.get_publisher_count() if sub is not None else 1

        gaps = SequenceGaps(self.stats, topic, writers)
        events = SubscriptionEventCallbacks(
            message_lost=lambda st: self._lost(
                topic, int(st.total_count_change), writers()  # type: ignore[attr-defined]
            )
        )
        sub = self.create_subscription(
            msg_type,
            topic,
            with_message_info(callback, gaps),
            self.sensor_qos,
            event_callbacks=events,
            raw=raw,
        )
        return sub

    def failed(self, topic: str, exc: BaseException, before: tuple[int, int, int]) -> None:
        """A callback's handling of one ``topic`` sample raised ``exc``: the sample is counted
        rejected (bad input, or an internal error: :meth:`InputStats.error`), and a bug is
        logged with its traceback (see :meth:`internal_error`). The node keeps running.
        """
        self.stats.error(topic, exc, before)
        if not is_input_error(exc):
            self.internal_error(exc, f"handling a {topic} sample")

    def internal_error(self, exc: BaseException, where: str) -> bool:
        """Log a bug's traceback, at most once per ``TRACEBACK_PERIOD`` per exception type
        (counting the ones not shown); the node keeps running. Returns whether it logged.
        """
        kind = type(exc).__name__
        now = time.monotonic()
        last = self._traceback_at.get(kind)
        self._traceback_hidden[kind] += 1
        if last is not None and now - last < TRACEBACK_PERIOD:
            return False
        self._traceback_at[kind] = now
        hidden = self._traceback_hidden.pop(kind) - 1
        more = f" ({hidden} more since the last one)" if hidden else ""
        tb = "".join(traceback.format_exception(exc)).rstrip()
        self.get_logger().error(f"internal error {where}{more}:\n{tb}")
        return True

    def _lost(self, topic: str, n: int, writers: int) -> None:
        if n <= 0:
            return
        if writers > 1:
            self.stats.reject(topic, LOST, n)
        else:
            self.stats.notes[f"{topic}: {LOST_NOTED}"] += n

    def health(self) -> tuple[int, str, list[tuple[str, str]]]:
        """(level, message, key/values) about the node's own state (filter health ...)."""
        return 0, "ok", []

    def warn_rejections(self) -> list[str]:
        """Log (and return) one warning line per topic with samples rejected or lost since
        the last call, so a stall or bad input shows on the console, not only in
        ``/diagnostics``.
        """
        new = self.stats.rejected_since(self._warned)
        self._warned = self.stats.snapshot()
        lines = [
            f"{topic}: {sum(r.values())} samples rejected ("
            + ", ".join(f"{k}: {n}" for k, n in r.items()) + ")"
            for topic, r in sorted(new.items())
        ]
        for line in lines:
            self.get_logger().warning(line)
        return lines

    def summary(self) -> str:
        """The node's input table (received, used, rejected by reason) and its notes
        (segment restarts, values dropped, plausibility counts), for shutdown.
        """
        notes = [f"  note: {k} ({n}x)" for k, n in self.stats.notes.items()]
        bugs = [f"  internal error: {k} ({n}x)" for k, n in self.stats.internal.items()]
        return "\n".join([f"{self.get_name()}:", *self.stats.table(), *notes, *bugs])

    def publish_diagnostics(self) -> DiagnosticArray:
        """Publish (and return) this node's inputs and health statuses; warn on the console
        about new rejections.
        """
        self.warn_rejections()
        level, message, values = self.monitor.report(time.monotonic())
        h_level, h_message, h_values = self.health()
        if gc_pauses.PROCESS.installed:
            h_values = [*h_values, *gc_pauses.PROCESS.values()]
        if self.stats.internal:
            bugs = ", ".join(f"{k}: {n}" for k, n in self.stats.internal.items())
            h_level, h_message = 2, f"internal errors ({bugs}); see the log's tracebacks"
            h_values = [*h_values, ("internal errors", bugs)]
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        name = self.get_name()
        arr.status = [
            status(f"{name}: inputs", name, level, message, values),
            status(f"{name}: health", name, h_level, h_message, h_values),
        ]
        self._diag_pub.publish(arr)
        return arr
