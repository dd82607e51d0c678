"""Chain EKF, accelerometer-only EKF and complementary baseline on a simulated walk.

Trial: 65 kg / 1.78 m, 5 km/h treadmill, 7 IMUs at 200 Hz, 5 s; noise (exo_sim.imu
defaults): gyro 0.01 rad/s white + 0.005 rad/s bias std per axis, accelerometer 0.05 m/s^2
white + 0.05 m/s^2 bias std; readings from finite differences of the sensor poses, not from
the filters' measurement model. RMSE after a 1 s warm-up. Bounds (chain EKF): rates and
accelerations no worse than the RMS of the std the filter's posterior claims; angles by the
offset an accelerometer bias leaves (see ``bias_offset``) with the posterior std, under the
issue's goal (2 deg at hip and knee). Measured (seed 1): angles 0.1-0.5 deg, rates
0.5-0.6 deg/s (claimed 1.0-1.1), accelerations 39-89 deg/s^2 (claimed 88-196).
"""

import numpy as np
import pytest

from exo_dynamics.anthropometry import make_subject
from exo_dynamics.model import build_biped
from exo_msgs_py import topics
from exo_sensors.accel_only import AccelOnlyEKF
from exo_sensors.chain_ekf import ChainEKF, ChainFilterError, ChainSettings
from exo_sensors.complementary import ComplementaryFilter
from exo_sensors.imu_model import ImuReading, default_mounts
from exo_sim.gait_reference import normal_gait
from exo_sim.imu import ImuNoise, ImuSimError, simulate_imus
from exo_sim.walk import treadmill_kinematics

HIP, KNEE, ANKLE = [3, 6], [4, 7], [5, 8]


@pytest.fixture(scope="module")
def walk():
    biped = build_biped(make_subject(65.0, 1.78))
    kin = treadmill_kinematics(biped, normal_gait(5.0, 1.78))
    mounts = default_mounts(biped, topics.IMU_SEGMENTS)
    streams = simulate_imus(biped, kin, mounts, 5.0, 200.0, rng=np.random.default_rng(1))
    return biped, kin, mounts, streams


def _run(est, st, gyro=True):
    out = []
    for k, t in enumerate(st.t):
        rd = {
            s: ImuReading(st.gyro[k, i] if gyro else None, st.accel[k, i])
            for i, s in enumerate(st.segments)
        }
        out.append(est.step(float(t), rd))
    return out


def bias_offset() -> float:
    """3 sd (deg) of a joint angle's constant offset from the accelerometer biases the filter
    does not estimate: a bias b across gravity tilts a segment's sensed vertical by b / g, a
    joint angle is the difference of two segments' tilts (sqrt 2). The gyro bias's offset
    (the accelerometers pull it back) is not included: not derived.
    """
    return float(np.rad2deg(3 * np.sqrt(2) * ImuNoise().accel_bias_std / 9.81))


def _claimed(ests, st, deriv):
    """RMS over the compared steps of the std the filter claims, deg (/s, /s^2)."""
    sel = st.t >= 1.0
    var = np.array([getattr(e, ("var_q", "var_qd", "var_qdd")[deriv]) for e in ests])[sel]
    return np.rad2deg(np.sqrt(var.mean(axis=0)))


def _rmse(ests, kin, st, deriv):
    sel = st.t >= 1.0
    field = ("q", "qd", "qdd")[deriv]
    est = np.array([getattr(e, field) for e in ests])[sel]
    return np.rad2deg(np.sqrt(np.mean((est - kin.coordinates(st.t[sel], deriv)) ** 2, axis=0)))


@pytest.fixture(scope="module")
def ekf_run(walk):
    biped, _kin, mounts, st = walk
    return _run(ChainEKF(biped, mounts, ChainSettings()), st)


