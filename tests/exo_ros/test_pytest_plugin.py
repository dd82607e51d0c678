"""exo's pytest plugin (``exo_ros.pytest_plugin``): its session set-up, the bag replay through
the composed suite, and the assertion helpers (which must fail when they should).
"""

import os
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy")
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

from exo_core.names import COORDINATES, JOINTS
from exo_io.bagio import read_raw
from exo_io.config import parse_config
from exo_msgs_py import dds, topics
from exo_pipeline.offline import load_trial, process_trial
from exo_ros import pytest_plugin as pp


def test_session_is_on_loopback_and_a_domain_of_its_own():
    assert Path(os.environ[dds.PROFILE_ENV]) == dds.loopback_profile_path()
    assert os.environ[dds.RANGE_ENV] == "LOCALHOST"
    assert 0 <= int(os.environ["ROS_DOMAIN_ID"]) <= 100


def test_replay_feeds_every_input_and_collects_every_frame(exo_suite, exo_replay, exo_config,
                                                           exo_bag):
    cfg = parse_config(exo_config)
    offline = process_trial(load_trial(exo_bag, cfg), cfg)
    n = offline.frames
    suite = exo_suite(exo_config)
    run = exo_replay(suite, until=lambda got: len(got[topics.GAIT_PHASE]) >= n)
    inputs = [topics.JOINT_STATES_MEASURED, *(topics.forceplate_wrench(p) for p in cfg.plates)]
    in_bag = {t: sum(1 for _ in read_raw(exo_bag, [t])) for t in inputs}
    assert run.published == in_bag  # every input message sent; /truth/... not
    for topic in (topics.JOINT_STATES, topics.JOINT_STATE_ESTIMATE, topics.JOINT_TORQUES):
        assert len(run.got[topic]) == n, topic
    # live torques are the offline causal ones to 1e-9 (as tests/exo_ros/test_offline_equals_live)
    t_off = np.array([e.t for e in offline.estimates])
    tau_off = offline.tau[:, [COORDINATES.index(j) for j in JOINTS]]
    pp.assert_torques_close(run.got[topics.JOINT_TORQUES], t_off, tau_off, atol=1e-9)
    t, tau = run.torques()
    assert t.shape == (n,)
    assert tau.shape == (n, len(JOINTS))
    # ... and the helper does fail on a difference above its tolerance
    worse = tau_off.copy()
    worse[n // 2, 0] += 1e-6
    with pytest.raises(AssertionError, match="hip_r"):
        pp.assert_torques_close(run.got[topics.JOINT_TORQUES], t_off, worse, atol=1e-9)
    assert run.got[topics.DIAGNOSTICS]
    pp.assert_diagnostics_ok(run.got[topics.DIAGNOSTICS], max_level=pp.WARN)


def _array(*levels_by_name):
    arr = DiagnosticArray()
    arr.status = [DiagnosticStatus(name=name, level=bytes([lv]), message=f"level {lv}")
                  for name, lv in levels_by_name]
    return arr


def test_diagnostic_helpers():
    msgs = [_array(("a", 0), ("b", 1)), _array(("a", 2), ("b", 0))]
    assert pp.diagnostic_levels(msgs) == {"a": 2, "b": 1}
    pp.assert_diagnostics_ok(msgs, max_level=pp.WARN, names=["b"])
    with pytest.raises(AssertionError, match="'a': 2"):
        pp.assert_diagnostics_ok(msgs, max_level=pp.WARN)
    with pytest.raises(AssertionError, match="no status"):
        pp.assert_diagnostics_ok(msgs, names=["c"])
    with pytest.raises(AssertionError, match="no /diagnostics"):
        pp.assert_diagnostics_ok([])
