"""In-process tests of every node: parameters, QoS, bad input, diagnostics, shutdown."""

import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from exo_msgs.msg import JointStateEstimate  # noqa: E402
from geometry_msgs.msg import WrenchStamped  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from exo_core.names import COORDINATES  # noqa: E402
from exo_msgs_py import topics  # noqa: E402
from exo_msgs_py.convert import ESTIMATE_FIELDS  # noqa: E402
from exo_ros import params  # noqa: E402
from exo_ros.base import output_qos  # noqa: E402
from exo_ros.inverse_dynamics_node import InverseDynamicsNode  # noqa: E402
from exo_ros.joint_state_node import JointStateNode  # noqa: E402

BEST_EFFORT = ReliabilityPolicy.BEST_EFFORT
RELIABLE = ReliabilityPolicy.RELIABLE


@pytest.fixture
def rig(rclpy_context):
    """An executor plus a driver node; nodes added with ``rig.add`` are destroyed after."""
    import types

    executor = SingleThreadedExecutor(context=rclpy_context)
    driver = rclpy.create_node("exo_test_driver", context=rclpy_context)
    executor.add_node(driver)
    nodes = [driver]

    def add(node):
        executor.add_node(node)
        nodes.append(node)
        return node

    yield types.SimpleNamespace(executor=executor, driver=driver, add=add, ctx=rclpy_context)
    for n in nodes:
        executor.remove_node(n)
        n.destroy_node()
    executor.shutdown()


def _qos_of(node, topic):
    subs = {s.topic_name: s.qos_profile.reliability for s in node.subscriptions}
    pubs = {p.topic_name: p.qos_profile.reliability for p in node.publishers}
    return subs.get(topic), pubs.get(topic)


def test_parameters_from_config(rig, demo_config):
    node = rig.add(JointStateNode(demo_config, context=rig.ctx))
    assert node.get_parameter("subject.mass").value == 65.0
    assert list(node.get_parameter("forceplates.right.position").value) == [0.0, -0.1, 0.0]
    desc = node.describe_parameter("subject.mass")
    assert desc.read_only
    assert "kg" in desc.description
    assert node.describe_parameter("diagnostics_period").description
    assert node.cfg.subject.mass == 65.0
    assert set(node.cfg.plates) == {"right", "left"}
    assert node.cfg.filter.method == "kalman"


def test_ros_parameters_file_and_cli_override(rig, demo_config, tmp_path):
    path = tmp_path / "p.yaml"
    path.write_text(
        __import__("yaml").safe_dump({"exo_inverse_dynamics": {"ros__parameters": demo_config}})
    )
    # The same file read as a --config (ros__parameters unwrapped) ...
    assert params.read_yaml(path) == demo_config
    # ... or handed to rclpy as a parameter file, with a -p override winning.
    args = [
        "--ros-args",
        "--params-file",
        str(path),
        "-p",
        "subject.mass:=70.0",
        "-p",
        "plate_timeout:=0.2",
    ]
    node = rig.add(InverseDynamicsNode(None, context=rig.ctx, cli_args=args))
    assert node.cfg.subject.mass == 70.0
    assert set(node.cfg.plates) == {"right", "left"}
    assert node.plate_timeout == 0.2


def test_bad_config_is_a_clear_error(rig, demo_config):
    demo_config["subject"]["mass"] = -3.0
    with pytest.raises(ValueError, match="mass"):
        JointStateNode(demo_config, context=rig.ctx)


def test_qos(rig, demo_config):
    js = rig.add(JointStateNode(demo_config, context=rig.ctx))
    idn = rig.add(InverseDynamicsNode(demo_config, context=rig.ctx))
    assert _qos_of(js, topics.JOINT_STATES_MEASURED)[0] == BEST_EFFORT
    assert _qos_of(idn, topics.forceplate_wrench("left"))[0] == BEST_EFFORT
    assert _qos_of(js, topics.JOINT_STATES)[1] == RELIABLE
    assert _qos_of(js, topics.JOINT_STATE_ESTIMATE)[1] == RELIABLE
    assert _qos_of(idn, topics.JOINT_STATE_ESTIMATE)[0] == RELIABLE
    assert _qos_of(idn, topics.JOINT_TORQUES)[1] == RELIABLE


