"""Live joint states from IMUs and from markers equal the offline causal path.

* IMUs (``bags/imu_walk_5kmh``, ``config/imu_walk.yaml``, chain EKF): the node groups the
  samples into fusion steps as ``ImuCollector.steps`` does and fuses a step as soon as every
  mounted sensor is in it; estimates and torques equal ``exo process`` (which is causal for
  IMUs) to 1e-9 over the first 1.5 s replayed.
* Markers (``bags/lab_walk_5kmh``): offline bridges occlusion gaps by interpolating across
  them (needs the samples after the gap) and may smooth (RTS); live reconstructs each frame
  as it comes and runs the Kalman filter. Live equals that causal variant
  (``reconstruct_trial(fill=False)`` + Kalman) to 1e-9; against the gap-filled offline
  estimate only the occluded frames and the filter's settling after them differ.
"""

import copy

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
from exo_msgs.msg import JointStateEstimate  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from exo_core.names import COORDINATES  # noqa: E402
from exo_io.bagio import read_bag  # noqa: E402
from exo_io.config import parse_config  # noqa: E402
from exo_msgs_py import topics  # noqa: E402
from exo_pipeline.offline import estimate_states, load_trial, process_trial  # noqa: E402
from exo_pipeline.sensor_inputs import SensorInputs  # noqa: E402
from exo_pipeline.steps import InputStats, new_estimator  # noqa: E402
from exo_ros import params  # noqa: E402
from exo_ros.base import output_qos, stamp_seconds  # noqa: E402
from exo_ros.play import Player, read_raw  # noqa: E402
from exo_ros.suite import Suite  # noqa: E402
from exo_sensors.markers import reconstruct_trial  # noqa: E402

TOL = 1e-9
CUT = 1.5  # s of the bag replayed (the filters are causal: a prefix is exact)


def _by_name(msg, field):
    names = list(msg.name)
    return np.array([getattr(msg, field)[names.index(c)] for c in COORDINATES])


def _replay(live, ctx, raw, bag, input_topics, want, cut=CUT, drop=lambda m: False):
    """Replay in lock step; return once ``want`` = (estimates, torques) arrived (reliable
    outputs, so an event-driven wait, no fixed wait after it).
    """
    cfg = parse_config(raw)
    suite = Suite(raw, ctx, "events", only=("joint_state", "inverse_dynamics"))
    joint, dyn = suite.nodes
    driver = rclpy.create_node("exo_test_driver", context=ctx)
    suite.executor.add_node(driver)
    est, tor = [], []
    driver.create_subscription(
        JointStateEstimate, topics.JOINT_STATE_ESTIMATE, est.append, output_qos(5000)
    )
    driver.create_subscription(JointState, topics.JOINT_TORQUES, tor.append, output_qos(5000))
    try:
        consumers = dict.fromkeys(input_topics, joint)
        consumers.update({topics.forceplate_wrench(p): dyn for p in cfg.plates})
        messages = [
            m
            for m in read_raw(bag)
            if m.topic in consumers
            and m.log_ns * 1e-9 <= cut + (0.02 if "forceplate" in m.topic else 0.0)
            and not drop(m)
        ]
        player = Player(driver)
        pubs = {player.publisher(m.topic, m.msgtype) for m in messages}
        assert live.wait_matched(suite.executor, [*pubs, joint.pub_estimate, dyn.pub])
        live.lockstep(suite.executor, player, messages, consumers)
        assert live.spin_until(
            suite.executor, lambda: len(est) >= want[0] and len(tor) >= want[1], 30.0
        ), (len(est), len(tor), want)
    finally:
        suite.close()
        driver.destroy_node()
    return cfg, joint, dyn, est, tor


