"""A torso IMU drives the optional lumbar joint in the chain EKF (simulated walk).

Trial: the 7-IMU walk of test_imu_filters (65 kg / 1.78 m, 5 km/h, 200 Hz, 5 s, default
noise) on the model with a lumbar joint, the trunk swaying in flexion-extension at twice
the stride frequency (3 deg, the size of the trunk's sagittal oscillation in normal walking;
OpenSim's subject01: 11.6 deg peak to peak including a slow lean) about a 5 deg forward lean,
and an eighth sensor on the upper back. Readings come from finite differences of the sensor
poses, not from the filter's measurement model. RMSE after a 1 s warm-up.
"""

from dataclasses import dataclass

import numpy as np
import pytest

from exo_core.names import LUMBAR
from exo_dynamics.anthropometry import make_subject, with_trunk
from exo_dynamics.model import build_biped
from exo_msgs_py import topics
from exo_sensors.chain_ekf import ChainEKF, ChainSettings
from exo_sensors.imu_model import ImuModelError, ImuReading, default_mounts
from exo_sim.gait_reference import GaitPattern, normal_gait
from exo_sim.imu import ImuNoise, simulate_imus
from exo_sim.walk import TrialKinematics, treadmill_kinematics

LEGS = [3, 4, 5, 6, 7, 8]
LEAN, SWAY = np.deg2rad(-5.0), np.deg2rad(3.0)  # lumbar < 0: trunk forward (flexion)


@dataclass(frozen=True)
class TrunkWalk:
    """A synthetic walk with a lumbar coordinate appended (COORDINATES + lumbar)."""

    base: TrialKinematics

    @property
    def pattern(self) -> GaitPattern:
        return self.base.pattern

    def coordinates(self, t: np.ndarray, deriv: int = 0) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, dtype=float))
        w = 2 * 2 * np.pi / self.pattern.stride_time
        lum = SWAY * w**deriv * np.sin(w * t + deriv * np.pi / 2)
        if deriv == 0:
            lum = lum + LEAN
        return np.column_stack([self.base.coordinates(t, deriv), lum])


@pytest.fixture(scope="module")
def walk():
    biped = build_biped(with_trunk(make_subject(65.0, 1.78)))
    kin = TrunkWalk(treadmill_kinematics(biped, normal_gait(5.0, 1.78)))
    mounts = default_mounts(biped, (*topics.IMU_SEGMENTS, "torso"))
    streams = simulate_imus(biped, kin, mounts, 5.0, 200.0, rng=np.random.default_rng(1))
    return biped, kin, mounts, streams


def _rmse(biped, mounts, st, kin, segments, claimed=None):
    """Angle RMSE (deg) after 1 s; ``claimed``: a list to receive the RMS of the claimed std."""
    ekf = ChainEKF(biped, {s: mounts[s] for s in segments}, ChainSettings())
    idx = [st.segments.index(s) for s in segments]
    ests = [ekf.step(float(t), {s: ImuReading(st.gyro[k, i], st.accel[k, i])
                                for s, i in zip(segments, idx, strict=True)})
            for k, t in enumerate(st.t)]
    q = np.array([e.q for e in ests])
    sel = st.t >= 1.0
    if claimed is not None:
        var = np.array([e.var_q for e in ests])[sel]
        claimed.append(np.rad2deg(np.sqrt(var.mean(axis=0))))
    return np.rad2deg(np.sqrt(np.mean((q[sel] - kin.coordinates(st.t[sel])) ** 2, axis=0)))


@pytest.mark.slow
def test_torso_imu_tracks_the_lumbar_joint(walk):
    """With the torso sensor the lumbar angle is tracked within 2 deg (the issue's angle
    goal for hip and knee; measured 1.23 deg, the sway at twice the stride frequency is
    what the white-jerk model follows least) and the legs keep test_imu_filters' bound, the
    accelerometer-bias offset and the claimed std (about 1.25 deg; measured 0.45; the former
    1.5 deg kept as a regression guard); without it the lumbar joint is held near zero by
    the prior and misses the 5 deg lean (measured 5.3 deg; 3 deg: a discrimination
    threshold).
    """
    biped, kin, mounts, st = walk
    assert biped.coordinates[-1] == LUMBAR
    claimed: list[np.ndarray] = []
    with_torso = _rmse(biped, mounts, st, kin, list(mounts), claimed)
    bias = float(np.rad2deg(3 * np.sqrt(2) * ImuNoise().accel_bias_std / 9.81))
    without = _rmse(biped, mounts, st, kin, list(topics.IMU_SEGMENTS))
    print(f"\nlumbar RMSE {with_torso[9]:.2f} deg with the torso IMU, {without[9]:.2f} without;"
          f" legs {with_torso[LEGS].max():.2f} / {without[LEGS].max():.2f} deg")
    assert with_torso[9] < 2.0
    assert np.all(with_torso[LEGS] <= np.sqrt(bias**2 + claimed[0][LEGS] ** 2))
    assert with_torso[LEGS].max() < 1.5
    assert without[9] > 3.0


def test_torso_sensor_needs_the_lumbar_joint():
    welded = build_biped(make_subject(65.0, 1.78))
    with pytest.raises(ImuModelError, match="lumbar"):
        ChainEKF(welded, default_mounts(welded, ("pelvis", "torso")), ChainSettings())