def _js(t, names, pos):
    m = JointState(name=list(names), position=[float(p) for p in pos])
    m.velocity = [0.0] * len(pos)
    m.effort = [0.0] * len(pos)
    m.header.stamp.sec, ns = divmod(round(t * 1e9), 1_000_000_000)
    m.header.stamp.nanosec = ns
    return m


def test_joint_state_bad_input_counted_never_fatal(rig, demo_config, live):
    node = rig.add(JointStateNode(demo_config, context=rig.ctx))
    out = []
    rig.driver.create_subscription(JointState, topics.JOINT_STATES, out.append, output_qos(50))
    pub = rig.driver.create_publisher(JointState, topics.JOINT_STATES_MEASURED, output_qos(50))
    assert live.wait_matched(rig.executor, [pub, node.pub_states])
    names = list(COORDINATES)
    good = [0.0, 0.9, 0.0, 0.1, 0.2, 0.0, -0.1, 0.1, 0.0]
    msgs = [
        _js(1.00, names, good),
        _js(1.01, names, good[:-1]),  # length mismatch
        _js(1.02, ["nope"], [1.0]),  # nothing known
        _js(1.01, names, good),  # used (after 1.00)
        _js(1.01, names, good),  # duplicate
        _js(1.00, names, good),  # out of order
        _js(1.03, names, [math.nan] * 9),  # nothing finite
        _js(1.04, [*names[:-1], "extra"], good),  # unknown name noted, rest used
        _js(1.05, names, good),
    ]
    for m in msgs:
        pub.publish(m)
    st = node.stats
    topic = topics.JOINT_STATES_MEASURED
    assert live.spin_until(rig.executor, lambda: st.received[topic] == len(msgs))
    assert live.spin_until(rig.executor, lambda: len(out) == 4)
    assert st.used[topic] == 4
    assert st.rejected[topic] == {
        "name/position length mismatch": 1,
        "no finite known coordinate": 2,
        "out-of-order stamp": 1,
        "duplicate stamp": 1,
    }
    assert [m.header.stamp.nanosec for m in out] == [0, 10_000_000, 40_000_000, 50_000_000]
    assert all(len(m.position) == len(m.velocity) == len(m.effort) == 9 for m in out)
    diag = node.publish_diagnostics()
    inputs = {kv.key: kv.value for kv in diag.status[0].values}
    assert diag.status[0].level == bytes([1])  # WARN: samples rejected since last report
    assert inputs[f"{topic} rejected"] == "5"
    assert any("unknown joint name" in k for k in inputs)
    health = {kv.key: kv.value for kv in diag.status[1].values}
    assert health["coordinates tracked"] == "9/9"


def _wrench(t, fz):
    m = WrenchStamped()
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(round(t * 1e9), 1_000_000_000)
    m.wrench.force.z = fz
    return m


def _estimate(t, names=COORDINATES):
    m = JointStateEstimate(name=list(names))
    n = len(names)
    for f in ESTIMATE_FIELDS:
        setattr(m, f, [0.0] * n)
    m.position[list(names).index("pelvis_z")] = 0.93 if "pelvis_z" in names else 0.0
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(round(t * 1e9), 1_000_000_000)
    return m


