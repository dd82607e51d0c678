"""The chain EKF's fast path against independent formulations.

- :class:`PlanarChain` (closed-form planar kinematics) against Pinocchio's kinematic
  derivatives in :meth:`ImuModel.evaluate` (an independent formulation of the same readings
  and Jacobians), at random states with large rates, on the 9- and 10-coordinate models.
  Tolerance 1e-10 (absolute; the values reach about 1e3): both are exact, they differ by
  rounding only (measured at most 4e-14).
- The whole filter on the closed form (body-axes rows, the body-y rows dropped since the
  model gives them no state dependence) against the filter on Pinocchio's sensor-axes rows
  (``kinematics="pinocchio"``), causal and smoothed, on a simulated walk: the same estimates
  to 1e-9 (rounding only; measured about 5e-10 on accelerations of 1e2 rad/s^2, 1e-12 on
  angles), the same windowed NIS to 1e-9 relative.
- The update against filterpy's ``ExtendedKalmanFilter.update`` at the same state.
- The RTS history spooled to a temporary file in small blocks gives the same smoothed
  estimates as one kept in memory.
"""

import numpy as np
import pinocchio as pin
import pytest
from filterpy.kalman import ExtendedKalmanFilter

from exo_dynamics.anthropometry import make_subject, with_trunk
from exo_dynamics.model import build_biped
from exo_msgs_py import topics
from exo_sensors.chain_ekf import ChainEKF, ChainSettings, InnovationMonitor
from exo_sensors.imu_model import ImuModel, ImuReading, default_mounts
from exo_sensors.planar_chain import PlanarChain
from exo_sim.gait_reference import normal_gait
from exo_sim.imu import simulate_imus
from exo_sim.walk import treadmill_kinematics

FEET = [f"{p}_{s}" for p in ("heel", "toe") for s in ("r", "l")]


def _model(lumbar: bool):
    subject = make_subject(65.0, 1.78)
    biped = build_biped(with_trunk(subject) if lumbar else subject)
    segs = [*topics.IMU_SEGMENTS, *(("torso",) if lumbar else ())]
    return biped, default_mounts(biped, segs)


@pytest.mark.parametrize("lumbar", [False, True])
def test_planar_chain_equals_pinocchio(lumbar):
    biped, mounts = _model(lumbar)
    imu = ImuModel(biped, mounts)
    feet = [biped.frame[f] for f in FEET]
    pc = PlanarChain.build(imu, biped.full_order, feet)
    assert pc is not None
    o, n = biped.full_order, len(biped.coordinates)
    rng = np.random.default_rng(3)
    for _ in range(20):
        q, v, a = rng.normal(size=(3, n)) * np.array([[0.5], [3.0], [30.0]])
        p = imu.evaluate(biped.to_pin(q), biped.to_pin(v), biped.to_pin(a), jacobians=True)
        r = pc.evaluate(q, v, a)
        pairs = [(r.gyro, p.gyro), (r.accel, p.accel), (r.up, p.up),
                 (np.zeros_like(r.dg_v), p.d_gyro[0][:, :, o]), (r.dg_v, p.d_gyro[1][:, :, o]),
                 (r.df_q, p.d_accel[0][:, :, o]), (r.df_v, p.d_accel[1][:, :, o]),
                 (r.df_a, p.d_accel[2][:, :, o]), (r.du_q, p.d_up[:, :, o])]
        for got, want in pairs:
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-10)
        pin.computeJointJacobians(imu.model, imu.data, biped.to_pin(q))
        pin.updateFramePlacements(imu.model, imu.data)
        z = [imu.data.oMf[f].translation[2] for f in feet]
        np.testing.assert_allclose(r.foot_z, z, rtol=0, atol=1e-12)
        for i, f in enumerate(feet):
            jac = pin.getFrameJacobian(imu.model, imu.data, f, pin.LOCAL_WORLD_ALIGNED)
            np.testing.assert_allclose(r.foot_jz[i], jac[2, o], rtol=0, atol=1e-12)


def test_a_rotated_joint_placement_is_not_planar():
    biped, mounts = _model(False)
    imu = ImuModel(biped, mounts)
    j = imu.model.getJointId("knee_r")
    place = imu.model.jointPlacements[j]
    imu.model.jointPlacements[j] = pin.SE3(pin.utils.rotate("x", 0.1), place.translation)
    assert PlanarChain.build(imu, biped.full_order, [biped.frame[f] for f in FEET]) is None


