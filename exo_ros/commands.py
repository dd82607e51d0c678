"""The live commands of ``exo``: ``run`` (the node suite), ``node`` (one node alone),
``play`` (bag -> topics) and ``record`` (topics -> bag).

DDS stays on 127.0.0.1 (``config/fastdds_localhost.xml``) unless ``--network system`` asks for
the environment's own DDS settings (a real deployment). rclpy is imported only here, after that
choice, so ``exo process`` and ``exo demo`` never load it.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
import time
from typing import Any

from exo_cli import args as cli_args
from exo_core.errors import ExoError, UsageError


def _network(args: argparse.Namespace) -> None:
    if args.network in ("loopback", "shm"):
        from exo_msgs_py.dds import SHM_PROFILE, configure_loopback

        configure_loopback(profile=SHM_PROFILE if args.network == "shm" else None)


def _init(ros_args: list[str] | None = None) -> Any:
    import rclpy
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions

    context = Context()
    rclpy.init(
        args=["exo", *(ros_args or [])],
        context=context,
        signal_handler_options=SignalHandlerOptions.NO,
    )
    return context


def _stop_event() -> threading.Event:
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_a: stop.set())
    return stop


def _ros_args(rest: list[str] | None) -> list[str]:
    return [] if rest is None else ["--ros-args", *rest]


def cmd_run(args: argparse.Namespace) -> int:
    """``exo run``: the node suite in one process until SIGINT/SIGTERM (or ``--duration``)."""
    from exo_ros import params

    config = params.read_yaml(args.config)
    _network(args)
    from exo_ros.suite import NODES, run

    only = tuple(n for n in (args.nodes or "").split(",") if n) or None
    known = [name for name, _, _ in NODES]
    unknown = sorted(set(only or ()) - set(known))
    if unknown:
        raise UsageError(f"--nodes: unknown {', '.join(unknown)}; choose from {', '.join(known)}")
    return run(
        config,
        _ros_args(args.ros_args),
        args.executor,
        args.duration,
        direct=args.hop == "direct",
        only=only,
        frames=args.frames,
    )


def cmd_node(args: argparse.Namespace) -> int:
    """``exo node NAME``: one node of the suite alone, on its own topics."""
    from exo_ros import params

    config = params.read_yaml(args.config)
    _network(args)
    from exo_ros.suite import run

    return run(config, _ros_args(args.ros_args), args.executor, args.duration,
               direct=False, only=(args.name,), frames="topics")  # fmt: skip


NODE_NAMES = ("joint_state", "inverse_dynamics", "gait_phase", "actuator_sizing")


def _node_parser(p: argparse.ArgumentParser, name: str | None = None) -> None:
    if name is None:
        p.add_argument("name", choices=NODE_NAMES, help="the node to run")
    else:
        p.set_defaults(name=name)
    p.add_argument("--config", required=True, help="pipeline YAML (or ros__parameters file)")
    p.add_argument("--executor", choices=("events", "single"), default="events",
                   help="rclpy executor the node spins on")
    p.add_argument("--duration", type=cli_args.positive, help="stop after this many seconds")
    _common(p)
    p.add_argument(
        "--ros-args", dest="ros_args", nargs=argparse.REMAINDER, default=None,
        help="everything after it goes to rclpy as ROS arguments (last on the line)",
    )  # fmt: skip
    p.set_defaults(func=cmd_node)


def node_main(name: str, argv: list[str] | None = None) -> int:
    """A node's console script (``exo-gait-phase`` ...): ``exo node NAME`` without ``exo``."""
    prog = "exo-" + name.replace("_", "-").replace("joint-state", "joint-states")
    parser = argparse.ArgumentParser(prog=prog, description=f"the exo {name} node alone")
    _node_parser(parser, name)
    args = parser.parse_args(argv)
    args.command = f"node {name}"
    try:
        return int(args.func(args))
    except ExoError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2


def cmd_play(args: argparse.Namespace) -> int:
    """``exo play``: publish a bag's messages with their timing."""
    _network(args)
    import rclpy
    from rclpy.duration import Duration

    from exo_io.bagio import bag_topics
    from exo_ros.play import Player, play, read_raw

    if args.topics:
        have = bag_topics(args.bag)
        missing = sorted(set(args.topics) - set(have))
        if missing:
            raise UsageError(
                f"--topics: {', '.join(missing)} not in {args.bag} "
                f"(it has {', '.join(sorted(have))})"
            )
    messages = list(read_raw(args.bag, args.topics or None))  # fail early on a bad bag
    context = _init()
    stop = _stop_event()
    node = rclpy.create_node("exo_play", context=context)
    try:
        player = Player(node, clock=args.clock)
        for m in {m.topic: m for m in messages}.values():
            player.publisher(m.topic, m.msgtype)
        pubs = list(player.publishers.values())
        deadline = time.monotonic() + args.wait  # until every topic has a subscriber
        while time.monotonic() < deadline and not all(p.get_subscription_count() for p in pubs):
            time.sleep(0.01)
        n = play(player, args.bag, args.rate, args.loop, args.topics or None, stop.is_set)
        for pub in pubs:  # reliable subscribers have the tail before the process exits
            pub.wait_for_all_acked(Duration(seconds=10))
        print(f"exo play: published {n} messages on {len(player.sent)} topics")
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)
    return 0


