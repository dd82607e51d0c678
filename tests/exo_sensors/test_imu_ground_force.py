"""exo_sensors.imu_ground_force: the total ground force from the segments' accelerometers.

Trial: the synthetic 5 km/h treadmill walk (65 kg, 1.78 m; ``exo_sim.walk``), 1.2 s at
100 Hz, seven IMUs at the default strap-on places. The readings are exact: second central
differences of the sensor origins (``exo_sim.imu.simulate_imus``, h = 0.25 ms), not the
estimator's measurement model. The truth is the simulator's own ground load (the sum of
both feet's forces of ``exo_sim.walk.sample_trial``), the balancing wrench of the
independent planar Newton-Euler formulation ``exo_sim.reference.whole_body``.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from exo_core.errors import ConfigError
from exo_dynamics import ground_reaction as gr
from exo_dynamics.anthropometry import make_subject
from exo_dynamics.model import Biped, build_biped
from exo_io.config import GrfSettings
from exo_pipeline import wearable_torques
from exo_sensors.imu_ground_force import ImuForceError, total_force
from exo_sensors.imu_model import SEGMENT_JOINT, ImuReading, default_mounts
from exo_sensors.joint_filter import Estimate
from exo_sim.gait_reference import normal_gait
from exo_sim.imu import ImuNoise, simulate_imus
from exo_sim.walk import sample_trial, treadmill_kinematics

# N: the finite-difference readings' error. The central difference's truncation error is
# h^2/12 x'''' (h = 0.25 ms, x'''' of a sensor point of a walk: under 1e4 m/s^4) and its
# round-off eps |x| / h^2 (about 4e-9 m/s^2): under 1e-4 m/s^2 per sensor, under 0.01 N
# for the 65 kg body. 0.02 N is 3e-5 of body weight.
TOL_N = 0.02


@cache
def walk() -> tuple:
    """(biped, mounts, readings per frame, q, qd, qdd, true total force (T, 3))."""
    b = build_biped(make_subject(65.0, 1.78))
    kin = treadmill_kinematics(b, normal_gait(5.0, 1.78))
    mounts = default_mounts(b, list(SEGMENT_JOINT))
    st = simulate_imus(b, kin, mounts, 1.2, 100.0, ImuNoise(0.0, 0.0, 0.0, 0.0, 0.0))
    smp = sample_trial(b, kin, st.t)
    truth = np.array([sum(ld.force for ld in s.loads.values()) for s in smp])
    readings = [{s: ImuReading(st.gyro[k, i], st.accel[k, i]) for i, s in enumerate(st.segments)}
                for k in range(st.t.size)]
    q, qd, qdd = (np.array([getattr(s, a) for s in smp]) for a in ("q", "qd", "qdd"))
    return b, mounts, readings, q, qd, qdd, truth


def test_ideal_accelerometers_give_the_true_ground_force() -> None:
    """Every segment from its sensor: Fx and Fz (and Fy = 0) equal the simulator's load."""
    b, mounts, readings, q, qd, qdd, truth = walk()
    res = total_force(b, mounts, q, qd, qdd, readings)
    assert res.measured == dict.fromkeys(SEGMENT_JOINT, 1.0)
    assert truth[:, 2].min() < 400.0 < 800.0 < truth[:, 2].max()  # a walk, not standing
    err = np.abs(res.force - truth).max(axis=0)
    print(f"\nmax |error| Fx {err[0]:.2e} Fy {err[1]:.2e} Fz {err[2]:.2e} N")
    assert np.all(err < TOL_N)


def test_segments_without_a_sample_take_the_model_kinematics() -> None:
    """Shanks without sensors and a foot sample missing half the time: those come from the
    model kinematics, which are exact here, so the total is still the truth.
    """
    b, mounts, readings, q, qd, qdd, truth = walk()
    some = {s: m for s, m in mounts.items() if not s.startswith("shank")}
    rds = [{s: r for s, r in rs.items() if not (s == "foot_r" and k % 2)}
           for k, rs in enumerate(readings)]
    res = total_force(b, some, q, qd, qdd, rds)
    assert "shank_r" not in res.measured
    # every other frame: half of them, to one frame of an odd count
    assert res.measured["foot_r"] == pytest.approx(0.5, abs=1.0 / len(readings) + 1e-12)
    assert np.all(np.abs(res.force - truth).max(axis=0) < TOL_N)


def test_doubly_differentiated_translation_does_not_enter() -> None:
    """An error in the estimated pelvis translation's acceleration (what double
    differentiation of positions gives) moves the dynamics' total force by M times it,
    and the accelerometers' not at all: the lever-arm terms use only rotations.
    """
    b, mounts, readings, q, qd, qdd, truth = walk()
    rng = np.random.default_rng(3)
    bad = qdd.copy()
    bad[:, :2] += rng.normal(0.0, 1.0, (len(qdd), 2))  # m/s^2 on pelvis_x, pelvis_z
    res = total_force(b, mounts, q, qd, bad, readings)
    assert np.all(np.abs(res.force - truth).max(axis=0) < TOL_N)
    dyn = np.array([gr.frame_wrench(b, q[k], qd[k], bad[k])[1][:2] for k in range(len(q))])
    mass = 65.0
    # expected M x 1 m/s^2 RMS; half of it: a discrimination threshold, not a bound
    assert np.sqrt(np.mean((dyn[:, 1] - truth[:, 2]) ** 2)) > 0.5 * mass


def test_inconsistent_lengths_are_an_error() -> None:
    """Readings and coordinates of different lengths: a one-line error."""
    b, mounts, readings, q, qd, qdd, _ = walk()
    with pytest.raises(ImuForceError, match="frames"):
        total_force(b, mounts, q, qd, qdd, readings[:-1])


def test_config_and_pipeline_errors() -> None:
    """An unknown source is a ConfigError; the accelerometers need IMU kinematics."""
    for bad in ("plates", "accelerometers"):
        with pytest.raises(ConfigError, match="total_force"):
            GrfSettings(total_force=bad)
    b: Biped = walk()[0]
    nine = np.zeros(9)
    ests = [Estimate(0.0, nine, nine, nine, nine, nine, nine)]
    with pytest.raises(ConfigError, match=r"kinematics\.source: imu"):
        wearable_torques.total_force_of(GrfSettings(total_force="accelerometers_vertical"), b,
                                        None, ests)
    assert wearable_torques.total_force_of(GrfSettings(), b, None, ests) is None


def test_split_uses_the_given_total_force() -> None:
    """``ground_reaction.estimate`` with ``total_force``: the wrench's force rows are the
    given ones (the moment stays the dynamics'), and the feet's loads add up to them.
    """
    b, _, _, q, qd, qdd, truth = walk()
    t = np.arange(len(q)) / 100.0
    iv = [gr.ContactInterval("foot_r", -np.inf, np.inf)]
    given = truth[:, [0, 2]] * 1.1
    res = gr.estimate(b, t[:5], q[:5], qd[:5], qdd[:5], iv, total_force=given[:5])
    assert np.allclose(res.wrench[:, :2], given[:5])
    dyn = gr.estimate(b, t[:5], q[:5], qd[:5], qdd[:5], iv)
    assert np.allclose(res.wrench[:, 2], dyn.wrench[:, 2])
    fz = [sum(ld.force[2] for ld in frame.values()) for frame in res.loads]
    assert np.allclose(fz, given[:5, 1])
    with pytest.raises(gr.GroundReactionError, match="total_force"):
        gr.estimate(b, t[:5], q[:5], qd[:5], qdd[:5], iv, total_force=given[:4])
