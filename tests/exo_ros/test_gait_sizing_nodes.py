"""Gait-phase and actuator-sizing nodes: parameters, QoS, bad frames, worker shutdown."""

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import ReliabilityPolicy  # noqa: E402

from exo_dynamics.inverse_dynamics import TorqueResult  # noqa: E402
from exo_msgs_py import topics  # noqa: E402
from exo_ros.actuator_sizing_node import BEHIND, ActuatorSizingNode  # noqa: E402
from exo_ros.gait_phase_node import FRAMES, GaitPhaseNode  # noqa: E402
from exo_ros.suite import build_nodes  # noqa: E402
from exo_sensors.joint_filter import Estimate  # noqa: E402


def _est(t, q=None):
    z = np.zeros(9)
    return Estimate(t, z if q is None else q, z, z, z, z, z)


@pytest.fixture
def ex(rclpy_context):
    executor = SingleThreadedExecutor(context=rclpy_context)
    nodes = []

    def add(node):
        executor.add_node(node)
        nodes.append(node)
        return node

    yield add
    for n in nodes:
        executor.remove_node(n)
        n.destroy_node()
    executor.shutdown()


def test_gait_node_qos_bad_frame_and_health(ex, demo_config, rclpy_context):
    node = ex(GaitPhaseNode(demo_config, context=rclpy_context))
    assert node.get_parameter("subject.mass").value == 65.0
    assert node.describe_parameter("publish_phase").description
    pubs = {p.topic_name: p.qos_profile.reliability for p in node.publishers}
    assert pubs[topics.GAIT_PHASE] == pubs[topics.GAIT_EVENTS] == ReliabilityPolicy.RELIABLE
    level, msg, _ = node.health()
    assert level == 1
    assert "inverse-dynamics" in msg
    node.on_frame(_est(0.0), TorqueResult(np.zeros(9)), node.get_clock().now().to_msg())
    node.on_frame(_est(0.01, np.full(9, np.nan)), None, node.get_clock().now().to_msg())
    assert node.stats.used[FRAMES] == 1
    assert node.stats.n_rejected(FRAMES) == 1
    assert node.health()[0] == 0
    diag = node.publish_diagnostics()
    values = {kv.key: kv.value for kv in diag.status[0].values}
    assert values[f"{FRAMES} rejected"] == "1"


@pytest.mark.parametrize("worker", [False, True])
def test_sizing_node_worker_and_shutdown(ex, demo_config, rclpy_context, worker):
    node = ex(ActuatorSizingNode(demo_config, context=rclpy_context))
    node.destroy_node()  # the default: a worker process, stopped with the node
    assert node._proc is None
    node = ActuatorSizingNode(
        demo_config,
        context=rclpy_context,
        cli_args=["--ros-args", "-p", f"worker:={str(worker).lower()}", "-p", "idle_publish:=0.2"],
    )
    ex(node)
    assert (node._proc is not None) == worker
    assert node.describe_parameter("history").description
    stamp = node.get_clock().now().to_msg()
    tau = np.linspace(-30, 30, 9)
    for k in range(50):  # a sine on every joint, no plate: the whole record is one cycle
        est = _est(k * 0.01)
        est.qd[:] = np.sin(k * 0.1)
        node.on_frame(est, TorqueResult(tau * np.cos(k * 0.1)), stamp)
    executor = node.executor
    import time

    end = time.monotonic() + 10
    while node.published == 0 and time.monotonic() < end:
        executor.spin_once(timeout_sec=0.05)
    assert node.published == 1
    assert node.last_result["cycles"] == 1
    assert node.health()[0] in (0, 1)


def test_suite_wires_frames_in_process(demo_config, rclpy_context):
    nodes = build_nodes(demo_config, rclpy_context)
    try:
        names = [n.get_name() for n in nodes]
        assert names == [
            "exo_joint_state",
            "exo_inverse_dynamics",
            "exo_gait_phase",
            "exo_actuator_sizing",
        ]
        assert [f.__self__ for f in nodes[1].frame_listeners] == nodes[2:]
    finally:
        for n in nodes:
            n.destroy_node()


