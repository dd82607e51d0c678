"""CPU a suite process spends to receive one sensor sample (a script, not a test).

A child process subscribes four IMU topics the way the joint-state node counts monitored IMUs
(raw bytes, sensor-data QoS, the EventsExecutor spun as ``Suite.spin`` does, a callback that
only counts) while this process publishes the live bench's IMU sample on each of them at
``--rate`` Hz. The child reports its CPU time (all its threads: executor and DDS) from the
first sample to the last, divided by the samples received: the cost of one input message
before any of our code runs.

    .venv/bin/python bench/receive_cost.py            # shared memory (exo run --network shm)
    .venv/bin/python bench/receive_cost.py --udp      # the loopback-only UDP profile
"""

from __future__ import annotations

import argparse
import os
import random
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "bench")]

from exo_msgs_py.dds import SHM_PROFILE, configure_loopback  # noqa: E402

N_TOPICS = 4


def child(seconds: float, shm: bool, poll: float) -> None:
    """Subscribe, count, print ``received cpu_seconds`` between the first and last sample
    (``poll`` > 0: take every waiting sample each ``poll`` s from a timer instead).
    """
    configure_loopback(profile=SHM_PROFILE if shm else None)
    import rclpy
    from rclpy.context import Context
    from rclpy.experimental import EventsExecutor
    from rclpy.task import Future
    from sensor_msgs.msg import Imu

    from exo_ros.base import sensor_qos

    ctx = Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("receive_cost_sub", context=ctx)
    seen = {"n": 0, "cpu0": 0.0, "cpu1": 0.0}

    def count(_raw: bytes) -> None:
        if seen["n"] == 0:
            seen["cpu0"] = time.process_time()
        seen["n"] += 1
        seen["cpu1"] = time.process_time()

    if poll > 0:
        from exo_pipeline.steps import InputStats
        from exo_ros.polled import PolledTopic

        polled = [
            PolledTopic(node, Imu, f"/receive_cost/imu{i}", sensor_qos(1000), InputStats())
            for i in range(N_TOPICS)
        ]

        def drain() -> None:
            n = sum(p.drain() for p in polled)
            if n:
                if seen["n"] == 0:
                    seen["cpu0"] = time.process_time()
                seen["n"] += n
                seen["cpu1"] = time.process_time()

        node.create_timer(poll, drain)
    else:
        for i in range(N_TOPICS):
            node.create_subscription(
                Imu, f"/receive_cost/imu{i}", count, sensor_qos(100), raw=True
            )
    ex = EventsExecutor(context=ctx)
    ex.add_node(node)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        ex.spin_until_future_complete(Future(), timeout_sec=0.05)
    print(seen["n"], seen["cpu1"] - seen["cpu0"], flush=True)
    node.destroy_node()
    rclpy.shutdown(context=ctx)


def main() -> int:
    """Publish to a counting child; print the child's CPU per received sample."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rate", type=float, default=1000.0, help="Hz per topic")
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--udp", action="store_true", help="loopback UDP instead of shared memory")
    ap.add_argument("--poll", type=float, default=0.0, help="s between batch takes (0: events)")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        child(args.seconds, not args.udp, args.poll)
        return 0
    os.environ.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(101, 200)))
    configure_loopback(profile=None if args.udp else SHM_PROFILE)
    import rclpy
    from live_bench import templates
    from rclpy.context import Context
    from sensor_msgs.msg import Imu

    from exo_ros.base import sensor_qos

    raw = templates()["/imu/pelvis"][0]
    cmd = [sys.executable, __file__, "--child", "--seconds", str(args.seconds + 8)]
    cmd += ["--poll", str(args.poll)]
    proc = subprocess.Popen([*cmd, *(["--udp"] if args.udp else [])], stdout=subprocess.PIPE)
    ctx = Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("receive_cost_pub", context=ctx)
    pubs = [
        node.create_publisher(Imu, f"/receive_cost/imu{i}", sensor_qos(100))
        for i in range(N_TOPICS)
    ]
    deadline = time.monotonic() + 30
    while not all(p.get_subscription_count() for p in pubs) and time.monotonic() < deadline:
        time.sleep(0.1)
    time.sleep(1.0)
    start, k = time.monotonic(), 0
    while (now := time.monotonic()) - start < args.seconds:
        target = start + k / args.rate
        if now < target:
            time.sleep(min(target - now, 0.0005))
            continue
        for p in pubs:
            p.publish(raw)
        k += 1
    out, _ = proc.communicate(timeout=60)
    node.destroy_node()
    rclpy.shutdown(context=ctx)
    received, cpu = out.split()
    n = int(received)
    print(
        f"{'UDP loopback' if args.udp else 'shared memory'}: sent {k * N_TOPICS}, received "
        f"{n}, subscriber CPU {float(cpu) / max(n - 1, 1) * 1e6:.1f} us per sample "
        f"({N_TOPICS} topics at {args.rate:.0f} Hz)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