@pytest.mark.slow
def test_chain_ekf_meets_the_goal(walk, ekf_run):
    """Joint angles within the bias offset and the claimed std (about 1.25 deg, under the
    goal of 2 deg at hip/knee); velocities and accelerations within the std the filter
    claims for them (were 2 deg/s and 250 deg/s^2, not derived).
    """
    _, kin, _, st = walk
    q, qd, qdd = (_rmse(ekf_run, kin, st, d) for d in range(3))
    cq, cqd, cqdd = (_claimed(ekf_run, st, d) for d in range(3))
    print(f"\nchain EKF RMSE / claimed std, hip knee ankle r l: angles {np.round(q[3:], 2)} / "
          f"{np.round(cq[3:], 2)} deg (+ bias {bias_offset():.2f}), rates {np.round(qd[3:], 2)}"
          f" / {np.round(cqd[3:], 2)} deg/s, accelerations {np.round(qdd[3:], 0)} / "
          f"{np.round(cqdd[3:], 0)} deg/s^2")
    j = HIP + KNEE + ANKLE
    assert np.all(q[j] <= np.sqrt(bias_offset() ** 2 + cq[j] ** 2)), q
    assert np.sqrt(bias_offset() ** 2 + cq[HIP + KNEE].max() ** 2) < 2.0  # the goal, met
    assert np.all(qd[j] <= cqd[j]), qd
    assert np.all(qdd[HIP + KNEE] <= cqdd[HIP + KNEE]), qdd
    assert np.all(ekf_run[-1].var_q > 0)
    assert np.all(np.isfinite(ekf_run[-1].var_qdd))


def test_chain_ekf_beats_the_complementary_baseline(walk, ekf_run):
    """On the same data the per-segment complementary filter is contaminated by the linear
    acceleration the chain model predicts: its angle RMSE is at least 4x the EKF's.
    """
    biped, kin, mounts, st = walk
    base = _run(ComplementaryFilter(biped, mounts), st)
    q_ekf, q_cf = _rmse(ekf_run, kin, st, 0), _rmse(base, kin, st, 0)
    assert q_cf[HIP + KNEE].mean() > 4 * q_ekf[HIP + KNEE].mean(), (q_cf, q_ekf)


def test_accelerometer_only(walk):
    """Gravity direction plus chain model, no gyro: hip and knee within 2.5 deg, ankle
    within 4 deg; velocities within 25 deg/s at hip and knee. Regression guards
    (docs/testing.md): measured on two seeds 0.3-2.0 deg, ankle 1.1-1.9 deg, 1.6-18 deg/s
    (3086b96); the bias offset and the claimed std (0.6-1.1 deg, 5.7-12.6 deg/s) do not
    cover them (the rate is only seen through the chain model), so nothing is derived.
    """
    biped, kin, mounts, st = walk
    ests = _run(AccelOnlyEKF(biped, mounts), st, gyro=False)
    q, qd = _rmse(ests, kin, st, 0), _rmse(ests, kin, st, 1)
    assert q[HIP + KNEE].max() < 2.5, q
    assert q[ANKLE].max() < 4.0, q
    assert qd[HIP + KNEE].max() < 25.0, qd


def test_input_is_checked(walk):
    biped, kin, mounts, _ = walk
    ekf = ChainEKF(biped, mounts, ChainSettings())
    r = ImuReading(np.zeros(3), np.array([0, 9.81, 0]))
    ekf.step(0.0, {"thigh_r": r})
    with pytest.raises(ChainFilterError, match="not after"):
        ekf.step(0.0, {"thigh_r": r})
    with pytest.raises(ChainFilterError, match="unmounted"):
        ChainEKF(biped, {"pelvis": mounts["pelvis"]}, ChainSettings()).step(0.0, {"foot_r": r})
    with pytest.raises(ChainFilterError, match="positive"):
        ChainSettings(gyro_std=0.0)
    with pytest.raises(ImuSimError, match="100-1000"):
        simulate_imus(biped, kin, mounts, 1.0, 50.0)


@pytest.mark.slow
def test_orientation_is_used_when_provided(walk):
    """AHRS orientation (1 deg noise) enters as the up vector in sensor axes: with it the
    EKF stays within 1.5 deg; with a wrong orientation it is pulled off, so it was used.
    """
    biped, kin, mounts, st = walk
    n = 600

    def run(quat):
        ekf = ChainEKF(biped, mounts, ChainSettings())
        out = []
        for k in range(n):
            rd = {
                s: ImuReading(st.gyro[k, i], st.accel[k, i], quat(k, i))
                for i, s in enumerate(st.segments)
            }
            out.append(ekf.step(float(st.t[k]), rd))
        sel = st.t[:n] >= 1.0
        est = np.array([e.q for e in out])[sel]
        return np.rad2deg(np.sqrt(np.mean((est - kin.coordinates(st.t[:n][sel])) ** 2, axis=0)))

    good = run(lambda k, i: st.orientation[k, i])
    tilted = run(lambda k, i: np.array([0.0, np.sin(0.1), 0.0, np.cos(0.1)]))  # 11 deg off
    # regression guard (docs/testing.md): 1.5 deg kept, not derived for this input (the
    # bias-offset bound of test_chain_ekf_meets_the_goal is for gyro + accelerometer only)
    assert good[HIP + KNEE].max() < 1.5, good
    assert tilted[HIP + KNEE].mean() > 2 * good[HIP + KNEE].mean()