def test_inverse_dynamics_waits_for_plates_and_counts_bad_input(
    rig, demo_config, live, tmp_path
):
    started_ns = time.time_ns()
    log = tmp_path / "latency.bin"
    # plate_timeout 0.5 s: the waiting checks below do not depend on the machine keeping up
    # within the default 50 ms; the release by silence at the end takes that long
    args = ["--ros-args", "-p", f"latency_log:={log}", "-p", "plate_timeout:=0.5"]
    node = rig.add(InverseDynamicsNode(demo_config, context=rig.ctx, cli_args=args))
    out = []
    rig.driver.create_subscription(JointState, topics.JOINT_TORQUES, out.append, output_qos(50))
    est_pub = rig.driver.create_publisher(
        JointStateEstimate, topics.JOINT_STATE_ESTIMATE, output_qos(50)
    )
    plates = {
        p: rig.driver.create_publisher(WrenchStamped, topics.forceplate_wrench(p), output_qos(50))
        for p in ("right", "left")
    }
    assert live.wait_matched(rig.executor, [est_pub, *plates.values(), node.pub])
    for p in plates.values():
        p.publish(_wrench(0.99, 0.0))
    est_pub.publish(_estimate(1.0))
    assert live.spin_until(rig.executor, lambda: len(node.pending) == 1)
    node.drain()  # the node's own decision, no wall-clock wait: no sample at or after 1.0 yet
    assert node.published == 0
    assert len(node.pending) == 1
    plates["right"].publish(_wrench(1.001, 300.0))
    plates["right"].publish(_wrench(1.001, 300.0))  # duplicate
    plates["left"].publish(_wrench(1.001, math.nan))  # non-finite
    plates["left"].publish(_wrench(1.002, 0.0))
    assert live.spin_until(rig.executor, lambda: len(out) == 1)
    assert list(out[0].name[:6]) == ["hip_r", "knee_r", "ankle_r", "hip_l", "knee_l", "ankle_l"]
    assert (out[0].header.stamp.sec, out[0].header.stamp.nanosec) == (1, 0)
    assert all(math.isfinite(v) for v in out[0].effort)
    # A bad estimate is rejected; plate silence releases a waiting estimate after the timeout.
    est_pub.publish(_estimate(1.1, COORDINATES[:-1]))
    est_pub.publish(_estimate(1.2))
    assert live.spin_until(rig.executor, lambda: len(out) == 2, timeout=20.0)
    st = node.stats
    assert st.rejected[topics.JOINT_STATE_ESTIMATE] == {"estimate lacks a coordinate": 1}
    assert st.rejected[topics.forceplate_wrench("right")] == {"duplicate stamp": 1}
    assert st.rejected[topics.forceplate_wrench("left")] == {"non-finite wrench": 1}
    assert node.step.missing_plate == {"right": 1, "left": 1}  # t = 1.2: beyond the samples
    health = {kv.key: kv.value for kv in node.publish_diagnostics().status[1].values}
    assert health["torques published"] == "2"
    # issue 19: the console says so too (the warnings the diagnostics call just logged are
    # the ones since the last call: none new now), and the shutdown summary lists them.
    assert node.warn_rejections() == []
    node.stats.reject(topics.forceplate_wrench("right"), "duplicate stamp")
    assert node.warn_rejections() == [
        f"{topics.forceplate_wrench('right')}: 1 samples rejected (duplicate stamp: 1)"
    ]
    assert "non-finite wrench: 1" in node.summary()
    node._latency_log.flush()  # one (publish time, input stamp) pair per torque, ns
    rec = np.fromfile(log, dtype="<i8").reshape(-1, 2)
    assert rec[:, 1].tolist() == [1_000_000_000, 1_200_000_000]
    # publish times are host wall-clock ns taken during this test, in order (no threshold)
    assert started_ns <= rec[0, 0] <= rec[1, 0] <= time.time_ns()


