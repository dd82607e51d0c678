"""The live suite's viewer topics: /robot_description latched for a late subscriber, /tf and
the feet's wrenches per frame equal to what ``exo process`` writes for the same frames.
"""

import types

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
tf2_msgs = pytest.importorskip("tf2_msgs.msg")
from geometry_msgs.msg import WrenchStamped  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import String  # noqa: E402
from visualization_msgs.msg import MarkerArray  # noqa: E402

from exo_io.config import parse_config  # noqa: E402
from exo_msgs_py import topics  # noqa: E402
from exo_pipeline import tf_outputs as tfo  # noqa: E402
from exo_pipeline.offline import load_trial, process_trial  # noqa: E402
from exo_ros.base import stamp_seconds  # noqa: E402
from exo_ros.ros_tools import LATCHED  # noqa: E402
from exo_sim.walk_bag import SynthSettings, write_synthetic  # noqa: E402

from .conftest import collect, demo_raw  # noqa: E402

TOL = 1e-9  # the same kinematics and code live and offline: round-off only


@pytest.fixture(scope="module")
def replay(tmp_path_factory):

    from .conftest import feed_in_lockstep, spin_until, torque_suite

    bag = tmp_path_factory.mktemp("ros_tools") / "walk"
    write_synthetic(bag, SynthSettings(duration=1.5, seed=11))
    raw = demo_raw()
    cfg = parse_config(raw)
    offline = process_trial(load_trial(bag, cfg), cfg)
    ctx, suite, driver = torque_suite(raw, "exo_test_driver_ros_tools")
    got = collect(driver, {topics.JOINT_TORQUES: JointState, tfo.TF: tf2_msgs.TFMessage,
                           tfo.MARKERS: MarkerArray,
                           **{tfo.COP_TOPIC.format(foot=f): WrenchStamped
                              for f in ("foot_r", "foot_l")}})
    late: list = []  # subscribed after the description went out: latched delivery
    driver.create_subscription(String, tfo.ROBOT_DESCRIPTION, late.append, LATCHED)
    try:
        feed_in_lockstep(suite, driver, bag, cfg)
        n = offline.frames
        assert spin_until(suite.executor, lambda: len(got[tfo.TF]) >= n and late, 60.0)
    finally:
        suite.close()
        driver.destroy_node()
        rclpy.shutdown(context=ctx)
    return types.SimpleNamespace(cfg=cfg, offline=offline, got=got, late=late)


def test_late_subscriber_gets_the_urdf(replay):
    assert len(replay.late) == 1
    assert replay.late[0].data == replay.cfg.biped().urdf


def test_live_tf_and_wrenches_equal_offline(replay):
    off, got = replay.offline, replay.got
    biped = replay.cfg.biped()
    chain = tfo.urdf_chain(biped)
    tf = got[tfo.TF]
    assert len(tf) == off.frames
    for k, msg in enumerate(tf):
        est = off.estimates[k]
        assert stamp_seconds(msg.transforms[0].header.stamp) == est.t
        xyz, quat = tfo.link_transforms(chain, biped.to_pin(est.q))
        n = len(chain.pairs)
        assert [(tr.header.frame_id, tr.child_frame_id) for tr in msg.transforms] == [
            *chain.pairs, ("world", "cop_r"), ("world", "cop_l")]
        live = np.array([[tr.transform.translation.x, tr.transform.translation.y,
                          tr.transform.translation.z] for tr in msg.transforms])
        rot = np.array([[tr.transform.rotation.x, tr.transform.rotation.y,
                         tr.transform.rotation.z, tr.transform.rotation.w]
                        for tr in msg.transforms[:n]])
        np.testing.assert_allclose(live[:n], xyz, atol=TOL)
        np.testing.assert_allclose(rot, quat, atol=TOL)
        for j, foot in enumerate(("foot_r", "foot_l")):
            ld = off.loads[k].get(foot)
            w = got[tfo.COP_TOPIC.format(foot=foot)][k].wrench
            force = np.zeros(3) if ld is None else ld.force
            np.testing.assert_allclose([w.force.x, w.force.y, w.force.z], force, atol=TOL)
            arrow = got[tfo.MARKERS][k].markers[j]
            p0, p1 = (np.array([p.x, p.y, p.z]) for p in arrow.points)
            np.testing.assert_allclose(p1 - p0, force * tfo.ARROW_M_PER_N, atol=TOL)
            if ld is not None:
                np.testing.assert_allclose(live[n + j], ld.cop, atol=TOL)
                np.testing.assert_allclose(p0, ld.cop, atol=TOL)


def test_viewer_rate_throttles_by_stamp(rclpy_context):
    """200 frames 10 ms apart with ``rate`` 25 Hz: every 4th goes out (by stamp, not by the
    wall clock); a stamp going back (a replay restarting) goes out at once.
    """
    from builtin_interfaces.msg import Time

    from exo_ros.base import output_qos
    from exo_ros.ros_tools import RosTools
    from exo_sensors.joint_filter import Estimate

    from .conftest import spin_until

    node = rclpy.create_node("exo_test_viewer_rate", context=rclpy_context)
    executor = rclpy.executors.SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    biped = parse_config(demo_raw()).biped()
    tools = RosTools(node, biped, output_qos(500), True, rate=25.0)
    got = collect(node, {tfo.TF: tf2_msgs.TFMessage})
    zero = np.zeros(len(biped.model.names) - 1)
    est = Estimate(0.0, zero, zero, zero, zero, zero, zero)
    assert spin_until(executor, lambda: tools.pubs[tfo.TF].get_subscription_count() > 0)
    stamps = [*range(200), 0, 1]  # 10 ms apart, then back to the start
    for k in stamps:
        tools.publish(est, {}, Time(sec=k // 100, nanosec=(k % 100) * 10_000_000))
    assert spin_until(executor, lambda: len(got[tfo.TF]) >= 51, 10.0)
    sent = [stamp_seconds(m.transforms[0].header.stamp) for m in got[tfo.TF]]
    np.testing.assert_allclose(sent, [*np.arange(0, 200, 4) / 100, 0.0], atol=1e-9)
    node.destroy_node()
