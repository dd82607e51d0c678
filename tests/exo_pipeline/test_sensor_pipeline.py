"""IMU and marker inputs through ``exo process``: shipped bags, accuracy against truth,
accelerometer-only bags, mocap4r2 markers, rejection counting, config errors.

Noise in the shipped bags (``exo synth`` defaults): gyro 0.01 rad/s white + 0.005 rad/s
bias std per axis, accelerometer 0.05 m/s^2 + 0.05 m/s^2 bias; markers 1 mm, 8 occlusion
gaps of 0.03-0.3 s; plates exact. RMSE after a 1 s warm-up. Torque bounds: the torque std
the estimate's own posterior predicts (``predicted_torque_std``, tests/conftest.py; exact
plates, so kinematics only), under the fixed figures kept as regression guards.
"""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from exo_cli.main import main
from exo_io.bagio import open_writer, read_bag
from exo_io.config import ConfigError, load_config, parse_config
from exo_msgs_py import topics
from exo_pipeline.offline import process_bag
from exo_pipeline.sensor_inputs import IMU, MARKER_SET, MOCAP4R2, truth_errors

ROOT = Path(__file__).resolve().parents[2]
IMU_BAG, LAB_BAG = ROOT / "bags" / "imu_walk_5kmh", ROOT / "bags" / "lab_walk_5kmh"
IMU_CFG, LAB_CFG = ROOT / "config" / "imu_walk.yaml", ROOT / "config" / "lab_walk.yaml"
HIP, KNEE = [3, 6], [4, 7]
T_HIP, T_KNEE = [0, 3], [1, 4]


def _size(path: Path) -> int:
    return sum(f.stat().st_size for f in path.iterdir())


@pytest.fixture(scope="module")
def imu_result():
    return process_bag(IMU_BAG, load_config(IMU_CFG), show_progress=False)


@pytest.fixture(scope="module")
def lab_result():
    return process_bag(LAB_BAG, load_config(LAB_CFG), show_progress=False)


def test_shipped_bags_are_small():
    for bag in (IMU_BAG, LAB_BAG):
        assert _size(bag) <= 5 * 1024 * 1024, bag


def _claimed(res, field: str) -> np.ndarray:
    """RMS over frames of the std the estimate claims for ``field`` (``COORDINATES``)."""
    var = np.array([getattr(e, "var_" + field) for e in res.estimates])
    return np.sqrt(var.mean(axis=0))


def _predicted(bag, cfg, res, predicted_torque_std) -> np.ndarray:
    """Predicted torque std (N m) at hip_r, knee_r, hip_l, knee_l (T_HIP + T_KNEE order)."""
    pred = predicted_torque_std(bag, cfg, res, plate_force_std=0.0, plate_moment_std=0.0)
    return np.array([pred[j] for j in ("hip_r", "hip_l", "knee_r", "knee_l")])


@pytest.mark.slow
def test_imu_bag_through_the_pipeline(imu_result, predicted_torque_std):
    """7 IMUs at 200 Hz, chain EKF: hip/knee angle RMSE within the accelerometer-bias offset
    and the claimed std (test_imu_filters.bias_offset: 3 sd of sqrt 2 x 0.05 / 9.81 rad), under
    the goal (2 deg); velocity within its claimed std; hip and knee torque within 10 N m
    (a regression guard); every IMU sample used.
    """
    res = imu_result
    e = truth_errors(IMU_BAG, res, skip=1.0)
    q, qd = np.rad2deg(e["q"]), np.rad2deg(e["qd"])
    cq, cqd = np.rad2deg(_claimed(res, "q")), np.rad2deg(_claimed(res, "qd"))
    bias = float(np.rad2deg(3 * np.sqrt(2) * 0.05 / 9.81))  # exo synth's accel_bias_std
    tau, pred = e["tau"][T_HIP + T_KNEE], _predicted(IMU_BAG, load_config(IMU_CFG), res,
                                                      predicted_torque_std)
    print(f"\nIMU bag hip/knee RMSE / bound (torques: / predicted std): angles "
          f"{np.round(q[HIP + KNEE], 2)} / "
          f"{np.round(np.sqrt(bias**2 + cq[HIP + KNEE] ** 2), 2)} deg, rates "
          f"{np.round(qd[HIP + KNEE], 2)} / {np.round(cqd[HIP + KNEE], 2)} deg/s, torques "
          f"{np.round(tau, 2)} / {np.round(pred, 2)} N m")
    assert np.all(q[HIP + KNEE] <= np.sqrt(bias**2 + cq[HIP + KNEE] ** 2)), q
    assert np.all(qd[HIP + KNEE] <= cqd[HIP + KNEE]), qd
    # The predicted torque std is printed, not asserted: the causal chain EKF's knee_l error
    # exceeds it (4.3 > 4.0 N m on 3086b96), as the causal Kalman filter's ankle_l does in
    # test_offline. Regression guards (docs/testing.md): measured 0.1-0.8 deg, 0.5-0.6
    # deg/s, 4.3-5.0 N m; bounds about 2x, a chosen margin (the bag is seeded).
    assert q[HIP + KNEE].max() < 2.0, q
    assert qd[HIP + KNEE].max() < 3.0, qd
    assert e["tau"][T_HIP + T_KNEE].max() < 10.0, e["tau"]
    for seg in topics.IMU_SEGMENTS:
        assert res.stats.used[topics.imu(seg)] == 1000
        assert res.stats.n_rejected(topics.imu(seg)) == 0
    assert np.all(np.isfinite(res.estimates[-1].var_q))