def test_diagnostics_published(rig, demo_config, live):
    demo_config = {**demo_config}
    node = rig.add(
        JointStateNode(
            demo_config,
            context=rig.ctx,
            cli_args=[
                "--ros-args",
                "-p",
                "diagnostics_period:=0.1",
                "-p",
                "monitored_imus:=[pelvis]",
            ],
        )
    )
    got = []
    rig.driver.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, got.append, 10)
    assert live.spin_until(rig.executor, lambda: len(got) >= 2)
    names = [s.name for s in got[-1].status]
    assert names == ["exo_joint_state: inputs", "exo_joint_state: health"]
    keys = [kv.key for kv in got[-1].status[0].values]
    assert f"{topics.JOINT_STATES_MEASURED} rate (Hz)" in keys
    assert node.get_parameter("monitored_imus").value == ["pelvis"]


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_exo_run_shuts_down_cleanly(sig, tmp_path, demo_config):
    cfg = tmp_path / "cfg.yaml"
    cfg.write_text(__import__("yaml").safe_dump(demo_config))
    root = str(Path(__file__).resolve().parents[2])
    proc = subprocess.Popen(
        [sys.executable, "-m", "exo_cli.main", "run", "--config", str(cfg)],
        cwd=root,
        env={**os.environ, "PYTHONPATH": root},
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    deadline = time.monotonic() + 30
    lines = []
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        lines.append(line)
        if "exo suite running" in line or not line:
            break
    assert "exo suite running" in lines[-1], "".join(lines)
    proc.send_signal(sig)
    assert proc.wait(10) == 0


@pytest.mark.parametrize("executor_kind", ["events", "single"])
def test_samples_overwritten_while_behind_are_counted(rig, demo_config, live, executor_kind):
    """On the event path too, samples overwritten in a full keep-last queue while the node
    was not spinning show as publication-sequence gaps and are counted as rejected: per
    topic, samples sent = received + rejected. Both executors (rclpy's C++ EventsExecutor
    hands the callback the message info differently from the Python executors).
    """
    from exo_ros.base import sensor_qos
    from exo_ros.sequence import GAP
    from exo_ros.suite import make_executor

    executor = make_executor(executor_kind, rig.ctx)
    args = ["--ros-args", "-p", "sensor_qos_depth:=5"]
    node = JointStateNode(demo_config, context=rig.ctx, cli_args=args)
    executor.add_node(node)
    pub = rig.driver.create_publisher(JointState, topics.JOINT_STATES_MEASURED, sensor_qos(50))
    # a witness with a deep queue on the driver: once it holds a burst, the burst has been
    # delivered (to the node's reader too) without a fixed sleep
    witness = []
    rig.driver.create_subscription(JointState, topics.JOINT_STATES_MEASURED, witness.append,
                                   sensor_qos(50))
    topic, st = topics.JOINT_STATES_MEASURED, node.stats
    good = [0.0, 0.9, 0.0, 0.1, 0.2, 0.0, -0.1, 0.1, 0.0]
    try:
        assert live.spin_until(rig.executor, lambda: pub.get_subscription_count() == 2)
        pub.publish(_js(1.0, COORDINATES, good))
        assert live.spin_until(executor, lambda: st.received[topic] == 1)
        for k in range(1, 13):  # 12 while the node does not spin: the 7 oldest overwritten
            pub.publish(_js(1.0 + 0.01 * k, COORDINATES, good))
        assert live.spin_until(rig.executor, lambda: len(witness) == 13, timeout=30.0)
        assert live.spin_until(executor, lambda: st.received[topic] == 6)
        assert st.rejected[topic] == {GAP: 7}
        # No negative check after a short wait: a last sample, taken once everything before
        # it has been, shows that exactly 6 of the burst got through (no late extra)
        pub.publish(_js(1.2, COORDINATES, good))  # back in step: no gap
        assert live.spin_until(executor, lambda: st.used[topic] >= 7, timeout=30.0)
        assert st.received[topic] == 7
        assert st.used[topic] == 7
        assert st.rejected[topic] == {GAP: 7}
    finally:
        executor.remove_node(node)
        node.destroy_node()
        executor.shutdown()


def test_monitored_imus_are_taken_in_batches_and_gaps_counted(rig, demo_config, live):
    """Monitored IMU topics are drained from a timer; a sample overwritten in the keep-last
    queue between two drains shows as a publication-sequence gap and is counted as rejected,
    so the samples sent equal those received plus those rejected.
    """
    from sensor_msgs.msg import Imu

    from exo_ros.base import sensor_qos
    from exo_ros.sequence import GAP

    args = ["--ros-args", "-p", "monitored_imus:=[pelvis]", "-p", "monitored_qos_depth:=5"]
    node = rig.add(
        JointStateNode(demo_config, context=rig.ctx, cli_args=[*args, "-p", "monitor_poll:=60.0"])
    )
    topic = topics.imu("pelvis")
    assert [s.topic_name for s in node.subscriptions] == [topics.JOINT_STATES_MEASURED]
    pub = rig.driver.create_publisher(Imu, topic, sensor_qos(50))
    witness = []  # deep queue: once it holds a burst, the burst has been delivered
    rig.driver.create_subscription(Imu, topic, witness.append, sensor_qos(50))
    assert live.spin_until(rig.executor, lambda: pub.get_subscription_count() == 2)
    (polled,) = node.polled

    def sent_and_drained(n):
        want = len(witness) + n
        for _ in range(n):
            pub.publish(Imu())
        assert live.spin_until(rig.executor, lambda: len(witness) == want, timeout=30.0)
        return polled.drain()

    assert sent_and_drained(1) == 1
    assert sent_and_drained(3) == 3  # fits the depth: nothing lost
    assert sent_and_drained(12) == 5  # the 7 oldest were overwritten
    assert node.stats.received[topic] == 9
    assert node.stats.rejected[topic] == {GAP: 7}
    assert sent_and_drained(0) == 0

    # The timer drains them too, and shutdown takes what is left.
    timed = JointStateNode(
        demo_config, context=rig.ctx, cli_args=[*args, "-p", "monitor_poll:=0.01"]
    )
    rig.executor.add_node(timed)
    assert live.spin_until(rig.executor, lambda: pub.get_subscription_count() == 3)
    # discovery done on both sides (the reader matched the writer too), no fixed wait
    (timed_polled,) = timed.polled
    assert live.spin_until(rig.executor,
                           lambda: timed_polled._handle.get_publisher_count() == 1, 30.0)
    for _ in range(3):
        pub.publish(Imu())
    assert live.spin_until(rig.executor, lambda: timed.stats.received[topic] == 3,
                           timeout=30.0)
    rig.executor.remove_node(timed)  # its timer stops: only shutdown can take the next one
    want = len(witness) + 1
    pub.publish(Imu())
    assert live.spin_until(rig.executor, lambda: len(witness) == want, timeout=30.0)
    timed.destroy_node()
    assert timed.stats.received[topic] == 4
    assert not timed.stats.rejected[topic]


def test_joint_state_segments_live_as_offline(rig, demo_config, live):
    """A stall longer than kinematics.max_gap and a clock jump back restart the live filter
    where the offline step restarts it; the estimates are the offline step's.
    """
    from exo_pipeline.steps import JointStateStep, StampGuard

    node = rig.add(JointStateNode(demo_config, context=rig.ctx))
    out = []
    rig.driver.create_subscription(JointState, topics.JOINT_STATES, out.append, output_qos(200))
    pub = rig.driver.create_publisher(JointState, topics.JOINT_STATES_MEASURED, output_qos(200))
    assert live.wait_matched(rig.executor, [pub, node.pub_states])
    names = list(COORDINATES)
    base = np.array([0.0, 0.93, 0.0, 0.1, 0.2, 0.0, -0.1, 0.1, 0.0])
    stamps = [1.0 + 0.01 * k for k in range(30)]  # to 1.29
    stamps += [1.8 + 0.01 * k for k in range(30)]  # 0.51 s stall: a new segment
    stamps += [1.0 + 0.01 * k for k in range(10)]  # the clock jumps back 1.09 s: rejected
    stamps += [2.1 + 0.01 * k for k in range(20)]  # resumes after the stream's time
    frames = [(t, base + 0.05 * np.sin(3.0 * t)) for t in stamps]
    for t, z in frames:
        pub.publish(_js(t, names, z))
    st = node.stats
    topic = topics.JOINT_STATES_MEASURED
    assert live.spin_until(rig.executor, lambda: st.received[topic] == len(frames))
    assert live.spin_until(rig.executor, lambda: len(out) == 80)
    kinds = [seg.reason.split(" ")[:2] for seg in node.joint_step.segments]
    assert kinds == [["start"], ["stamp", "gap"], ["clock", "jumped"]]
    # the offline step on the same samples, with the same guard
    guard, step, expected = StampGuard(), JointStateStep(node.cfg.filter), []
    for t, z in frames:
        if guard.check(t) is None:
            expected.append(step.step(t, z, guard.resumed).q)
    got = [np.array(m.position) for m in out]
    np.testing.assert_allclose(got, expected, atol=1e-12)
    diag = node.publish_diagnostics()
    notes = {kv.key: kv.value for kv in diag.status[0].values if kv.key.startswith("note")}
    assert notes["note: filter segments restarted: stamp gap"] == "1"
    assert notes["note: filter segments restarted: clock jumped back"] == "1"


def test_estimates_outside_anatomy_are_counted_live(rig, demo_config):
    """Live as offline's angle warnings: a hip at 172 deg (degrees given as radians, a
    mounting or a sign wrong) is counted per frame and turns the node's health to WARN.
    """
    cfg = dict(demo_config)
    cfg.pop("forceplates")
    node = rig.add(InverseDynamicsNode(cfg, context=rig.ctx))
    for k in range(5):
        m = _estimate(1.0 + 0.01 * k)
        if k >= 2:
            m.position[list(COORDINATES).index("hip_r")] = 3.0
        if k == 4:
            m.velocity[list(COORDINATES).index("knee_l")] = 40.0  # rad/s: deg/s as rad/s
        node.on_estimate(m)
    key = next(k for k in node.stats.notes if k.startswith("estimate: hip_r outside"))
    assert node.stats.notes[key] == 3
    fast = next(k for k in node.stats.notes if k.startswith("estimate: knee_l faster"))
    assert node.stats.notes[fast] == 1
    level, message, _ = node.health()
    assert level == 1
    assert "4 estimates outside anatomical ranges or rates" in message


def test_a_bug_in_a_callback_is_an_internal_error_not_bad_input(rig, demo_config, live):
    """A planted bug (the filter step raising KeyError) is counted apart from bad input,
    turns the health ERROR, and its traceback is logged once per type per period.
    """
    node = rig.add(JointStateNode(demo_config, context=rig.ctx))
    pub = rig.driver.create_publisher(JointState, topics.JOINT_STATES_MEASURED, output_qos(50))
    assert live.wait_matched(rig.executor, [pub])

    def planted(*_args):
        raise KeyError("planted bug")

    node._filter = planted
    names = list(COORDINATES)
    good = [0.0, 0.9, 0.0, 0.1, 0.2, 0.0, -0.1, 0.1, 0.0]
    pub.publish(_js(1.00, names, good[:-1]))  # bad input: length mismatch
    for t in (1.01, 1.02, 1.03):
        pub.publish(_js(t, names, good))
    st = node.stats
    topic = topics.JOINT_STATES_MEASURED
    assert live.spin_until(rig.executor, lambda: st.received[topic] == 4)
    assert st.used[topic] == 0
    assert st.rejected[topic] == {"name/position length mismatch": 1, "internal error: KeyError": 3}
    assert st.internal == {"KeyError": 3}
    health = node.publish_diagnostics().status[1]
    assert health.level == bytes([2])
    assert {kv.key: kv.value for kv in health.values}["internal errors"] == "KeyError: 3"
    assert "internal error: KeyError (3x)" in node.summary()
    # The first of each type was logged; more of the same type within the period are not.
    assert not node.internal_error(KeyError("again"), "in a test")
    assert node.internal_error(ZeroDivisionError("other type"), "in a test")


def test_plate_bytes_not_little_endian_go_to_rclpy(rig, demo_config):
    """A big-endian WrenchStamped (the fast decoder's CdrError) is decoded by rclpy, as the
    joint-state node does; bytes nobody can read are bad input, not an internal error.
    """
    from exo_msgs_py.typestore import get_typestore

    node = rig.add(InverseDynamicsNode(demo_config, context=rig.ctx))
    store = get_typestore()
    cls = store.types[topics.WRENCH_MSG]
    hdr = store.types["std_msgs/msg/Header"]
    stamp = store.types["builtin_interfaces/msg/Time"](sec=2, nanosec=500_000_000)
    vec = store.types["geometry_msgs/msg/Vector3"]
    msg = cls(header=hdr(stamp=stamp, frame_id="right"),
              wrench=store.types["geometry_msgs/msg/Wrench"](
                  force=vec(x=1.0, y=2.0, z=600.0), torque=vec(x=0.5, y=-0.5, z=0.25)))  # fmt: skip
    big = bytes(store.serialize_cdr(msg, topics.WRENCH_MSG, little_endian=False))
    assert big[1] == 0
    topic = topics.forceplate_wrench("right")
    node.on_wrench_raw("right", big)
    assert node.stats.used[topic] == 1
    buf = node.plates["right"]
    assert buf.t[-1] == 2.5
    node.on_wrench_raw("right", b"\x00\x00\x00\x00garbage")
    assert node.stats.received[topic] == 2
    assert node.stats.n_rejected(topic) == 1
    assert not node.stats.internal
