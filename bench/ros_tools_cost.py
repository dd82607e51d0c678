"""What the viewer topics (/robot_description, /tf, the feet's wrenches and load arrows:
``exo_pipeline.tf_outputs``) cost ``exo process``: time and output-bag size with and without.

Usage: ``.venv/bin/python bench/ros_tools_cost.py [--bag BAG --config CFG] [--repeat 3]
[--live N]`` (default: the demo bag, ``bags/walk_5kmh`` with ``config/demo.yaml``). Each run
is a whole ``process_bag`` with an output bag; "without" replaces the one hook by a no-op.
Reported: the best wall time of ``--repeat`` runs (with and without alternating) and the
bag size. ``--live N`` also times the live node's per-frame call
(``nodes.ros_tools.RosTools.publish``, every frame, a reader matched on every topic in the
same process, loopback DDS): best of five runs of N frames.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from exo_cli.main import DEMO_BAG, DEMO_CONFIG
from exo_io.bagio import bag_topics
from exo_io.config import load_config
from exo_pipeline import offline
from exo_pipeline.tf_outputs import write_ros_tools


def _size(path: Path) -> int:
    return sum(f.stat().st_size for f in path.rglob("*") if f.is_file())


HOOK: list[float] = []  # seconds spent inside write_ros_tools, one entry per run


def _timed_hook(*args: object, **kwargs: object) -> None:
    start = time.perf_counter()
    write_ros_tools(*args, **kwargs)  # type: ignore[arg-type]
    HOOK.append(time.perf_counter() - start)


def run(bag: Path, config: Path, out: Path, with_tools: bool) -> float:
    """Wall seconds of one process_bag with output bag ``out``."""
    offline.write_ros_tools = _timed_hook if with_tools else (lambda *a, **k: None)
    cfg = load_config(config)
    start = time.perf_counter()
    offline.process_bag(bag, cfg, out, show_progress=False)
    return time.perf_counter() - start


def main() -> None:
    """Time both variants and print a table."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--bag", type=Path, default=DEMO_BAG)
    ap.add_argument("--config", type=Path, default=DEMO_CONFIG)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--live", type=int, default=0, metavar="N", help="also time N live frames")
    args = ap.parse_args()
    if args.live:
        live(args.live)
    with tempfile.TemporaryDirectory() as tmpdir:
        times: dict[bool, list[float]] = {False: [], True: []}
        for i in range(args.repeat):  # alternating, so a change in machine load hits both
            for with_tools in (False, True):
                out = Path(tmpdir) / f"out_{with_tools}_{i}"
                times[with_tools].append(run(args.bag, args.config, out, with_tools))
        rows = {w: (min(times[w]), _size(Path(tmpdir) / f"out_{w}_0"),
                    bag_topics(Path(tmpdir) / f"out_{w}_0")) for w in (False, True)}
        added = sum(n for _, n in rows[True][2].values()) - sum(
            n for _, n in rows[False][2].values())
        print(f"{args.bag.name}: {added} messages added")
        print(f"{'viewer topics':<16}{'best s':>9}{'bag MB':>9}{'topics':>8}")
        for with_tools, (sec, size, tops) in rows.items():
            print(f"{'with' if with_tools else 'without':<16}{sec:>9.2f}{size / 1e6:>9.2f}"
                  f"{len(tops):>8}")
        (s0, b0, _), (s1, b1, _) = rows[False], rows[True]
        print(f"inside write_ros_tools: best {min(HOOK):.2f} s, median "
              f"{sorted(HOOK)[len(HOOK) // 2]:.2f} s")
        print(f"cost: +{s1 - s0:.2f} s ({100 * (s1 / s0 - 1):.0f} %), +{(b1 - b0) / 1e6:.2f} MB "
              f"({100 * (b1 / b0 - 1):.0f} %)")


def live(frames: int) -> None:
    """Microseconds per frame of the live viewer topics with a reader matched."""
    import numpy as np
    import rclpy
    from builtin_interfaces.msg import Time
    from rclpy.context import Context

    from exo_msgs_py.dds import configure_loopback
    from exo_ros.base import output_qos
    from exo_ros.ros_tools import _TYPES, RosTools
    from exo_sensors.joint_filter import Estimate

    configure_loopback()
    ctx = Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("exo_bench_ros_tools", context=ctx)
    biped = load_config(DEMO_CONFIG).biped()
    tools = RosTools(node, biped, output_qos(10), True)
    for topic, msgtype, _ in tools.records.frame(0, biped.to_pin(np.zeros(9)), {}):
        node.create_subscription(_TYPES[msgtype], topic, lambda _m: None, output_qos(10))
    est = Estimate(0.0, *(np.full(9, 0.1),) * 6)
    load = type("Load", (), {"wrench": np.array([10.0, 0.0, 600.0, 0.0, -30.0, 0.0])})()
    best = np.inf
    for _ in range(5):
        start = time.perf_counter()
        for k in range(frames):
            tools.publish(est, {"foot_r": load}, Time(sec=k // 1000, nanosec=k % 1000 * 10**6))
        best = min(best, (time.perf_counter() - start) / frames)
    print(f"live RosTools.publish: {best * 1e6:.0f} us per frame (best of 5 x {frames})")
    node.destroy_node()
    rclpy.shutdown(context=ctx)


if __name__ == "__main__":
    main()