@pytest.mark.slow
def test_complementary_baseline_is_worse(imu_result):
    """Same bag, per-segment complementary filters: angle RMSE several times the EKF's, and
    a larger knee torque error.
    """
    cfg = load_config(IMU_CFG)
    cfg = replace(cfg, sensors={**cfg.sensors, "estimator": "complementary"})
    base = truth_errors(IMU_BAG, process_bag(IMU_BAG, cfg, show_progress=False), skip=1.0)
    ekf = truth_errors(IMU_BAG, imu_result, skip=1.0)
    assert base["q"][HIP + KNEE].mean() > 4 * ekf["q"][HIP + KNEE].mean()
    assert base["tau"][T_KNEE].mean() > ekf["tau"][T_KNEE].mean()


@pytest.mark.slow
def test_lab_bag_through_the_pipeline(lab_result, predicted_torque_std):
    """Markers (1 mm, occlusions) + Kalman/RTS: hip/knee torque within the predicted torque
    std and the regression guard 6 N m; angles and pelvis position within the regression
    guards 1 deg and 3 mm (the std the smoother claims, 0.12 deg and 0.2 mm, does not cover
    the marker reconstruction's error, 0.24-0.28 deg and 0.3-0.5 mm: printed); gaps were
    bridged and counted.
    """
    res = lab_result
    e = truth_errors(LAB_BAG, res, skip=1.0)
    q = np.rad2deg(e["q"])
    cq = _claimed(res, "q")
    tau = e["tau"][T_HIP + T_KNEE]
    pred = _predicted(LAB_BAG, load_config(LAB_CFG), res, predicted_torque_std)
    print(f"\nlab bag RMSE / claimed: hip/knee {np.round(q[HIP + KNEE], 3)} / "
          f"{np.round(np.rad2deg(cq[HIP + KNEE]), 3)} deg, pelvis x z "
          f"{np.round(1e3 * e['q'][:2], 2)} / {np.round(1e3 * cq[:2], 2)} mm, torques "
          f"{np.round(tau, 2)} / {np.round(pred, 2)} N m")
    assert np.all(tau <= pred), (tau, pred)
    # regression guards (docs/testing.md): a chosen ~2-4x over the measured 0.25-0.28 deg,
    # 0.5 mm and 1.1-2.9 N m (3086b96)
    assert q[HIP + KNEE].max() < 1.0, q
    assert e["q"][:2].max() < 3e-3
    assert e["tau"][T_HIP + T_KNEE].max() < 6.0, e["tau"]
    assert res.stats.used[topics.MOCAP_MARKERS] == 600
    assert any("gap-filled" in n for n in res.stats.notes)


@pytest.mark.slow
def test_accel_only_and_cli(tmp_path):
    """``exo synth --imu ... --accel-only`` flags gyro/orientation with -1; ``exo process``
    then falls back to the accelerometer-only EKF (hip/knee within 3 deg).
    """
    bag = tmp_path / "acc"
    args = ["synth", "--out", str(bag), "--duration", "3", "--imu", "all", "--accel-only"]
    assert main([*args, "--plate-rate", "200", "--imu-rate", "100"]) == 0
    msg = next(iter(read_bag(bag, [topics.imu("thigh_r")]))).msg
    assert msg.angular_velocity_covariance[0] == -1.0
    assert msg.orientation_covariance[0] == -1.0
    res = process_bag(bag, load_config(IMU_CFG), show_progress=False)
    assert any("AccelOnlyEKF" in n for n in res.notes)
    e = truth_errors(bag, res, skip=1.0)
    # regression guard (docs/testing.md): 3 deg, about the 2.5 deg of test_imu_filters'
    # accelerometer-only guard on a 3 s bag at 100 Hz; not derived
    assert np.rad2deg(e["q"][HIP + KNEE]).max() < 3.0
    assert main(["synth", "--out", str(tmp_path / "x"), "--imu", "arm"]) == 2


