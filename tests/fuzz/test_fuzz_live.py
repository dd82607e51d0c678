"""Property tests of the live nodes' input callbacks (real rclpy nodes, called with the
bytes a subscription hands them): no exception escapes, every sample is used or counted.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

sys.path.insert(0, str(Path(__file__).parent))
from strategies import FUZZ, WRENCHES, joint_samples, stamp_streams

rclpy = pytest.importorskip("rclpy")
from geometry_msgs.msg import WrenchStamped  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from exo_io.config import load_config  # noqa: E402
from exo_msgs_py import topics  # noqa: E402
from exo_ros.inverse_dynamics_node import InverseDynamicsNode  # noqa: E402
from exo_ros.joint_state_node import JointStateNode  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
RAW = yaml.safe_load((ROOT / "config" / "demo.yaml").read_text())
LIVE = settings(FUZZ, suppress_health_check=[*FUZZ.suppress_health_check,
                                             HealthCheck.function_scoped_fixture])


def _stamp(m: object, t: float) -> None:
    if np.isfinite(t) and 0 <= t < 2**31:
        sec, ns = divmod(round(t * 1e9), 1_000_000_000)
    else:  # stamps a message can carry: the extremes
        sec, ns = (2**31 - 1, 999_999_999) if t > 0 else (0, 0)
    m.header.stamp.sec, m.header.stamp.nanosec = int(sec), int(ns)  # type: ignore[attr-defined]


def _joint_state(t: float, names: list[str], pos: list[float]) -> bytes:
    m = JointState(name=names, position=pos)
    _stamp(m, t)
    return serialize_message(m)


def _accounted(node: object) -> None:
    st_ = node.stats  # type: ignore[attr-defined]
    for topic in st_.topics():
        assert st_.used[topic] + st_.n_rejected(topic) == st_.received[topic], topic


@LIVE
@given(data=st.data(), stamps=stamp_streams(n_max=60))
def test_joint_state_callback(rclpy_context: object, data: st.DataObject,
                              stamps: list[float]) -> None:
    node = JointStateNode(RAW, context=rclpy_context)
    published = []
    node.publish = lambda est, stamp: published.append(est)  # the outputs, no DDS
    try:
        for t in stamps:
            if data.draw(st.integers(0, 9)) == 0:
                raw = data.draw(st.binary(max_size=200))  # not a JointState at all
            else:
                raw = _joint_state(t, *data.draw(joint_samples()))
            node.on_measured(raw)
        _accounted(node)
        assert len(published) == node.stats.used[topics.JOINT_STATES_MEASURED]
        for est in published:  # a used sample gives a finite estimate of what was measured
            assert np.isfinite(est.t)
    finally:
        node.destroy_node()


@LIVE
@given(data=st.data(), stamps=stamp_streams(n_max=200, rate=1000.0))
def test_plate_callbacks(rclpy_context: object, data: st.DataObject,
                         stamps: list[float]) -> None:
    cfg = load_config(ROOT / "config" / "demo.yaml")
    node = InverseDynamicsNode(RAW, context=rclpy_context)
    try:
        for t in stamps:
            name = data.draw(st.sampled_from(sorted(cfg.plates)))
            if data.draw(st.integers(0, 9)) == 0:
                raw = data.draw(st.binary(max_size=120))
            else:
                m = WrenchStamped()
                _stamp(m, t)
                f = data.draw(WRENCHES)
                m.wrench.force.x, m.wrench.force.y, m.wrench.force.z = f[:3]
                m.wrench.torque.x, m.wrench.torque.y, m.wrench.torque.z = f[3:]
                raw = serialize_message(m)
            node.on_wrench_raw(name, raw)
        _accounted(node)
    finally:
        node.destroy_node()
