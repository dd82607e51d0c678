"""The torque path split over two ``exo run`` processes (``--nodes joint_state`` and ``--nodes
inverse_dynamics``, ``--hop dds``), as ``bench/live_bench.py --processes 2`` runs it: the
demo bag's first joint states and plate samples published from this process give the torques
``exo process`` (causal Kalman) gives for the same frames, to 1e-9.
"""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

rclpy = pytest.importorskip("rclpy")
from sensor_msgs.msg import JointState  # noqa: E402

from exo_io.config import parse_config  # noqa: E402
from exo_msgs_py import topics  # noqa: E402
from exo_pipeline.offline import load_trial, process_trial  # noqa: E402
from exo_ros.base import output_qos, stamp_seconds  # noqa: E402
from exo_ros.play import Player, read_raw  # noqa: E402

from .conftest import BAG, by_name, demo_raw, spin_until  # noqa: E402

FRAMES = 150  # 1.5 s of the demo bag (100 Hz joint states, 1 kHz plates)
ROOT = Path(__file__).resolve().parents[2]


def _start(cfg: Path, node: str) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "exo_cli.main", "run", "--config", str(cfg),
           "--nodes", node, "--hop", "dds"]  # fmt: skip
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, text=True)


def test_torques_over_two_processes(rclpy_context, tmp_path):
    from rclpy.executors import SingleThreadedExecutor

    raw = demo_raw()
    cfg_path = tmp_path / "cfg.yaml"
    cfg_path.write_text(yaml.safe_dump(raw))
    cfg = parse_config(raw)
    messages = [m for m in read_raw(BAG) if m.topic in (
        topics.JOINT_STATES_MEASURED, *map(topics.forceplate_wrench, cfg.plates))]  # fmt: skip
    js = [m for m in messages if m.topic == topics.JOINT_STATES_MEASURED]
    end_ns = js[FRAMES - 1].log_ns
    messages = [m for m in messages if m.log_ns <= end_ns + 20_000_000]  # plates past the last
    procs = [_start(cfg_path, n) for n in ("joint_state", "inverse_dynamics")]
    driver = rclpy.create_node("exo_test_driver", context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(driver)
    got: list[JointState] = []
    driver.create_subscription(JointState, topics.JOINT_TORQUES, got.append, output_qos(5000))
    try:
        player = Player(driver)
        pubs = {m.topic: player.publisher(m.topic, m.msgtype) for m in messages}
        est = topics.JOINT_STATE_ESTIMATE

        def up() -> bool:  # both processes discovered, and each other
            return (
                all(p.get_subscription_count() for p in pubs.values())
                and driver.count_publishers(topics.JOINT_TORQUES) > 0
                and driver.count_publishers(est) > 0
                and driver.count_subscribers(est) > 0
            )

        assert spin_until(executor, up, 30.0), "the two exo run processes did not come up"
        spin_until(executor, lambda: False, 1.0)  # their own matching
        for m in messages:  # in bag order, paced at 2 ms (the plates' 1 kHz: no queue fills)
            player.publish(m)
            spin_until(executor, lambda: False, 0.002)
        assert spin_until(executor, lambda: len(got) >= FRAMES, 20.0), len(got)
    finally:
        driver.destroy_node()
        for p in procs:
            p.terminate()
        outs = [p.communicate(timeout=10)[0] for p in procs]
        assert [p.returncode for p in procs] == [0, 0]
    # issue 19: each process prints its input table at shutdown
    assert "/joint_states/measured" in outs[0]
    assert "/forceplate/right/wrench" in outs[1]
    assert "received" in outs[1]
    offline = process_trial(load_trial(BAG, cfg), cfg)
    t_off = np.array([e.t for e in offline.estimates])[:FRAMES]
    assert np.array_equal([stamp_seconds(m.header.stamp) for m in got[:FRAMES]], t_off)
    live = np.array([by_name(m, "effort") for m in got[:FRAMES]])
    # equal to 1e-9, and NaN (no torque while the filter settles) on the same frames
    np.testing.assert_allclose(live, offline.tau[:FRAMES], rtol=0, atol=1e-9)