@pytest.fixture(scope="module")
def walk():
    biped, mounts = _model(False)
    kin = treadmill_kinematics(biped, normal_gait(5.0, 1.78))
    st = simulate_imus(biped, kin, mounts, 3.0, 200.0, rng=np.random.default_rng(2))
    steps = [(float(t), {s: ImuReading(st.gyro[k, i], st.accel[k, i])
                         for i, s in enumerate(st.segments)}) for k, t in enumerate(st.t)]
    return biped, mounts, steps


def _run(biped, mounts, steps, kinematics, block=None):
    f = ChainEKF(biped, mounts, ChainSettings(), kinematics=kinematics)
    f.keep_history = True
    if block is not None:  # a history spooled to its file every few steps
        f._hist_obj = type(f._hist)(f._nx, f._model, block)
    causal = [f.step(t, r) for t, r in steps]
    return f, causal, f.smooth()


def _states(ests):
    return np.array([np.concatenate([e.q, e.qd, e.qdd, e.var_q, e.var_qd, e.var_qdd])
                     for e in ests])


def test_closed_form_filter_equals_the_pinocchio_filter(walk):
    biped, mounts, steps = walk
    fast, causal, smooth = _run(biped, mounts, steps, "auto")
    ref, causal_ref, smooth_ref = _run(biped, mounts, steps, "pinocchio")
    assert fast._planar is not None
    assert ref._planar is None
    n = 3 * len(biped.coordinates)
    for got, want in ((causal, causal_ref), (smooth, smooth_ref)):
        a, b = _states(got), _states(want)
        np.testing.assert_allclose(a[:, :n], b[:, :n], rtol=0, atol=1e-9)
        np.testing.assert_allclose(a[:, n:], b[:, n:], rtol=1e-9, atol=0)
    nis, nis_ref = fast.health.nis, ref.health.nis
    assert list(nis) == list(nis_ref)
    np.testing.assert_allclose(list(nis.values()), list(nis_ref.values()), rtol=1e-9)


def test_history_on_disk_smooths_as_in_memory(walk):
    biped, mounts, steps = walk
    f, _, smooth = _run(biped, mounts, steps, "auto", block=16)
    assert f._hist._file is not None
    assert f._hist._buf.shape[0] == 16  # bounded in memory
    _, _, smooth_mem = _run(biped, mounts, steps, "auto")
    np.testing.assert_allclose(_states(smooth), _states(smooth_mem), rtol=1e-12, atol=1e-12)
    kept = list(f._hist)
    assert len(kept) == len(steps)
    assert [k[0] for k in kept] == [t for t, _ in steps]


def test_update_equals_filterpy(walk):
    biped, mounts, steps = walk
    f = ChainEKF(biped, mounts, ChainSettings())
    for t, r in steps[:50]:
        f.step(t, r)
    t, r = steps[50]
    fq = f._model(t - f._t)
    x0, p0 = fq[0] @ f.x, (fq[0] @ f.P) @ fq[0].T + fq[1]
    f.x, f.P = x0.copy(), p0.copy()
    z, h, jac, lay = f._measure(f.x, r)
    f._update(z, h, jac, lay)
    ekf = ExtendedKalmanFilter(dim_x=len(x0), dim_z=len(z))
    ekf.x, ekf.P = x0.copy(), p0.copy()
    ekf.update(z, lambda _x: jac, lambda _x: h, R=np.diag(lay.r))
    np.testing.assert_allclose(f.x, ekf.x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(f.P, ekf.P, rtol=0, atol=1e-12 * np.abs(p0).max())


def test_monitor_means_equal_a_direct_computation():
    """Windowed means with gaps, dropouts and a clear, against the definition."""
    rng = np.random.default_rng(5)
    mon = InnovationMonitor(0.05, gap=0.012, bound=2.0)
    log: list[tuple[float, str, float]] = []
    names = ["a", "b", "c"]
    t = 0.0
    for k in range(400):
        t += 0.005 if k % 97 else 0.03  # now and then a gap
        if k == 250:
            mon.clear(t)
            log = [(tv, s, v) for tv, s, v in log if tv >= t]
        for s in names:
            if rng.random() < 0.85:
                v = float(rng.exponential(1.0))
                mon.add(t, s, v)
                log.append((t, s, v))
        got = mon.means(t)
        for s in got:
            mine = [(tv, v) for tv, ss, v in log if ss == s]
            vals = [v for tv, v in mine if tv > t - 0.05]
            runs = [tv for i, (tv, _) in enumerate(mine) if i == 0 or tv - mine[i - 1][0] > 0.012]
            full = vals and t - runs[-1] >= 0.05 - 1e-9 and t - mine[-1][0] <= 0.012
            want = float(np.mean(vals)) if full else float("nan")
            np.testing.assert_allclose(got[s], want, rtol=1e-12)
        means = np.array(list(got.values()))
        assert mon.exceeds(t) == bool(np.any(means > 2.0))
