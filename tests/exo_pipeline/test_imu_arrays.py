"""IMU input at array speed equals the message-by-message path.

Oracle: every ``/imu/*`` message of the bag deserialized by rosbags and validated one at a
time (``ImuCollector.add``), then grouped by the live path's ``ImuSteps`` (one reading at a
time, in stamp order). ``load_trial`` decodes whole topics instead
(``ImuCollector.add_many``) and groups with arrays. Checked on the bundled IMU bag and on a
bag whose topics mix good samples with flagged fields, a late duplicate and an implausible
rate (those topics fall back to one by one): the same steps, readings and counts exactly.
"""

from pathlib import Path

import numpy as np
import pytest

from exo_io.bagio import open_writer, read_bag
from exo_io.config import load_config, parse_config
from exo_msgs_py import topics
from exo_pipeline.offline import load_trial
from exo_pipeline.sensor_inputs import ImuCollector, ImuSteps
from exo_pipeline.steps import InputStats

ROOT = Path(__file__).resolve().parents[2]
IMU = topics.IMU_MSG


def _reference(bag, mounted, tol):
    stats = InputStats()
    col = ImuCollector(stats, mounted)
    samples = []
    for m in read_bag(bag):
        if m.msgtype == IMU and m.topic.startswith(topics.IMU_PREFIX):
            r = col.validate(m.topic, m.stamp, m.msg)
            if r is not None:
                samples.append((m.stamp, m.log_ns, topics.segment_of_imu_topic(m.topic), r))
    group = ImuSteps(tol)
    out = []
    for t, _, seg, r in sorted(samples, key=lambda s: (s[0], s[1])):
        out += [(st, rs) for st, rs, _ in group.add(t, seg, r)]
    last = group.flush()
    if last is not None:
        out.append(last[:2])
    return out, stats


def _same(steps, ref):
    assert len(steps) == len(ref)
    for (t, rs), (t_ref, rs_ref) in zip(steps, ref, strict=True):
        assert t == t_ref
        assert list(rs) == list(rs_ref)
        for seg, r in rs.items():
            for field in ("gyro", "accel", "orientation"):
                a, b = getattr(r, field), getattr(rs_ref[seg], field)
                assert (a is None) == (b is None), (t, seg, field)
                if a is not None:
                    assert np.array_equal(a, b), (t, seg, field)


def _counts(stats):
    return ({k: v for k, v in stats.received.items() if k.startswith(topics.IMU_PREFIX)},
            {k: v for k, v in stats.used.items() if k.startswith(topics.IMU_PREFIX)},
            {k: dict(v) for k, v in stats.rejected.items() if k.startswith(topics.IMU_PREFIX)},
            dict(stats.notes))


def test_bundled_bag():
    cfg = load_config(ROOT / "config/imu_walk.yaml")
    bag = ROOT / "bags/imu_walk_5kmh"
    trial = load_trial(bag, cfg)
    sc = trial.sensors
    assert sc is not None
    ref, stats = _reference(bag, set(sc.mounts), sc.config.sync_tolerance)
    _same(sc.steps, ref)
    assert _counts(trial.stats)[:3] == _counts(stats)[:3]


@pytest.fixture
def mixed_bag(tmp_path):
    bag = tmp_path / "mixed"
    rng = np.random.default_rng(4)
    with open_writer(bag) as w:
        def imu(seg, t, gyro=(0.1, 0.0, 0.0), flag_gyro=False, quat=None, log_t=None):
            msg = w.new(IMU)
            a = np.array([0.0, 0.0, 9.81]) + rng.normal(size=3)
            msg.linear_acceleration.x, msg.linear_acceleration.y, msg.linear_acceleration.z = a
            msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z = gyro
            if flag_gyro:
                msg.angular_velocity_covariance[0] = -1.0
            if quat is None:
                msg.orientation_covariance[0] = -1.0
            else:
                msg.orientation.x, msg.orientation.y, msg.orientation.z, msg.orientation.w = quat
            w.write(topics.imu(seg), IMU, t, msg, log_t)

        for k in range(60):
            t = 0.005 * k
            imu("pelvis", t, quat=(0.0, 0.0, 0.0, 1.0))  # clean, with orientation: whole
            imu("thigh_r", t + 0.0004, flag_gyro=k % 7 == 0)  # mixed flags: one by one
            imu("shank_r", t + 0.0002, gyro=(50.0, 0, 0) if k == 30 else (0.1, 0, 0))
            if k == 40:
                imu("pelvis", t, log_t=t + 0.001)  # a late duplicate: pelvis one by one
            imu("thigh_l", t + 0.0001, quat=(0.0, 0.6, 0.0, 0.8))  # clean: taken whole
            imu("foot_l", t)  # not mounted: rejected whole
    return bag


def test_mixed_bag(mixed_bag):
    raw = {"subject": {"mass": 65.0, "height": 1.78}, "kinematics": {"source": "imu"},
           "sensors": {"imu": {"pelvis": {}, "thigh_r": {}, "shank_r": {}, "thigh_l": {}}}}
    cfg = parse_config(raw)
    trial = load_trial(mixed_bag, cfg)
    sc = trial.sensors
    assert sc is not None
    ref, stats = _reference(mixed_bag, set(sc.mounts), sc.config.sync_tolerance)
    _same(sc.steps, ref)
    got, want = _counts(trial.stats), _counts(stats)
    assert got[:3] == want[:3]
    assert {k: v for k, v in got[3].items() if "fusion steps" not in k} == want[3]
    assert want[2]["/imu/pelvis"] == {"duplicate stamp": 1}
    assert want[2]["/imu/foot_l"] == {"no mounting in config (sensors.imu.foot_l)": 60}
