"""The harder synthetic walk (issue 18, item 6): soft tissue, mounting errors, misaligned
sensor axes and a pelvis that does not follow the legs, through calibration, the chain EKF
and the plate-free torques (the wearable path).

Trial: 65 kg / 1.78 m, 5 km/h, seven IMUs at 100 Hz with ``ImuNoise()``; 2 s standing (the
model's zero pose, as ``exo calibrate`` expects a trial to start), then 8 s of walking.
``HardWalk()``: shank 5 m/s^2 and thigh 3 m/s^2 soft-tissue oscillation at 10 and 8 Hz through
stance, mountings off by 5 deg (std) about the sagittal axis plus 2 deg about a random axis
and 10 mm, pelvis sway 20 mm fore-aft and 5 mm vertical that the legs do not follow.
"""

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import pytest

from exo_dynamics.anthropometry import make_subject
from exo_dynamics.model import build_biped
from exo_msgs_py import topics
from exo_sensors.calibration import SensorSeries, calibrate
from exo_sensors.chain_ekf import ChainEKF, ChainSettings
from exo_sensors.imu_model import ImuReading, Mount, default_mounts, ground_height
from exo_sim.gait_reference import normal_gait
from exo_sim.imu import HardWalk, ImuNoise, simulate_imus, stance_envelope
from exo_sim.walk import treadmill_kinematics

RATE, STAND, WALK = 100.0, 2.0, 8.0
HIP_KNEE = [3, 4, 6, 7]
GOAL_DEG = 2.0  # the project's goal for hip and knee angles from IMUs (test_imu_filters.py)


@dataclass(frozen=True)
class Still:
    """Standing in the zero pose, feet on the ground."""

    q0: np.ndarray
    pattern: object = None

    def coordinates(self, t: np.ndarray, deriv: int = 0) -> np.ndarray:
        """Constant coordinates (zero rates)."""
        n = np.atleast_1d(t).size
        return np.tile(self.q0 if deriv == 0 else np.zeros(9), (n, 1))


@pytest.fixture(scope="module")
def trial():
    b = build_biped(make_subject(65.0, 1.78))
    kin = treadmill_kinematics(b, normal_gait(5.0, 1.78))
    nominal = default_mounts(b, topics.IMU_SEGMENTS)
    hard = HardWalk()
    swayed, true = hard.apply(kin, nominal, np.random.default_rng(5))
    q0 = np.zeros(9)
    q0[1] = ground_height(b, q0)
    still = simulate_imus(b, Still(q0), true, STAND, RATE, rng=np.random.default_rng(6))
    walks = {
        "hard": simulate_imus(b, swayed, true, WALK, RATE, rng=np.random.default_rng(7),
                              tissue=hard.tissue),
        "no tissue": simulate_imus(b, swayed, true, WALK, RATE, rng=np.random.default_rng(7)),
    }
    exact = simulate_imus(b, kin, true, WALK, RATE, ImuNoise(0, 0, 0, 0, 0))
    exact_hard = simulate_imus(b, kin, true, WALK, RATE, ImuNoise(0, 0, 0, 0, 0),
                               np.random.default_rng(7), tissue=hard.tissue)
    return {"biped": b, "kin": kin, "swayed": swayed, "nominal": nominal, "true": true,
            "still": still, "walks": walks, "exact": exact, "exact_hard": exact_hard}


def _calibrated(tr, walk):
    st, wk = tr["still"], tr["walks"][walk]
    series = {s: SensorSeries(np.vstack([st.accel[:, i], wk.accel[:, i]]),
                              np.vstack([st.gyro[:, i], wk.gyro[:, i]]))
              for i, s in enumerate(wk.segments)}
    cal = calibrate(series, RATE)
    # the position on the segment is not calibrated: the nominal one stays
    return {s: Mount(s, cal.rotations[s], tr["nominal"][s].position) for s in wk.segments}


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.rad2deg(np.linalg.norm(pin.log3(a.T @ b))))


def _rmse_deg(tr, mounts, walk, settings=None):
    st, kin = tr["walks"][walk], tr["swayed"]
    ekf = ChainEKF(tr["biped"], mounts, settings or ChainSettings())
    q = np.array([
        ekf.step(float(t), {s: ImuReading(st.gyro[k, i], st.accel[k, i])
                            for i, s in enumerate(st.segments)}).q
        for k, t in enumerate(st.t)
    ])
    sel = st.t >= 1.0
    return np.rad2deg(np.sqrt(np.mean((q[sel] - kin.coordinates(st.t[sel])) ** 2, axis=0)))


@pytest.mark.slow
def test_soft_tissue_is_as_on_real_shanks(trial):
    """The oscillation the hard walk adds to the shank accelerometer (exact readings, with
    minus without): a peak between 4 and 8 m/s^2 in stance (real Xsens shanks: about +/-7;
    the generator's 5 m/s^2 plus its onset after heel strike), nothing in swing, and its
    spectrum peaking at 10 Hz.
    """
    e, h = trial["exact"], trial["exact_hard"]
    i = e.segments.index("shank_r")
    d = np.linalg.norm(h.accel[:, i] - e.accel[:, i], axis=1)
    env = stance_envelope(trial["kin"].pattern, e.t, "r")
    assert 4.0 < d[env > 0.5].max() < 8.0
    pat = trial["kin"].pattern
    swing = (env == 0) & (stance_envelope(pat, e.t - 1e-3, "r") == 0) & (
        stance_envelope(pat, e.t + 1e-3, "r") == 0)  # not at a stance's first or last sample
    assert d[swing].max() < 1e-6
    spec = np.abs(np.fft.rfft(h.accel[:, i, 0] - e.accel[:, i, 0]))
    freq = np.fft.rfftfreq(e.t.size, 1.0 / RATE)
    assert abs(freq[np.argmax(spec)] - 10.0) < 1.0