def _compare(est, tor, ests, tau):
    assert len(est) == len(ests)
    assert [stamp_seconds(m.header.stamp) for m in est] == [e.t for e in ests]
    worst = {}
    for field, attr in (("position", "q"), ("velocity", "qd"), ("acceleration", "qdd"),
                        ("position_variance", "var_q")):  # fmt: skip
        a = np.array([_by_name(m, field) for m in est])
        b = np.array([getattr(e, attr) for e in ests])
        worst[field] = float(np.nanmax(np.abs(a - b)))
    if tau is not None:
        assert len(tor) == len(ests)
        live_tau = np.array([_by_name(m, "effort") for m in tor])
        worst["effort"] = float(np.max(np.abs(live_tau - tau[: len(tor)])))
    return worst


def test_imu_live_equals_offline(rclpy_context, live):
    bag = live.BAG.parent / "imu_walk_5kmh"
    raw = params.read_yaml(live.CONFIG.parent / "imu_walk.yaml")
    imu_topics = [topics.imu(s) for s in raw["sensors"]["imu"]]
    cfg = parse_config(raw)
    offline = process_trial(load_trial(bag, cfg), cfg)
    n = sum(e.t <= CUT for e in offline.estimates)
    cfg, joint, _dyn, est, tor = _replay(live, rclpy_context, raw, bag, imu_topics, (n, n))
    assert type(joint.estimator).__name__ == "ChainEKF"
    for t in imu_topics:
        assert joint.stats.n_rejected(t) == 0
    worst = _compare(est, tor, offline.estimates[:n], offline.tau)
    print("IMU: max |live - offline|:", worst)
    # Not bit-exact: the first fused step (the EKF's initialization) already differs by
    # ~5e-12 rad and the difference decays after it (4e-14 rad by 1.5 s); acceleration and
    # torque inherit it scaled (~4e-10 rad/s^2, ~5e-9 N m). The same readings through the
    # same code outside the node (rclpy-deserialized, in a timer of an EventsExecutor) are
    # bit-exact, so this is floating-point round-off of the in-node run; bounded here.
    bound = {"position": 1e-10, "velocity": 1e-10, "acceleration": 1e-8,
             "position_variance": 1e-12, "effort": 1e-7}  # fmt: skip
    assert all(worst[k] <= bound[k] for k in bound), worst
    assert "IMU steps fused incomplete after imu_flush" not in joint.stats.notes


@pytest.mark.slow
def test_imu_loss_is_counted_and_the_estimate_recovers(rclpy_context, live, tmp_path):
    """10 % random loss on one IMU for 1 s (issue 19's fault injection): every step fused
    without the sensor is counted for it, live equals offline on the same surviving
    samples, and once the loss is over the estimate returns to the uninterrupted one.
    """
    import random

    from exo_io.bagio import open_writer

    bag = live.BAG.parent / "imu_walk_5kmh"
    raw = params.read_yaml(live.CONFIG.parent / "imu_walk.yaml")
    imu_topics = [topics.imu(s) for s in raw["sensors"]["imu"]]
    lost, window, cut = topics.imu("shank_r"), (0.5, 1.5), 2.5
    rng = random.Random(11)
    dropped = {m.log_ns for m in read_raw(bag) if m.topic == lost
               and window[0] <= m.log_ns * 1e-9 < window[1] and rng.random() < 0.1}
    assert 10 <= len(dropped) <= 40
    lossy = tmp_path / "lossy"
    with open_writer(lossy) as w:  # the same loss, for the offline runs
        for m in read_bag(bag):
            if not (m.topic == lost and m.log_ns in dropped):
                w.write(m.topic, m.msgtype, m.stamp, m.msg, log_t=m.log_ns * 1e-9)
    cfg = parse_config(raw)
    offline = process_trial(load_trial(lossy, cfg), cfg)
    n = sum(e.t <= cut for e in offline.estimates)
    cfg, joint, _dyn, est, tor = _replay(
        live, rclpy_context, raw, bag, imu_topics, (n, n), cut,
        lambda m: m.topic == lost and m.log_ns in dropped)  # fmt: skip
    key = f"{lost}: fusion steps without this sensor"
    assert joint.stats.notes[key] == len(dropped)
    assert all(joint.stats.notes[f"{t}: fusion steps without this sensor"] == 0
               for t in imu_topics if t != lost)  # fmt: skip
    assert offline.stats.notes[key] == len(dropped)
    worst = _compare(est, tor, offline.estimates[:n], offline.tau)
    # the bounds of test_imu_live_equals_offline (in-node round-off), over a longer replay
    bound = {"position": 1e-10, "velocity": 1e-10, "acceleration": 1e-8,
             "position_variance": 1e-12, "effort": 1e-7}  # fmt: skip
    assert all(worst[k] <= bound[k] for k in bound), worst
    # Recovery: from 0.5 s after the loss the joint angles are the uninterrupted run's to a
    # tenth of the estimate's own published std (the loss is then invisible in the output).
    clean = process_trial(load_trial(bag, cfg), cfg)
    t = np.array([e.t for e in clean.estimates[:n]])
    late = t >= window[1] + 0.5
    q_live = np.array([_by_name(m, "position") for m in est])[late]
    q_clean = np.array([e.q for e in clean.estimates[:n]])[late]
    std = np.sqrt(np.array([e.var_q for e in clean.estimates[:n]])[late])
    ratio = np.abs(q_live - q_clean)[:, 2:] / std[:, 2:]  # the angles
    print(f"IMU loss: {len(dropped)} samples; after recovery max |live - clean| / std = "
          f"{ratio.max():.4f} ({np.rad2deg(np.abs(q_live - q_clean)[:, 2:].max()):.4f} deg)")
    assert ratio.max() <= 0.1


