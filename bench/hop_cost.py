"""Cost of the gait and sizing nodes taking their frames over topics instead of in-process
(``exo run --frames topics`` against ``--frames in_process``), a script, not a test.

Replays ``bags/walk_5kmh`` (joint states and plate wrenches, in bag order, each published
and spun until its node has it, as the offline-equals-live test does) through the whole
suite on one EventsExecutor, once per mode, alternating, ``--runs`` times each. Measured
in this process:

* hop latency per frame: receive time of ``/exo/gait_phase`` minus receive time of
  ``/exo/joint_torques`` for the same stamp, at a subscriber here (in-process: the gait node
  publishes in the callback that publishes the torques; topics: after one more DDS hop of the
  torques, the estimate and the two foot loads);
* CPU per frame: this process's user + system CPU time over the replay divided by the frames
  (the sizing worker process, the same work in both modes, is not counted). It includes the
  replay's own publishing and the executor's waits (each ``spin_once`` costs CPU even idle),
  so the difference of the two modes, not the absolute figure, is the hop's cost; the
  replay's wall time is printed too.

    .venv/bin/python bench/hop_cost.py             # 2 runs of each mode
    .venv/bin/python bench/hop_cost.py --runs 3
"""

from __future__ import annotations

import argparse
import copy
import os
import random
import resource
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT)]

from exo_msgs_py.dds import configure_loopback  # noqa: E402

os.environ.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(101, 200)))
configure_loopback()

import rclpy  # noqa: E402
from exo_msgs.msg import GaitPhase  # noqa: E402
from rclpy.context import Context  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from exo_io.config import parse_config  # noqa: E402
from exo_msgs_py import topics  # noqa: E402
from exo_ros import params  # noqa: E402
from exo_ros.base import output_qos  # noqa: E402
from exo_ros.play import Player, read_raw  # noqa: E402
from exo_ros.suite import Suite  # noqa: E402

BAG = ROOT / "bags" / "walk_5kmh"


def _cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def _spin_until(executor: Any, done: Callable[[], bool], timeout: float) -> bool:
    end = time.monotonic() + timeout
    while not done() and time.monotonic() < end:
        executor.spin_once(timeout_sec=0.005)
    return done()


def run_once(raw: dict, frames: str) -> tuple[np.ndarray, float, int, float]:
    """(hop latencies in s, CPU s per frame, frames, wall s) of one replay."""
    cfg = parse_config(raw)
    ctx = Context()
    rclpy.init(context=ctx)
    suite = Suite(raw, ctx, "events", frames=frames)
    joint, dyn, _gait, sizing = suite.nodes
    driver = rclpy.create_node("exo_hop_bench", context=ctx)
    suite.executor.add_node(driver)
    rx_tau: dict[int, int] = {}
    rx_phase: dict[int, int] = {}

    def on(store: dict[int, int]) -> Callable[[Any], None]:
        def cb(msg: Any) -> None:
            store[msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec] = (
                time.perf_counter_ns()
            )

        return cb

    driver.create_subscription(JointState, topics.JOINT_TORQUES, on(rx_tau), output_qos(5000))
    driver.create_subscription(GaitPhase, topics.GAIT_PHASE, on(rx_phase), output_qos(5000))
    try:
        consumers = {topics.JOINT_STATES_MEASURED: joint}
        consumers.update({topics.forceplate_wrench(p): dyn for p in cfg.plates})
        messages = [m for m in read_raw(BAG) if m.topic in consumers]
        player = Player(driver)
        pubs = {player.publisher(m.topic, m.msgtype) for m in messages[:50]}
        outs = [dyn.pub, _gait.pub_phase]
        assert _spin_until(
            suite.executor, lambda: all(p.get_subscription_count() for p in [*pubs, *outs]), 20
        )
        _spin_until(suite.executor, lambda: False, 1.0)  # the suite's own matching
        n = sum(m.topic == topics.JOINT_STATES_MEASURED for m in messages)
        cpu0, wall0 = _cpu(), time.perf_counter()
        for m in messages:
            node = consumers[m.topic]
            before = node.stats.received[m.topic]
            player.publish(m)
            if not _spin_until(
                suite.executor, lambda n=node, m=m, b=before: n.stats.received[m.topic] > b, 5
            ):
                raise RuntimeError(f"{m.topic} never arrived")
        _spin_until(suite.executor, lambda: len(rx_phase) >= n, 30)
        cpu, wall = _cpu() - cpu0, time.perf_counter() - wall0
        frames_done = len(rx_phase)
        lat = np.array([rx_phase[k] - rx_tau[k] for k in rx_phase if k in rx_tau]) * 1e-9
        del sizing
    finally:
        suite.close()
        driver.destroy_node()
        rclpy.shutdown(context=ctx)
    return lat, cpu / max(frames_done, 1), frames_done, wall


def main() -> int:
    """Alternate the two modes, print each run and a table."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=2, help="replays of each mode (alternating)")
    args = ap.parse_args()
    raw = copy.deepcopy(params.read_yaml(ROOT / "config" / "demo.yaml"))
    raw["kinematics"]["filter"] = "kalman"
    Run = tuple[np.ndarray, float, int, float]
    results: dict[str, list[Run]] = {"in_process": [], "topics": []}
    for _ in range(args.runs):
        for mode, runs in results.items():
            runs.append(run_once(raw, mode))
            lat, cpu, n, wall = runs[-1]
            print(f"{mode:10s}: {n} frames in {wall:.2f} s, hop latency median "
                  f"{np.median(lat) * 1e6:.0f} us, p99 {np.percentile(lat, 99) * 1e6:.0f} us; "
                  f"CPU {cpu * 1e6:.0f} us/frame", flush=True)  # fmt: skip
    print("\nmode        frames  hop median us  hop p99 us  CPU us/frame (runs)  replay s (runs)")
    for mode, rs in results.items():
        lat = np.concatenate([r[0] for r in rs])
        cpus = ", ".join(f"{r[1] * 1e6:.0f}" for r in rs)
        walls = ", ".join(f"{r[3]:.2f}" for r in rs)
        print(f"{mode:10s}  {rs[0][2]:6d}  {np.median(lat) * 1e6:13.0f}  "
              f"{np.percentile(lat, 99) * 1e6:10.0f}  {cpus}  {walls}")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
