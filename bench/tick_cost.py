"""CPU cost of one 1 kHz tick of the torque path in the live nodes, without DDS (a script,
not a test).

Builds the suite's joint-state and inverse-dynamics nodes (real rclpy nodes and publishers,
the in-process estimate hop, no executor) and calls their subscription callbacks directly with
the live bench's raw CDR samples, stamped 1 ms apart: two plate wrenches, one joint state and
four counted IMU samples per tick, as ``live_bench.py`` sends them. What it leaves out is the
executor and transport (``receive_cost.py`` measures those) and
the torque publication to a matched reader (none here).

    .venv/bin/python bench/tick_cost.py            # us of CPU per tick, 6 blocks of 2,000
    .venv/bin/python bench/tick_cost.py --profile  # and cProfile's top functions
    .venv/bin/python bench/tick_cost.py --breakdown --nodes \
        joint_state,inverse_dynamics,gait_phase,actuator_sizing  # us a tick per stage
    .venv/bin/python bench/tick_cost.py \
        --nodes joint_state,inverse_dynamics,gait_phase,actuator_sizing  # the whole suite

``--breakdown`` wraps the stages of a tick in wall-clock timers (nested: a callback's time
includes the stages it calls; cProfile cannot see into Pinocchio's and rclpy's C++ calls).
With the sizing node, its timer callback (the batch hand-off to the worker process) is called
every 50 ticks, as its 50-ms timer would at 1 kHz; the worker's own CPU is not counted.
"""

from __future__ import annotations

import argparse
import collections
import cProfile
import gc
import os
import pstats
import random
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "bench")]

from exo_msgs_py.dds import configure_loopback  # noqa: E402

os.environ.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(101, 200)))
configure_loopback()

import rclpy  # noqa: E402
from live_bench import IMUS, stamped, templates  # noqa: E402
from rclpy.context import Context  # noqa: E402

from exo_msgs_py import topics  # noqa: E402
from exo_ros.suite import build_nodes  # noqa: E402

T0_NS = 1_700_000_000_000_000_000


def add_timers(nodes: list[Any]) -> collections.Counter[str]:
    """Wrap the stages of a tick in wall-clock timers; returns the seconds per stage."""
    spent: collections.Counter[str] = collections.Counter()

    def timed(name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        spent[name] = 0.0  # printed in this order

        def wrapper(*args: Any, **kwargs: Any) -> Any:
            start = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                spent[name] += time.perf_counter() - start

        return wrapper

    js, idn = nodes[:2]
    js.on_measured = timed("joint-state callback (all)", js.on_measured)
    js.joint_step.step = timed("  joint-state step (Kalman)", js.joint_step.step)
    idn.on_wrench_raw = timed("plate callbacks (all)", idn.on_wrench_raw)
    idn.step = timed("  inverse-dynamics step", idn.step)
    idn._torques_cdr.encode = timed("  torque serialization", idn._torques_cdr.encode)
    idn.pub.publish = timed("  torque publish (no reader)", idn.pub.publish)
    for n in nodes[2:]:
        if hasattr(n, "on_frame"):
            label = f"  frame hand-off: {n.get_name()}"
            idn.frame_listeners[idn.frame_listeners.index(n.on_frame)] = timed(label, n.on_frame)
        if hasattr(n, "gait"):
            n.gait.step = timed("    gait step", n.gait.step)
    return spent


def main() -> int:
    """Time blocks of direct-driven ticks; print the CPU us per tick."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--blocks", type=int, default=6)
    ap.add_argument("--ticks", type=int, default=2000, help="per block")
    ap.add_argument("--profile", action="store_true")
    ap.add_argument("--breakdown", action="store_true", help="time the stages of a tick")
    ap.add_argument("--nodes", default="joint_state,inverse_dynamics", help="suite subset")
    ap.add_argument(
        "--demo-frames",
        action="store_true",
        help="the demo bag's 100 Hz frames one per tick (the walk 10 times too fast; the "
        "inputs of this script until session 5) instead of the 1 kHz walk",
    )
    args = ap.parse_args()
    cfg = yaml.safe_load((ROOT / "config" / "demo.yaml").read_text())
    cfg["kinematics"]["filter"] = "kalman"
    ctx = Context()
    rclpy.init(context=ctx)
    nodes = build_nodes(cfg, ctx, only=tuple(args.nodes.split(",")))
    js, idn = nodes[:2]
    spent = add_timers(nodes) if args.breakdown else None
    timers = [n._tick for n in nodes if hasattr(n, "_tick")]
    tpl = templates(None if args.demo_frames else 1000.0)  # as live_bench sends at 1 kHz
    plates = [k for k in tpl if "forceplate" in k]
    states = tpl[topics.JOINT_STATES_MEASURED]
    n = (args.blocks + 2) * args.ticks
    ticks = []
    for k in range(n):
        ns = T0_NS + k * 1_000_000
        ticks.append(
            (
                stamped(states[k % len(states)], ns),
                [(p.split("/")[2], stamped(tpl[p][k % len(tpl[p])], ns)) for p in plates],
            )
        )
    imu_topics = [topics.imu(s) for s in IMUS]

    def run(lo: int, hi: int) -> None:
        for k, (raw_js, raw_plates) in enumerate(ticks[lo:hi], lo):
            js.on_measured(raw_js)
            for name, raw in raw_plates:
                idn.on_wrench_raw(name, raw)
            for t in imu_topics:
                js._count(t)
            if k % 50 == 49:
                for tick in timers:
                    tick()

    run(0, args.ticks)  # warm-up (filter start, caches)
    gc.collect()
    gc.freeze()
    per_tick = []
    for b in range(args.blocks):
        lo = (b + 1) * args.ticks
        start = time.process_time()
        run(lo, lo + args.ticks)
        per_tick.append((time.process_time() - start) / args.ticks * 1e6)
    print(
        f"{args.nodes}, CPU per tick (us): min {min(per_tick):.1f}, "
        f"median {sorted(per_tick)[len(per_tick) // 2]:.1f}; blocks "
        + ", ".join(f"{x:.0f}" for x in per_tick)
        + f"; torques published {idn.published}"
    )
    if spent is not None:
        timed_ticks = (args.blocks + 1) * args.ticks  # the warm-up block included
        for name, sec in spent.items():
            print(f"{name:40s} {sec / timed_ticks * 1e6:7.1f} us a tick")
    if args.profile:
        prof = cProfile.Profile()
        lo = (args.blocks + 1) * args.ticks
        prof.runcall(run, lo, lo + args.ticks)
        pstats.Stats(prof).sort_stats("tottime").print_stats(25)
    for node in nodes:
        node.destroy_node()
    rclpy.shutdown(context=ctx)
    return 0


if __name__ == "__main__":
    sys.exit(main())
