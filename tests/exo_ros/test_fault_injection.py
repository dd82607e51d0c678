"""Fault injection on the live suite (``exo run``, its own process): the suite stopped with
SIGSTOP while its inputs keep coming, a joint-state publisher destroyed and created again
after a stall, 10 % random loss on one plate. Every sample sent is accounted for in the
suite's input table, the stall is named (console and ``/diagnostics``), nothing escapes,
and once the faults are over the torques are the offline causal pipeline's.
"""

import os
import random
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

rclpy = pytest.importorskip("rclpy")
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from exo_io.config import parse_config  # noqa: E402
from exo_msgs_py import topics  # noqa: E402
from exo_pipeline.offline import load_trial, process_trial  # noqa: E402
from exo_ros.base import output_qos, stamp_seconds  # noqa: E402
from exo_ros.play import Player, read_raw  # noqa: E402

from .conftest import BAG, by_name, demo_raw, spin_until  # noqa: E402

pytestmark = pytest.mark.slow
ROOT = Path(__file__).resolve().parents[2]
END = 6.5  # s of the demo bag played
STOP_AT, STOP_FOR = 2.0, 0.6  # SIGSTOP of the suite: at this bag time, for this wall time
GAP = (3.0, 3.4)  # joint-state publisher gone (a stall longer than kinematics.max_gap)
LOSS = (4.0, 5.0)  # 10 % of the right plate's samples dropped
SETTLED = 5.5  # from here the torques must equal offline's (see below)


def test_faults_are_diagnosed_and_the_suite_recovers(rclpy_context, tmp_path):
    from rclpy.executors import SingleThreadedExecutor

    raw = demo_raw()
    cfg_path = tmp_path / "cfg.yaml"
    cfg_path.write_text(yaml.safe_dump(raw))
    cfg = parse_config(raw)
    right = topics.forceplate_wrench("right")
    inputs = (topics.JOINT_STATES_MEASURED, *map(topics.forceplate_wrench, cfg.plates))
    messages = [m for m in read_raw(BAG) if m.topic in inputs and m.log_ns * 1e-9 <= END]
    rng = random.Random(7)
    cmd = [sys.executable, "-m", "exo_cli.main", "run", "--config", str(cfg_path)]
    suite = subprocess.Popen(cmd, cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)},
                             stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    driver = rclpy.create_node("exo_fault_driver", context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(driver)
    got: list[JointState] = []
    diags: list[DiagnosticArray] = []
    driver.create_subscription(JointState, topics.JOINT_TORQUES, got.append, output_qos(5000))
    driver.create_subscription(DiagnosticArray, "/diagnostics", diags.append, output_qos(500))
    stopped = restarted = False
    dropped = 0
    try:
        player = Player(driver)
        for m in messages:
            player.publisher(m.topic, m.msgtype)
        assert spin_until(executor, lambda: all(
            p.get_subscription_count() for p in player.publishers.values()
        ) and driver.count_publishers(topics.JOINT_TORQUES) > 0, 30.0), "suite not up"
        spin_until(executor, lambda: False, 1.0)
        for m in messages:
            t = m.log_ns * 1e-9
            if not stopped and t >= STOP_AT:  # the suite frozen; inputs keep coming
                suite.send_signal(signal.SIGSTOP)
                spin_until(executor, lambda: False, STOP_FOR)
                suite.send_signal(signal.SIGCONT)
                stopped = True
            if m.topic == topics.JOINT_STATES_MEASURED and GAP[0] <= t < GAP[1]:
                if not restarted:  # the publisher goes away, and comes back after the gap
                    driver.destroy_publisher(player.publishers.pop(m.topic))
                    restarted = True
                continue
            if m.topic == right and LOSS[0] <= t < LOSS[1] and rng.random() < 0.1:
                dropped += 1
                continue
            player.publish(m)
            spin_until(executor, lambda: False, 0.002)  # paced as test_two_processes
        n_frames = sum(1 for m in messages if m.topic == topics.JOINT_STATES_MEASURED
                       and not GAP[0] <= m.log_ns * 1e-9 < GAP[1])
        spin_until(executor, lambda: len(got) >= n_frames, 20.0)
        spin_until(executor, lambda: False, 2.5)  # a diagnostics period after the last frame
    finally:
        driver.destroy_node()
        if suite.poll() is None:
            suite.send_signal(signal.SIGCONT)
            suite.terminate()
        out = suite.communicate(timeout=30)[0]
    assert suite.returncode == 0, out
    assert "Traceback" not in out
    assert dropped > 0
    # every sample sent is in the suite's table: used, or rejected with a reason (a sample
    # lost in transport counts as received and rejected, from its publisher's sequence gap)
    table = {}
    for line in out.splitlines():
        parts = line.split()
        if parts and parts[0] in inputs and len(parts) >= 4:
            table[parts[0]] = tuple(int(x) for x in parts[1:4])  # received, used, rejected
    for topic in inputs:
        received, used, rejected = table[topic]
        assert used + rejected == received, topic
        assert received == player.sent[topic], (topic, table, player.sent)
    # the stall restarted the joint-state filter, and the console and diagnostics say so
    assert "new joint-state filter segment" in out
    notes = {kv.key: kv.value for a in diags for s in a.status for kv in s.values}
    assert notes.get("note: filter segments restarted: stamp gap") == "1", sorted(notes)
    # every torque published is a number or NaN (no torque: the filter settling)
    live = np.array([by_name(m, "effort") for m in got])
    assert np.all(np.isnan(live) | (np.abs(live) < 1e4))
    # The faults are over by 5.0 s. The causal filter forgets its restart at 3.4 s within
    # about 0.1 s (its settling: 7 frames), and from 5.05 s every frame's plate samples are
    # all there, so from 5.5 s the torques are the offline causal pipeline's to round-off.
    offline = process_trial(load_trial(BAG, cfg), cfg)
    t_off = np.array([e.t for e in offline.estimates])
    t_live = np.array([stamp_seconds(m.header.stamp) for m in got])
    late = t_live >= SETTLED
    assert late.sum() >= 90  # about 1 s of frames
    idx = np.searchsorted(t_off, t_live[late])
    np.testing.assert_allclose(t_off[idx], t_live[late], atol=1e-9)
    np.testing.assert_allclose(live[late], offline.tau[idx], rtol=0, atol=1e-6)