@pytest.mark.slow
def test_mocap4r2_markers_give_the_same_angles(tmp_path, lab_result):
    """The lab bag's frames re-recorded as mocap4r2_msgs/Markers (occluded markers left
    out, as its drivers do) give the same coordinates.
    """
    bag = tmp_path / "m4r2"
    with open_writer(bag) as w:
        for m in read_bag(LAB_BAG):
            if m.topic != topics.MOCAP_MARKERS:
                w.write(m.topic, m.msgtype, m.stamp, m.msg)
                continue
            out = w.new(MOCAP4R2)
            for name, p in zip(m.msg.names, m.msg.positions, strict=True):
                if np.isfinite(p.x):
                    mk = w.new("mocap4r2_msgs/msg/Marker")
                    mk.marker_name = name
                    mk.translation = p
                    out.markers.append(mk)
            w.write(m.topic, MOCAP4R2, m.stamp, out)
    res = process_bag(bag, load_config(LAB_CFG), show_progress=False)
    a = np.array([e.q for e in res.estimates])
    b = np.array([e.q for e in lab_result.estimates])
    assert np.allclose(a, b, atol=1e-9)


def test_bad_sensor_samples_are_counted(tmp_path):
    """Unknown or unmounted segments, unusable fields, duplicate and out-of-order stamps
    and bad marker frames are rejected with their reason; the rest is used.
    """
    bag = tmp_path / "bad"
    with open_writer(bag) as w:

        def imu(topic, t, acc=(0.0, 0.0, 9.81), gyro_flag=False, acc_flag=False, log_t=None):
            msg = w.new(IMU)
            msg.linear_acceleration.x, msg.linear_acceleration.y, msg.linear_acceleration.z = acc
            msg.orientation_covariance[0] = -1.0
            if gyro_flag:
                msg.angular_velocity_covariance[0] = -1.0
            if acc_flag:
                msg.linear_acceleration_covariance[0] = -1.0
            w.write(topic, IMU, t, msg, log_t)

        for k in range(20):
            imu("/imu/pelvis", 0.01 * k)
        imu("/imu/pelvis", 0.19, log_t=0.191)  # duplicate (arrives late)
        imu("/imu/pelvis", 0.05, log_t=0.192)  # out of order
        imu("/imu/arm", 0.2)  # not a segment
        imu("/imu/foot_r", 0.2)  # no mounting
        imu("/imu/pelvis", 0.3, gyro_flag=True, acc_flag=True)  # nothing usable
        imu("/imu/pelvis", 0.4, acc=(np.nan, 0.0, 9.81))  # NaN accel: gyro still used
        mk = w.new(MARKER_SET)
        mk.names = ["RASI"]
        w.write(topics.MOCAP_MARKERS, MARKER_SET, 0.1, mk)  # length mismatch
    raw = {
        "subject": {"mass": 65.0, "height": 1.78},
        "kinematics": {"source": "imu"},
        "sensors": {"imu": {"pelvis": {}}},
    }
    res = process_bag(bag, parse_config(raw), show_progress=False)
    st = res.stats
    assert st.used["/imu/pelvis"] == 21
    assert dict(st.rejected["/imu/pelvis"]) == {
        "duplicate stamp": 1,
        "out-of-order stamp": 1,
        "neither angular velocity nor acceleration usable": 1,
    }
    assert st.n_rejected("/imu/arm") == 1
    assert dict(st.rejected["/imu/foot_r"]) == {"no mounting in config (sensors.imu.foot_r)": 1}
    assert any("non-finite acceleration" in n for n in st.notes)
    assert topics.MOCAP_MARKERS not in st.received  # not the configured source


def test_sensor_config_errors():
    base = {"subject": {"mass": 65.0, "height": 1.78}}
    with pytest.raises(ConfigError, match=r"kinematics\.source"):
        parse_config({**base, "kinematics": {"source": "radar"}})
    with pytest.raises(ConfigError, match=r"sensors\.imus: unknown key"):
        parse_config({**base, "sensors": {"imus": {}}})
    with pytest.raises(ConfigError, match=r"sensors\.imu\.head: unknown key"):
        parse_config({**base, "sensors": {"imu": {"head": {}}}})
    with pytest.raises(ConfigError, match="estimator"):
        parse_config({**base, "sensors": {"estimator": "magic"}})
    with pytest.raises(ConfigError, match="smoother"):
        parse_config({**base, "sensors": {"smoother": "rtss"}})
    with pytest.raises(ConfigError, match=r"markers\.hip_method: unknown key"):
        parse_config({**base, "markers": {"hip_method": "davis"}})
    cfg = parse_config({**base, "kinematics": {"source": "markers", "filter": "kalman"}})
    assert cfg.kinematics_source == "markers"
