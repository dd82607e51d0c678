"""IMU measurement model: exact Jacobians, gravity at rest, mounting rotations."""

import numpy as np
import pytest

from exo_dynamics.anthropometry import make_subject
from exo_dynamics.model import build_biped
from exo_sensors.imu_model import (
    SEGMENT_JOINT,
    ImuModel,
    ImuModelError,
    Mount,
    coordinates_from_segments,
    default_mounts,
    ground_height,
    sagittal_inclination,
    sagittal_rate,
)


@pytest.fixture(scope="module")
def biped():
    return build_biped(make_subject(65.0, 1.78))


@pytest.fixture(scope="module")
def model(biped):
    return ImuModel(biped, default_mounts(biped, list(SEGMENT_JOINT)))


def _stack(p):
    return np.concatenate([p.gyro.ravel(), p.accel.ravel(), p.up.ravel()])


def test_jacobians_match_finite_differences(model):
    """Pinocchio's derivatives (plus the cross-product and gravity terms) give the exact
    Jacobians of gyro, specific force and up vector: central differences agree to 1e-8.
    """
    rng = np.random.default_rng(0)
    x = [rng.normal(size=9) * 0.5 for _ in range(3)]
    p = model.evaluate(*x, jacobians=True)
    zero = np.zeros((21, 9))
    analytic = [
        np.vstack([p.d_gyro[0].reshape(-1, 9), p.d_accel[0].reshape(-1, 9), p.d_up.reshape(-1, 9)]),
        np.vstack([p.d_gyro[1].reshape(-1, 9), p.d_accel[1].reshape(-1, 9), zero]),
        np.vstack([zero, p.d_accel[2].reshape(-1, 9), zero]),
    ]
    eps = 1e-6
    for k in range(3):
        num = np.empty((63, 9))
        for j in range(9):
            hi = [v.copy() for v in x]
            lo = [v.copy() for v in x]
            hi[k][j] += eps
            lo[k][j] -= eps
            num[:, j] = (_stack(model.evaluate(*hi)) - _stack(model.evaluate(*lo))) / (2 * eps)
        # difference round-off: a few ulp of |f| <= 10.4 over eps, 2.2e-16 * 10.4 / 1e-6 = 2e-9
        # each (the h^2 truncation is ~1e-12); was 1e-7
        assert np.abs(analytic[k] - num).max() < 1e-8


def test_standing_still_reads_gravity_up(biped, model):
    """At rest, upright: no rate, and the specific force is +9.81 m/s^2 along world up,
    expressed in each sensor's axes (lateral mounts: sensor z outward, so up is +-y).
    """
    p = model.measure(np.zeros(9), np.zeros(9), np.zeros(9))
    assert np.allclose(p.gyro, 0.0, rtol=0, atol=1e-12)  # round-off
    for i, seg in enumerate(model.segments):
        up_sensor = default_mounts(biped, [seg])[seg].rotation.T @ [0, 0, 9.81]
        assert np.allclose(p.accel[i], up_sensor, rtol=0, atol=1e-12)  # round-off


def test_sagittal_helpers_invert_the_model(biped, model):
    """Tilted still pose: inclination from the accelerometer and rate from the gyro recover
    each segment's absolute angle and rate; coordinates follow from segment differences.
    """
    q = np.array([0, 0, 0.05, 0.4, 0.6, 0.1, -0.2, 0.1, -0.05])
    qd = np.array([0, 0, 0.3, 1.0, -2.0, 0.5, -1.0, 1.5, 0.2])
    p = model.measure(q, qd, np.zeros(9))
    mounts = default_mounts(biped, list(SEGMENT_JOINT))
    # still (qd = 0): inclination is exact
    still = model.measure(q, np.zeros(9), np.zeros(9))
    angles = {
        s: sagittal_inclination(mounts[s], still.accel[i]) for i, s in enumerate(model.segments)
    }
    # exact: round-off
    assert np.allclose(coordinates_from_segments(angles)[2:], q[2:], rtol=0, atol=1e-12)
    rates = {s: sagittal_rate(mounts[s], p.gyro[i]) for i, s in enumerate(model.segments)}
    # exact: round-off
    assert np.allclose(coordinates_from_segments(rates)[2:], qd[2:], rtol=0, atol=1e-12)
    q[1] = ground_height(biped, q)
    assert ground_height(biped, q) == pytest.approx(q[1])


def test_mount_config_is_validated():
    assert Mount.from_config("thigh_r", {"position": [0, -0.08, -0.2], "rpy": [1.57, 0, 0]})
    with pytest.raises(ImuModelError, match="unknown IMU segment"):
        Mount.from_config("arm", {})
    with pytest.raises(ImuModelError, match="unknown keys"):
        Mount.from_config("pelvis", {"pos": [0, 0, 0]})
    with pytest.raises(ImuModelError, match="3 numbers"):
        Mount.from_config("pelvis", {"position": [0, 0]})
    m = Mount.from_config("foot_l", {"position": [0.06, 0.04, -0.03], "rpy": [-1.2, 0.1, 0.3]})
    again = Mount.from_config("foot_l", m.to_config())
    assert np.allclose(again.rotation, m.rotation, rtol=0, atol=1e-12)  # round-off
    assert np.allclose(again.position, m.position, rtol=0, atol=1e-12)  # round-off


def test_model_agrees_with_the_finite_difference_oracle(biped, model):
    """The synthetic IMUs (``imu_sim``: central differences of forward-kinematics poses, no
    use of this model) and the model's analytic readings on the clean 5 km/h walk agree to
    the differences' truncation error, which shrinks as h^2 (so it is truncation, not a
    modelling difference): h^2/12 |p''''| with |p''''| below 1e5 m/s^4 gives 1e-3 m/s^2 at
    h = 0.25 ms, and the same bound in rad/s for the gyro's log-map difference. A missing
    term in either (omega x v is up to several m/s^2 here) is far outside.
    """
    from exo_sim.gait_reference import normal_gait
    from exo_sim.imu import ImuNoise, simulate_imus
    from exo_sim.walk import treadmill_kinematics

    kin = treadmill_kinematics(biped, normal_gait(5.0, 1.78))
    mounts = default_mounts(biped, list(SEGMENT_JOINT))
    exact = ImuNoise(0.0, 0.0, 0.0, 0.0, 0.0)
    errs = []
    for h in (2.5e-4, 5e-4):
        st = simulate_imus(biped, kin, mounts, 2.0, 100.0, exact, step=h)
        q, qd, qdd = (kin.coordinates(st.t, d) for d in range(3))
        pred = [model.measure(q[k], qd[k], qdd[k]) for k in range(st.t.size)]
        gyro, accel = np.array([p.gyro for p in pred]), np.array([p.accel for p in pred])
        errs.append((np.abs(st.accel - accel).max(), np.abs(st.gyro - gyro).max()))
        quat = np.array([model.orientation(q[k]) for k in range(st.t.size)])
        same = np.abs(np.abs(np.sum(quat * st.orientation, axis=-1)) - 1.0)  # q and -q alike
        assert same.max() < 1e-12
    (a1, g1), (a2, g2) = errs
    assert a1 < 1e-3, errs
    assert g1 < 1e-3, errs
    assert 3.0 < a2 / a1 < 5.0, errs  # second order: the ratio is 4
    assert 3.0 < g2 / g1 < 5.0, errs