def cmd_record(args: argparse.Namespace) -> int:
    """``exo record``: live topics to an mcap bag until SIGINT/SIGTERM (or ``--duration``)."""
    _network(args)
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from exo_ros.record import Recorder

    context = _init()
    stop = _stop_event()
    node = rclpy.create_node("exo_record", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    recorder = None
    try:
        recorder = Recorder(node, args.topics, args.out, args.storage)
        deadline = None if args.duration is None else time.monotonic() + args.duration
        while not stop.is_set() and (deadline is None or time.monotonic() < deadline):
            executor.spin_once(timeout_sec=0.05)
    finally:
        if recorder is not None:
            recorder.close()
            counts = ", ".join(f"{t}: {n}" for t, n in recorder.counts.items()) or "nothing"
            print(f"exo record: wrote {args.out} ({counts})")
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=context)
    return 0


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--network",
        choices=("loopback", "shm", "system"),
        default="loopback",
        help="DDS on 127.0.0.1 only (default); shm: the same plus shared memory between "
        "processes of this host (config/fastdds_localhost_shm.xml, for 1 kHz); system: the "
        "environment's own DDS settings",
    )


def add_parsers(sub: Any) -> None:
    """Add ``run``, ``play`` and ``record`` to the ``exo`` sub-command parsers."""
    r = sub.add_parser("run", help="the live node suite in one process")
    r.add_argument("--config", required=True, help="pipeline YAML (or ros__parameters file)")
    r.add_argument("--executor", choices=("events", "single"), default="events",
                   help="rclpy executor the nodes share")
    r.add_argument("--duration", type=cli_args.positive, help="stop after this many seconds")
    r.add_argument(
        "--hop",
        choices=("direct", "dds"),
        default="direct",
        help="estimates to inverse dynamics: in-process call (default; the estimate topics "
        "are still published) or through DDS",
    )
    r.add_argument(
        "--frames",
        choices=("in_process", "topics"),
        default="in_process",
        help="inverse-dynamics frames to the gait and sizing nodes: in-process calls "
        "(default; the torque path goes first when behind) or their topic subscriptions "
        "(/exo/joint_torques, /exo/joint_state_estimate, /exo/ground_reaction/<foot>)",
    )
    r.add_argument(
        "--nodes",
        help="comma-separated subset of the suite (joint_state,inverse_dynamics,gait_phase,"
        "actuator_sizing); default all",
    )
    _common(r)
    r.add_argument(
        "--ros-args",
        dest="ros_args",
        nargs=argparse.REMAINDER,
        default=None,
        help="everything after it goes to rclpy as ROS arguments (last on the line), e.g. "
        "--ros-args -p exo_inverse_dynamics:plate_timeout:=0.1 --params-file p.yaml",
    )
    r.set_defaults(func=cmd_run)
    n = sub.add_parser("node", help="one node of the suite alone, on its topics")
    _node_parser(n)
    p = sub.add_parser("play", help="publish a bag's topics with their timing")
    p.add_argument("bag", help="bag folder to publish (mcap or sqlite3)")
    p.add_argument("--rate", type=cli_args.non_negative, default=1.0,
                   help="speed factor (0: as fast as possible)")
    p.add_argument("--loop", action="store_true", help="repeat, shifting stamps each pass")
    p.add_argument("--clock", action="store_true", help="also publish /clock (bag time)")
    p.add_argument("--topics", nargs="+", help="only these topics")
    p.add_argument("--wait", type=cli_args.non_negative, default=1.0,
                   help="s to wait at most for a subscriber on every topic before publishing")
    _common(p)
    p.set_defaults(func=cmd_play)
    rec = sub.add_parser("record", help="record live topics to an mcap bag")
    rec.add_argument("topics", nargs="+", metavar="TOPIC", help="topics to record")
    rec.add_argument("--out", required=True, help="output bag, must not exist")
    rec.add_argument("--duration", type=cli_args.positive,
                     help="stop after this many seconds")
    rec.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap",
                     help="rosbag2 storage format")
    _common(rec)
    rec.set_defaults(func=cmd_record)


def main(argv: list[str] | None = None) -> int:
    """Run one live command without the rest of ``exo`` (``python -m exo_ros.commands``)."""
    parser = argparse.ArgumentParser(prog="exo")
    add_parsers(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except ExoError as exc:
        print(f"exo {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