def test_rts_pass_equals_filterpy_and_reduces_the_error(walk, ekf_run):
    """``ChainEKF.smooth`` against filterpy's ``rts_smoother`` run on the same kept steps (an
    independent implementation of the same recursion; 1e-9 relative), and smoothing lowers
    the velocity and acceleration errors of the causal filter at hip and knee (what the
    torques need). Angles are not asserted: their error here is mostly the constant offset
    left by the sensor biases, which a smoother cannot see (hips r/l 0.48/0.42 deg causal,
    0.52/0.55 smoothed; knees 0.20/0.41 -> 0.15/0.33).
    """
    from filterpy.kalman import KalmanFilter

    biped, kin, mounts, st = walk
    chain = ChainEKF(biped, mounts, ChainSettings())
    chain.keep_history = True
    causal = _run(chain, st)
    assert all(np.array_equal(a.q, b.q) for a, b in zip(causal, ekf_run, strict=True))
    smooth = chain.smooth()
    xs = np.array([h[1] for h in chain._hist])
    ps = np.array([h[2] for h in chain._hist])
    fs = [h[3] for h in chain._hist]
    qs = [h[4] for h in chain._hist]
    ref, ref_p, _, _ = KalmanFilter(dim_x=xs.shape[1], dim_z=1).rts_smoother(xs, ps, fs, qs)
    n = len(smooth[0].q)
    got = np.array([np.concatenate([e.q, e.qd, e.qdd]) for e in smooth])
    np.testing.assert_allclose(got, ref[:, : 3 * n], rtol=1e-9, atol=1e-9)
    var = np.array([e.var_q for e in smooth])
    np.testing.assert_allclose(var, ref_p[:, np.arange(n), np.arange(n)], rtol=1e-9, atol=1e-15)
    for d in (1, 2):
        before, after = _rmse(causal, kin, st, d), _rmse(smooth, kin, st, d)
        assert np.all(after[HIP + KNEE] < before[HIP + KNEE]), (d, before, after)


def test_divergence_bound_per_kind_of_tested_rows():
    """Each sensor is held to the bound of the rows it is tested on (hand-made window
    means): orientation rows to ``nis_bound``, accelerometer rows to ``accel_nis_bound``;
    the sensor reported is the one furthest above its own bound.
    """
    from exo_sensors.chain_ekf import ChainHealth

    nis = {"foot_r": 300.0, "shank_l": 120.0, "pelvis": float("nan")}
    h = ChainHealth(0.0, nis, 150.0, accel_tested=frozenset({"foot_r"}))
    assert not h.diverged  # 300 on accelerometer rows: infinite bound
    assert h.over is None
    h = ChainHealth(0.0, nis, 150.0, accel_tested=frozenset({"foot_r"}), accel_bound=250.0)
    assert h.over == "foot_r"
    h = ChainHealth(0.0, {**nis, "shank_l": 200.0}, 150.0, accel_tested=frozenset({"foot_r"}),
                    accel_bound=250.0)
    assert h.over == "shank_l"  # 200/150 = 1.33 above its bound, foot_r 300/250 = 1.2
    h = ChainHealth(0.0, nis, 150.0)  # both on orientation rows
    assert h.over == "foot_r"
    with pytest.raises(ChainFilterError):
        ChainSettings(accel_nis_bound=0.0)


def test_accelerometer_tested_sensors_use_their_own_bound(walk):
    """Without orientation readings every sensor is tested on its accelerometer rows: a
    vanishing ``nis_bound`` then triggers nothing (``accel_nis_bound`` infinite), and a
    vanishing ``accel_nis_bound`` re-initialises within the first full window (0.5 s).
    """
    biped, _kin, mounts, st = walk
    n = int(0.75 * 200)
    for accel_bound, fires in ((float("inf"), False), (1e-6, True)):
        ekf = ChainEKF(biped, mounts, ChainSettings(nis_bound=1e-6, accel_nis_bound=accel_bound))
        _run(ekf, type(st)(**{**vars(st), "t": st.t[:n]}))
        assert ekf.health.accel_tested == frozenset(st.segments)
        assert bool(ekf.reset_times) == fires