def test_sizing_handoff_never_blocks_a_stalled_worker(ex, demo_config, rclpy_context):
    """The worker stopped (SIGSTOP): the node's timer keeps handing over batches far beyond a
    pipe's buffer without blocking, reports the lag and backlog, and the worker catches up
    once it runs again, every frame accounted for.
    """
    import os
    import signal
    import threading
    import time

    node = ex(ActuatorSizingNode(demo_config, context=rclpy_context))
    os.kill(node._proc.pid, signal.SIGSTOP)
    try:
        stamp = node.get_clock().now().to_msg()
        tau = TorqueResult(np.linspace(-30, 30, 9))
        for k in range(20_000):  # 20 s of 1 kHz frames, ~6 MB pickled: 100x a pipe's buffer
            node.on_frame(_est(k * 1e-3), tau, stamp)
            if k % 50 == 49:
                done = threading.Thread(target=node._tick)
                done.start()
                # a blocking hand-off waits forever on the stopped worker's full pipe, so a
                # generous timeout still catches it and a slow machine does not fail it
                done.join(30.0)
                assert not done.is_alive(), "the hand-off blocked the timer"
        time.sleep(BEHIND + 0.1)
        node._tick()
        assert node.sent == 20_000
        assert node.acked < node.sent
        level, msg, values = node.health()
        assert level == 1
        assert "behind" in msg
        assert dict(values)["worker backlog frames"] == str(node.sent - node.acked)
    finally:
        os.kill(node._proc.pid, signal.SIGCONT)
    end = time.monotonic() + 30
    while node.acked < node.sent and time.monotonic() < end:
        node._tick()
        time.sleep(0.02)
    assert node.acked == node.sent == node.stats.used[FRAMES] == 20_000
    assert node.worker_lag() == 0.0


def test_sizing_worker_runs_niced_and_bad_niceness_is_refused(ex, demo_config, rclpy_context):
    """The worker lowers its own priority by ``worker_nice`` (default 10) once it runs; a
    niceness outside 0-19 is a clear error.
    """
    import os
    import time

    node = ex(ActuatorSizingNode(demo_config, context=rclpy_context))
    want = min(os.getpriority(os.PRIO_PROCESS, 0) + 10, 19)
    end = time.monotonic() + 20
    while os.getpriority(os.PRIO_PROCESS, node._proc.pid) != want and time.monotonic() < end:
        time.sleep(0.05)
    assert os.getpriority(os.PRIO_PROCESS, node._proc.pid) == want
    with pytest.raises(ValueError, match="worker_nice"):
        ActuatorSizingNode(
            demo_config, context=rclpy_context, cli_args=["--ros-args", "-p", "worker_nice:=25"]
        )


def test_packed_batch_layout():
    """A batch's rows are t, tau, qd, qdd of JOINTS, then the right and left foot forces."""
    from exo_core.names import COORDINATES, JOINTS
    from exo_pipeline.live_steps import packed_batch

    rng = np.random.default_rng(3)
    frames = [
        (0.001 * k, *(rng.normal(size=len(COORDINATES)) for _ in range(3)), 10.0 * k, -k)
        for k in range(5)
    ]
    got = packed_batch(frames)
    i = [COORDINATES.index(j) for j in JOINTS]
    for row, (t, tau, qd, qdd, fr, fl) in zip(got, frames, strict=True):
        np.testing.assert_array_equal(row, [t, *tau[i], *qd[i], *qdd[i], fr, fl])
    assert got.shape == (5, 1 + 3 * len(JOINTS) + 2)


