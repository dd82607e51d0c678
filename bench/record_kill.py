"""Kill ``exo record`` with SIGKILL mid-recording and count what ``exo bag recover`` gets back
(a script, not a test; ``tests/exo_ros/test_record_kill.py`` runs one trial).

Each trial starts ``exo record /exo_test/seq --out BAG`` in a child process (DDS on loopback,
the ROS domain of this process), publishes from this process a ``sensor_msgs/JointState`` at
``--rate`` Hz (reliable, keep last 1000) whose ``position[0]`` is its sequence number and whose
stamp is its publication time, from the moment the recorder's subscription matched; kills the
recorder at a random time 2-6 s later, runs ``exo bag recover BAG`` and reads the bag back.
A message is lost when it was published but is not in the recovered bag; ``lost_s`` is the
time from the first lost message to the kill (how much of the recording's end is gone).

    .venv/bin/python bench/record_kill.py --kills 20 --rate 500
    .venv/bin/python bench/record_kill.py --kills 5 --storage sqlite3
"""

from __future__ import annotations

import argparse
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

TOPIC = "/exo_test/seq"


@dataclass
class Trial:
    """One kill: what was published, when the recorder died and what came back."""

    published: int
    recorded: int
    ran_s: float
    lost: int  # published, not in the recovered bag
    lost_s: float  # kill time - publication time of the first lost message (0: none lost)
    late_missing: int  # messages published more than 1 s before the kill and not recovered
    in_order: bool
    recover_out: str


def _cmd(*args: str) -> list[str]:
    return [sys.executable, "-m", "exo_cli.main", *args]


def _env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(ROOT)}


def kill_trial(
    context: Any,
    workdir: Path,
    kill_after: float,
    rate: float = 500.0,
    storage: str = "mcap",
    timeout: float = 60.0,
    before_recover: Callable[[Path], None] | None = None,
) -> Trial:
    """One trial in ``workdir`` with an initialised rclpy ``context`` (DDS on loopback);
    ``before_recover`` is called with the killed recorder's bag before ``exo bag recover``.
    """
    import rclpy
    from sensor_msgs.msg import JointState

    from exo_io.bagio import read_bag
    from exo_ros.base import output_qos

    bag = workdir / "rec"
    log = (workdir / "record.log").open("wb")
    proc = subprocess.Popen(
        _cmd("record", TOPIC, "--out", str(bag), "--storage", storage),
        cwd=ROOT,
        env=_env(),
        stdout=log,
        stderr=subprocess.STDOUT,
    )
    node = rclpy.create_node("exo_record_kill", context=context)
    pub = node.create_publisher(JointState, TOPIC, output_qos(1000))
    stamps: list[float] = []
    try:
        deadline = time.monotonic() + timeout
        while pub.get_subscription_count() == 0:  # the recorder discovered us and subscribed
            if proc.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(
                    f"exo record did not subscribe (exit {proc.poll()}): see {log.name}"
                )
            time.sleep(0.01)
        msg = JointState()
        msg.name = ["seq"]
        msg.velocity = [0.0]
        msg.effort = [0.0]
        period = 1.0 / rate
        t0 = time.monotonic()
        kill_at = t0 + kill_after
        i = 0
        while (now := time.monotonic()) < kill_at:
            if now >= t0 + i * period:
                wall = time.time_ns()
                msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(wall, 1_000_000_000)
                msg.position = [float(i)]
                pub.publish(msg)
                stamps.append(wall * 1e-9)
                i += 1
            else:
                time.sleep(min(period, kill_at - now) / 2)  # pacing, not synchronisation
        os.kill(proc.pid, signal.SIGKILL)
        t_kill = time.time()
        proc.wait(timeout)
    finally:
        node.destroy_node()
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout)
        log.close()
    if before_recover is not None:
        before_recover(bag)
    rec = subprocess.run(
        _cmd("bag", "recover", str(bag)),
        cwd=ROOT,
        env=_env(),
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
    )
    if rec.returncode != 0:
        raise RuntimeError(f"exo bag recover failed ({rec.returncode}): {rec.stderr}")
    seqs = [int(m.msg.position[0]) for m in read_bag(bag, [TOPIC])]
    got = set(seqs)
    lost = [k for k in range(len(stamps)) if k not in got]
    late = [k for k in lost if stamps[k] < t_kill - 1.0]
    return Trial(
        published=len(stamps),
        recorded=len(seqs),
        ran_s=kill_after,
        lost=len(lost),
        lost_s=t_kill - stamps[lost[0]] if lost else 0.0,
        late_missing=len(late),
        in_order=seqs == sorted(got),
        recover_out=rec.stdout.strip(),
    )


def main() -> int:
    """Run ``--kills`` trials and print one line each and the worst."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--kills", type=int, default=20)
    p.add_argument("--rate", type=float, default=500.0, help="publication rate, Hz")
    p.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap")
    p.add_argument("--seed", type=int, default=None)
    args = p.parse_args()

    from exo_msgs_py.dds import configure_loopback

    configure_loopback()
    os.environ.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(0, 100)))
    import rclpy
    from rclpy.context import Context

    rng = random.Random(args.seed)
    context = Context()
    rclpy.init(context=context)
    trials = []
    try:
        for k in range(args.kills):
            with tempfile.TemporaryDirectory(prefix="exo_kill_") as tmp:
                t = kill_trial(context, Path(tmp), rng.uniform(2.0, 6.0), args.rate, args.storage)
            trials.append(t)
            print(
                f"kill {k + 1:2d} at {t.ran_s:4.2f} s: published {t.published:5d}, recovered "
                f"{t.recorded:5d}, lost {t.lost:4d} ({t.lost_s:5.3f} s before the kill), "
                f"lost >1 s before the kill: {t.late_missing}, in order: {t.in_order}",
                flush=True,
            )
    finally:
        rclpy.shutdown(context=context)
    worst = max(trials, key=lambda t: t.lost_s)
    print(
        f"{len(trials)} kills at {args.rate:g} Hz ({args.storage}): at most {worst.lost_s:.3f} s "
        f"({max(t.lost for t in trials)} messages) lost; messages published more than 1 s "
        f"before a kill and lost: {sum(t.late_missing for t in trials)}"
    )
    return 0 if all(t.late_missing == 0 and t.in_order for t in trials) else 1


if __name__ == "__main__":
    sys.exit(main())
