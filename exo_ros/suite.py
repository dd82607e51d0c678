"""The live suite: every exo node on one executor in one process (``exo run``).

``NODES`` lists the node factories in start order; a new node (gait phase, sizing) adds a
``(name, factory, enabled)`` entry. ``enabled(cfg_mapping)`` decides from the config whether
the node runs (the joint-state node steps aside when ``kinematics.input`` names an upstream
estimate topic). Every node has its own subscriptions and runs alone too (``exo node NAME``);
composed here on one executor, as ros2/examples' composition does, they talk over their
topics, and two hand-offs may instead be direct calls (:func:`wire`, an explicit option
each): the estimates to inverse dynamics (``direct``) and the inverse-dynamics frames to the
gait-phase and sizing nodes (``frames="in_process"``).
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Callable, Mapping
from types import FrameType
from typing import Any

from exo_core.errors import ConfigError
from exo_ros.actuator_sizing_node import ActuatorSizingNode
from exo_ros.base import ExoNode
from exo_ros.gait_phase_node import GaitPhaseNode
from exo_ros.gc_pauses import freeze_startup
from exo_ros.inverse_dynamics_node import InverseDynamicsNode
from exo_ros.joint_state_node import JointStateNode

NodeFactory = Callable[..., ExoNode]

NODES: list[tuple[str, NodeFactory, Callable[[Mapping[str, Any]], bool]]] = [
    (
        "joint_state",
        JointStateNode,
        lambda cfg: not (cfg.get("kinematics") or {}).get("input"),
    ),
    ("inverse_dynamics", InverseDynamicsNode, lambda _cfg: True),
    ("gait_phase", GaitPhaseNode, lambda _cfg: True),
    ("actuator_sizing", ActuatorSizingNode, lambda _cfg: True),
]

EXECUTORS = ("events", "single")
FRAME_HANDOFFS = ("in_process", "topics")


def make_executor(kind: str, context: Any) -> Any:
    """An EventsExecutor (default, about 2.5x the throughput) or a SingleThreadedExecutor.

    MultiThreadedExecutor is not offered: it delivers a few messages per second with these
    rclpy wheels (see DESIGN.md).
    """
    if kind == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor(context=context)
    if kind == "single":
        from rclpy.executors import SingleThreadedExecutor

        return SingleThreadedExecutor(context=context)
    raise ConfigError(f"unknown executor {kind!r}; choose one of {EXECUTORS}")


def build_nodes(
    config: Mapping[str, Any],
    context: Any = None,
    only: tuple[str, ...] | None = None,
    direct: bool = True,
    frames: str = "in_process",
) -> list[ExoNode]:
    """Create the suite's nodes from a pipeline mapping (``params.read_yaml``); ``direct``
    and ``frames``: the in-process hand-offs (see :func:`wire`).
    """
    if frames not in FRAME_HANDOFFS:
        raise ConfigError(f"unknown frame hand-off {frames!r}; choose one of {FRAME_HANDOFFS}")
    nodes = []
    try:
        for name, factory, enabled in NODES:
            if (only is None or name in only) and enabled(config):
                nodes.append(factory(config, context=context))
    except Exception:
        for n in nodes:
            n.destroy_node()
        raise
    wire(nodes, direct, frames)
    return nodes


def wire(nodes: list[ExoNode], direct: bool = True, frames: str = "in_process") -> None:
    """In-process hand-offs (direct calls, no DDS hop), each replacing a node's
    subscriptions: with ``frames="in_process"``, every inverse-dynamics frame to the nodes
    that consume frames (gait phase, sizing; the held-frame priority of the torque path
    applies); with ``direct``, every joint-state estimate to the inverse-dynamics node. The
    topics are still published either way.
    """
    sources = [n for n in nodes if isinstance(n, InverseDynamicsNode)]
    consumers = [n for n in nodes if hasattr(n, "take_frames")]
    if frames == "in_process" and len(sources) == 1 and consumers:
        sources[0].frame_listeners += [n.take_frames() for n in consumers]
    states = [n for n in nodes if isinstance(n, JointStateNode)]
    if direct and len(sources) == 1 and len(states) == 1:
        states[0].in_process = sources[0].take_direct()


class Suite:
    """Nodes plus executor, spun with ``spin_once`` until :meth:`stop` (or a signal)."""

    def __init__(
        self,
        config: Mapping[str, Any],
        context: Any = None,
        executor: str = "events",
        direct: bool = True,
        only: tuple[str, ...] | None = None,
        frames: str = "in_process",
    ) -> None:
        self.nodes = build_nodes(config, context, only, direct, frames)
        if not self.nodes:
            raise ConfigError(f"no node to run ({only}: disabled by the config)")
        self.executor = make_executor(executor, context)
        for n in self.nodes:
            self.executor.add_node(n)
        self._stop = threading.Event()

    def stop(self, *_args: object) -> None:
        """Ask :meth:`spin` to return (safe from a signal handler)."""
        self._stop.set()

    def spin(self, timeout: float | None = None, period: float = 0.05) -> None:
        """Spin until :meth:`stop` or ``timeout`` seconds (None: forever).

        The executor handles events for ``period`` s per call (``spin_until_future_complete``
        on a future nobody completes, a new one per call so that no done-callbacks pile up):
        about 5 us a message less than one ``spin_once`` per event, measured with the
        EventsExecutor. A stop takes effect within ``period``.
        """
        import time

        from rclpy.task import Future

        deadline = None if timeout is None else time.monotonic() + timeout
        while not self._stop.is_set() and (deadline is None or time.monotonic() < deadline):
            left = period if deadline is None else min(period, deadline - time.monotonic())
            self.executor.spin_until_future_complete(Future(), timeout_sec=max(left, 0.0))

    def close(self) -> None:
        """Remove and destroy every node, then shut the executor down."""
        for n in self.nodes:
            self.executor.remove_node(n)
            n.destroy_node()
        self.nodes = []
        self.executor.shutdown()

    def __enter__(self) -> Suite:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()


def install_signal_handlers(stop: Callable[..., None]) -> dict[int, Any]:
    """Route SIGINT and SIGTERM to ``stop``; returns the previous handlers."""

    def handler(signum: int, _frame: FrameType | None) -> None:
        stop(signum)

    old: dict[int, Any] = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        old[sig] = signal.signal(sig, handler)
    return old


def run(
    config: Mapping[str, Any],
    ros_args: list[str] | None = None,
    executor: str = "events",
    duration: float | None = None,
    on_ready: Callable[[Suite], None] | None = None,
    direct: bool = True,
    only: tuple[str, ...] | None = None,
    frames: str = "in_process",
) -> int:
    """``exo run``: init rclpy on loopback-or-user DDS, spin the suite, shut down cleanly on
    SIGINT/SIGTERM (or after ``duration`` s). Returns the exit code.
    """
    import rclpy
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions

    context = Context()
    rclpy.init(
        args=["exo", *(ros_args or [])],
        context=context,
        signal_handler_options=SignalHandlerOptions.NO,
    )
    suite = None
    try:
        suite = Suite(config, context, executor, direct, only, frames)
        frozen = freeze_startup()
        old = install_signal_handlers(suite.stop)
        try:
            names = ", ".join(n.get_name() for n in suite.nodes)
            suite.nodes[0].get_logger().info(
                f"exo suite running: {names} ({executor} executor; {frozen} start-up objects "
                "frozen out of the garbage collector)"
            )
            if on_ready:
                on_ready(suite)
            suite.spin(duration)
        finally:
            for sig, h in old.items():
                signal.signal(sig, h)
    finally:
        if suite is not None:
            for node in suite.nodes:
                if node.stats.received:
                    print(node.summary(), flush=True)
            suite.close()
        if context.ok():
            rclpy.shutdown(context=context)
    return 0