def test_calibration_recovers_the_mountings(trial):
    """``calibrate`` on the standing start and the hard walk recovers every sensor's
    rotation in its segment to within 1.5 deg, whatever the mounting error (drawn with 5 deg
    std plus 2 deg misalignment). Why 1.5 deg: standing fixes each sensor's z axis from
    gravity, off by the accelerometer bias (0.05 m/s^2 std per axis: 0.29 deg per tilt axis,
    0.41 deg combined, so 3.5 std is 1.5 deg; the white noise averages out over 200
    samples); walking fixes the y axis from the gyro's principal axis, which the planar walk
    and the soft tissue's sagittal wobble keep on the segment's y (off by the 0.005 rad/s
    gyro bias against rates of several rad/s: under 0.2 deg).
    """
    cal = _calibrated(trial, "hard")
    for s, m in cal.items():
        err = _angle_deg(m.rotation, trial["true"][s].rotation)
        before = _angle_deg(trial["nominal"][s].rotation, trial["true"][s].rotation)
        print(f"{s}: mounting error {before:.1f} deg, after calibration {err:.2f} deg")
        assert err < 1.5, s


@pytest.mark.slow
def test_chain_ekf_with_calibrated_mountings(trial):
    """Mounting errors, misalignment and pelvis sway without soft tissue: with the
    calibrated mountings the chain EKF keeps hip and knee within the 2 deg goal; told the
    nominal mountings instead, every sensor's error enters as a segment-angle offset, and the
    mean hip/knee error is larger than with calibration.
    """
    cal = _calibrated(trial, "no tissue")
    with_cal = _rmse_deg(trial, cal, "no tissue")
    nominal = _rmse_deg(trial, trial["nominal"], "no tissue")
    print(f"hip/knee RMSE deg: calibrated {with_cal[HIP_KNEE].round(2)}, "
          f"nominal {nominal[HIP_KNEE].round(2)}")
    assert with_cal[HIP_KNEE].max() < GOAL_DEG
    assert nominal[HIP_KNEE].mean() > with_cal[HIP_KNEE].mean()


@pytest.mark.xfail(strict=True, reason=(
    "soft tissue at real amplitudes takes the chain EKF beyond the 2 deg goal: its "
    "accelerometer noise model (accel_std 0.2 m/s^2, white) assumes far less than a 10 Hz "
    "oscillation of several m/s^2 (issue 18 item 4: soft-tissue rejection)"))
@pytest.mark.slow
def test_chain_ekf_meets_the_goal_on_the_hard_walk(trial):
    """The whole hard walk, calibrated mountings, default settings: hip and knee within
    the 2 deg goal.
    """
    cal = _calibrated(trial, "hard")
    rmse = _rmse_deg(trial, cal, "hard")
    print(f"hard walk hip/knee RMSE deg: {rmse[HIP_KNEE].round(2)}")
    assert rmse[HIP_KNEE].max() < GOAL_DEG


def _wearable_rmse(tr, walk: str) -> float:
    """Hip/knee torque RMSE (N m/kg, both legs, 0.6 s trimmed at each end) of the wearable
    path on a walk: calibrated mountings, config/imu_walk.yaml's EKF with its RTS pass,
    plate-free torques with the default split, against the truth of the swayed kinematics.
    """
    from pathlib import Path

    from exo_io.config import load_config
    from exo_pipeline import wearable_torques as wt
    from exo_pipeline.sensor_inputs import ImuTrial, parse_sensors
    from exo_sim.walk import sample_trial

    b, st = tr["biped"], tr["walks"][walk]
    truth = np.array([s.tau for s in sample_trial(b, tr["swayed"], st.t)])
    steps = [(float(tk), {s: ImuReading(st.gyro[k, i], st.accel[k, i])
                          for i, s in enumerate(st.segments)}) for k, tk in enumerate(st.t)]
    root = Path(__file__).resolve().parents[2]
    raw = {**load_config(root / "config" / "imu_walk.yaml").sensors, "smoother": "rts"}
    ests, _ = ImuTrial(steps, parse_sensors(raw), _calibrated(tr, walk)).estimate(b)
    tau = wt.estimate_torques(b, ests, None, "vpp").tau
    keep = (st.t > 0.6) & (st.t < st.t[-1] - 0.6)
    return float(np.sqrt(np.mean((tau[keep][:, HIP_KNEE] - truth[keep][:, HIP_KNEE]) ** 2))
                 / 65.0)


TORQUE_GOAL = 0.08  # N m/kg at hip and knee: issue 8's goal for torques without plates


@pytest.mark.slow
def test_wearable_torques_without_soft_tissue(trial):
    """Mounting errors, misalignment and pelvis sway, calibrated mountings, IMUs through the
    EKF and RTS, no plates: hip/knee torques within issue 8's goal (as on the clean walk).
    """
    rmse = _wearable_rmse(trial, "no tissue")
    print(f"hard walk without soft tissue: plate-free hip/knee RMSE {rmse:.3f} N m/kg")
    assert rmse < TORQUE_GOAL


@pytest.mark.xfail(strict=True, reason=(
    "soft tissue: the accelerations it adds enter the base-row ground reaction, and the "
    "plate-free torques miss issue 8's goal (issue 18 item 4: soft-tissue rejection)"))
@pytest.mark.slow
def test_wearable_torques_on_the_hard_walk(trial):
    """The whole hard walk through the wearable path: hip/knee within issue 8's goal."""
    rmse = _wearable_rmse(trial, "hard")
    print(f"hard walk: plate-free hip/knee RMSE {rmse:.3f} N m/kg")
    assert rmse < TORQUE_GOAL
