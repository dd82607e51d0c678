"""A node alone in its own process (``exo node gait_phase``): it takes the frames from the
topics of the inverse-dynamics node in this process and publishes the gait phase the product's
offline causal path (``replay_gait`` over ``exo process``'s frames) gives, exactly.
"""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

rclpy = pytest.importorskip("rclpy")
from exo_msgs.msg import GaitPhase  # noqa: E402

from exo_io.config import parse_config  # noqa: E402
from exo_msgs_py import topics  # noqa: E402
from exo_pipeline.gait_step import replay_gait  # noqa: E402
from exo_pipeline.offline import load_trial, process_trial  # noqa: E402
from exo_ros.base import output_qos, stamp_seconds  # noqa: E402
from exo_ros.play import Player, read_raw  # noqa: E402
from exo_ros.suite import Suite  # noqa: E402

from .conftest import BAG, demo_raw, lockstep, spin_until  # noqa: E402

FRAMES = 300  # 3 s of the demo bag: heel strikes of both legs, phases running
ROOT = Path(__file__).resolve().parents[2]


def test_gait_node_in_its_own_process(rclpy_context, tmp_path):
    raw = demo_raw()
    cfg_path = tmp_path / "cfg.yaml"
    cfg_path.write_text(yaml.safe_dump(raw))
    cfg = parse_config(raw)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(
        [sys.executable, "-m", "exo_cli.main", "node", "gait_phase", "--config", str(cfg_path)],
        cwd=ROOT, env=env, stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    suite = Suite(raw, rclpy_context, "events", only=("joint_state", "inverse_dynamics"))
    joint, dyn = suite.nodes
    driver = rclpy.create_node("exo_test_driver", context=rclpy_context)
    suite.executor.add_node(driver)
    got: list[GaitPhase] = []
    driver.create_subscription(GaitPhase, topics.GAIT_PHASE, got.append, output_qos(5000))
    try:
        consumers = {topics.JOINT_STATES_MEASURED: joint}
        consumers.update({topics.forceplate_wrench(p): dyn for p in cfg.plates})
        messages = [m for m in read_raw(BAG) if m.topic in consumers]
        js = [m for m in messages if m.topic == topics.JOINT_STATES_MEASURED]
        end_ns = js[FRAMES - 1].log_ns
        messages = [m for m in messages if m.log_ns <= end_ns + 20_000_000]
        player = Player(driver)
        pubs = {player.publisher(m.topic, m.msgtype) for m in messages}
        loads = [topics.GROUND_REACTION.format(foot=f) for f in ("foot_r", "foot_l")]

        def up() -> bool:  # the gait node's subscriptions and publisher matched
            return (
                all(p.get_subscription_count() for p in pubs)
                and dyn.pub.get_subscription_count() > 0
                and all(p.get_subscription_count() > 0 for p in dyn.pub_loads.values())
                and driver.count_publishers(topics.GAIT_PHASE) > 0
                and all(driver.count_subscribers(t) > 0 for t in loads)
            )

        assert spin_until(suite.executor, up, 30.0), "exo node gait_phase did not come up"
        spin_until(suite.executor, lambda: False, 1.0)  # its own matching
        lockstep(suite.executor, player, messages, consumers)
        assert spin_until(suite.executor, lambda: len(got) >= FRAMES, 20.0), len(got)
    finally:
        suite.close()
        driver.destroy_node()
        proc.terminate()
        out = proc.communicate(timeout=10)[0]
    assert proc.returncode == 0
    assert topics.JOINT_TORQUES in out  # its input table at shutdown
    offline = process_trial(load_trial(BAG, cfg), cfg)
    frames = replay_gait(offline, cfg.biped(), use_plates=True)[:FRAMES]
    t_off = [e.t for e in offline.estimates][:FRAMES]
    assert [stamp_seconds(m.header.stamp) for m in got[:FRAMES]] == t_off
    worst = 0.0
    for m, f in zip(got[:FRAMES], frames, strict=True):
        assert m.activity == f.activity
        for i, leg in enumerate(m.leg):
            p = f.phases[leg]
            assert (m.phase[i], m.sub_phase[i]) == (p.phase, p.sub_phase)
            a, b = m.cycle_fraction[i], p.cycle_fraction
            assert np.isnan(a) == np.isnan(b)
            if not np.isnan(b):
                worst = max(worst, abs(a - b))
    assert worst <= 1e-9, worst
    assert any(m.sub_phase[0] != "unknown" for m in got)  # the phases did run