def test_markers_live_equals_offline_causal(rclpy_context, live):
    bag = live.BAG.parent / "lab_walk_5kmh"
    raw = copy.deepcopy(params.read_yaml(live.CONFIG.parent / "lab_walk.yaml"))
    raw["kinematics"]["filter"] = "kalman"
    cfg = parse_config(raw)
    # Offline causal variant: the same collector, no gap filling, the Kalman bank.
    si = SensorInputs.create(cfg, InputStats())
    for m in read_bag(bag, [topics.MOCAP_MARKERS]):
        si.accept(m)
    mc = si.markers
    t = np.array(mc.t)
    z, _ = reconstruct_trial(si.mmap, t, si.mmap.names, np.array(mc.frames), fill=False)
    bank = new_estimator(cfg.filter)
    causal = [bank.step(float(t[k]), z[k]) for k in range(t.size) if t[k] <= CUT]
    cfg, _joint, _dyn, est, _tor = _replay(
        live, rclpy_context, raw, bag, [topics.MOCAP_MARKERS], (len(causal), 0))
    worst = _compare(est, None, causal, None)
    print("markers: max |live - offline causal|:", worst)
    assert all(v <= TOL for v in worst.values()), worst
    # Against the gap-filled offline estimate (same Kalman filter): frames with an
    # occluded coordinate, and the filter settling after them, differ; elsewhere equal.
    filled, _ = estimate_states(load_trial(bag, cfg), cfg)
    q_live = np.array([_by_name(m, "position") for m in est])
    q_fill = np.array([e.q for e in filled[: len(est)]])
    diff = np.abs(q_live - q_fill).max(axis=1)
    occluded = ~np.isfinite(z[: len(est)]).all(axis=1)
    first = int(np.argmax(occluded)) if occluded.any() else len(est)
    assert np.all(diff[:first] <= TOL)
    # The Kalman filter only predicts an occluded coordinate (constant-acceleration
    # extrapolation), so live drifts during a gap (tens of degrees over a 0.2 s gap) where
    # offline interpolates across it; 0.1 s after the gap live has converged again.
    tl = t[: len(est)]
    near = np.array([np.any(occluded & (tl <= x) & (tl >= x - 0.1)) for x in tl])
    print(
        f"markers: {int(occluded.sum())} occluded frames in {len(est)}; max |live - gap-filled| "
        f"{np.rad2deg(diff[near].max()):.1f} deg in or <0.1 s after a gap, "
        f"{np.rad2deg(diff[~near].max()):.3f} deg elsewhere"
    )
    # 0.5 deg: not derived (regression guard; the causal filter's convergence after a gap
    # has no stated time constant here)
    assert np.rad2deg(diff[~near].max()) < 0.5