def _ns_stamp(ns):
    from builtin_interfaces.msg import Time

    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def test_frames_wait_while_the_suite_is_behind_its_inputs(ex, demo_config, rclpy_context):
    """Behind its inputs, the inverse-dynamics node publishes the torques and holds the frames
    back from the gait and sizing nodes (at most hold_frames_max); it hands them on in order,
    one extra a frame once it has caught up, all of them after HAND_IDLE without frames, and
    at shutdown. Stamps far from the host clock (replayed bags) are never held.
    """
    import time

    from exo_ros.inverse_dynamics_node import HAND_IDLE, InverseDynamicsNode

    cfg = {**demo_config, "forceplates": {}}  # no plate to wait for: each estimate drains
    idn = InverseDynamicsNode(
        cfg, context=rclpy_context, cli_args=["--ros-args", "-p", "hold_frames_max:=5"]
    )
    ex(idn)
    assert idn.describe_parameter("hold_frames_after").description
    got = []
    idn.frame_listeners.append(lambda est, out, stamp: got.append(est.t))
    k = 0

    # Lags of +-0.5 s, not 5 ms and 0: "behind" is 1 ms < lag < 1 s (hold_frames_after
    # 0.001), so the node's own processing time (added to the lag) decides nothing unless it
    # exceeds 0.5 s, however loaded the machine.
    behind, ahead = 0.5, -0.5

    def feed(lag_s):
        nonlocal k
        idn.on_estimate_direct(_est(0.001 * k), _ns_stamp(time.time_ns() - round(lag_s * 1e9)))
        k += 1

    for _ in range(8):  # behind: held, the oldest handed on beyond 5
        feed(behind)
    assert idn.published == 8
    assert got == [0.0, 0.001, 0.002]
    assert len(idn._held) == 5
    assert idn.frames_held == 8
    feed(ahead)  # caught up: the oldest held frame goes along with this one (queued behind)
    assert got == [0.001 * i for i in range(5)]
    health = dict(idn.health()[2])
    assert health["frames held for gait and sizing"] == "4"
    end = time.monotonic() + max(30.0, 10 * HAND_IDLE)  # a generous timeout, not a threshold
    while len(got) < 9 and time.monotonic() < end:  # no frames: all handed on by the timer
        idn.executor.spin_once(timeout_sec=0.01)
    assert got == [0.001 * i for i in range(9)]
    for _ in range(3):  # a replayed bag's stamps (years old) are not held
        feed(1e8)
    assert len(got) == 12
    assert not idn._held
    for _ in range(2):
        feed(behind)
    assert len(got) == 12
    idn.destroy_node()  # hands on what is held
    assert got == [0.001 * i for i in range(14)]


def test_nodes_alone_subscribe_their_frames(demo_config, rclpy_context):
    """Composed with ``frames="topics"`` (or alone) the gait and sizing nodes take the
    inverse-dynamics node's topics; in-process wiring drops those subscriptions.
    """
    loads = [topics.GROUND_REACTION.format(foot=f) for f in ("foot_r", "foot_l")]
    for frames in ("topics", "in_process"):
        nodes = build_nodes(demo_config, rclpy_context, frames=frames)
        try:
            _, idn, gait, sizing = nodes
            subs = {n.get_name(): {s.topic_name for s in n.subscriptions} for n in nodes}
            if frames == "topics":
                assert idn.frame_listeners == []
                assert subs["exo_gait_phase"] >= {topics.JOINT_TORQUES, *loads}
                assert subs["exo_actuator_sizing"] >= {
                    topics.JOINT_TORQUES, topics.JOINT_STATE_ESTIMATE, *loads}
                assert set(gait.monitor.expected) == {topics.JOINT_TORQUES, *loads}
                assert set(idn.pub_loads) == {"foot_r", "foot_l"}
            else:
                assert [f.__self__ for f in idn.frame_listeners] == [gait, sizing]
                assert not subs["exo_gait_phase"] & {topics.JOINT_TORQUES, *loads}
                assert not subs["exo_actuator_sizing"] & {topics.JOINT_TORQUES, *loads}
        finally:
            for n in nodes:
                n.destroy_node()
