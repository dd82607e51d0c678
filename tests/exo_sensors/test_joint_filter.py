"""Joint-state estimation: Kalman bank, RTS smoother, Butterworth."""

import numpy as np
import pytest

from exo_sensors.joint_filter import (
    FilterConfigError,
    FilterSettings,
    KalmanBank,
    butterworth_states,
)

FS = 100.0
T = np.arange(0, 6, 1 / FS)
W = 2 * np.pi * 1.0  # a 1 Hz gait-like sine
TRUE = 0.4 * np.sin(W * T)
TRUE_D = 0.4 * W * np.cos(W * T)
TRUE_DD = -0.4 * W**2 * np.sin(W * T)
NOISE = np.deg2rad(0.5)


def _run(z, settings, keep=False):
    bank = KalmanBank(("a",), settings, keep_history=keep)
    ests = [bank.step(t, np.array([v])) for t, v in zip(T, z, strict=True)]
    return bank, ests


def _rms(x):
    return float(np.sqrt(np.mean(np.square(x))))


def test_kalman_tracks_and_rts_improves_on_noisy_sine():
    z = TRUE + np.random.default_rng(3).normal(0, NOISE, T.size)
    s = FilterSettings(method="rts", noise_std=NOISE, jerk_psd=1000.0)
    bank, ests = _run(z, s, keep=True)
    sl = slice(100, -100)  # start-up transient and smoother edges excluded
    q = np.array([e.q[0] for e in ests])
    qdd = np.array([e.qdd[0] for e in ests])
    xs, var = bank.smooth()
    # Causal filter: position error below the raw noise; the smoother below the filter.
    assert _rms(q[sl] - TRUE[sl]) < NOISE
    assert _rms(xs[sl, 0, 0] - TRUE[sl]) < _rms(q[sl] - TRUE[sl])
    assert _rms(xs[sl, 0, 2] - TRUE_DD[sl]) < _rms(qdd[sl] - TRUE_DD[sl])
    assert _rms(xs[sl, 0, 1] - TRUE_D[sl]) < 0.1 * _rms(TRUE_D)
    # Consistency: normalized position errors of the smoother have unit-order spread
    # (0.3-3 allows for the white-jerk model not being the sine's true model).
    nees = (xs[sl, 0, 0] - TRUE[sl]) ** 2 / var[sl, 0, 0]
    assert 0.3 < float(np.mean(nees)) < 3.0


def test_missing_samples_predict_only_and_stamps_must_increase():
    bank = KalmanBank(("a", "b"), FilterSettings(method="kalman"))
    e0 = bank.step(0.0, np.array([0.1, np.nan]))
    assert e0.q[0] == 0.1
    assert np.isnan(e0.q[1])
    e1 = bank.step(0.01, np.array([np.nan, 0.2]))
    assert np.isfinite(e1.q).all()
    assert e1.var_q[0] > e0.var_q[0]  # predicted only: variance grows
    with pytest.raises(ValueError, match="not after"):
        bank.step(0.01, np.array([0.1, 0.2]))


def _noise_gains(cutoff_hz: float) -> list[float]:
    """Std of the filtered q, qd, qdd of unit white noise (a 600 s record): noise propagated."""
    t = np.arange(0, 600, 1 / FS)
    out = butterworth_states(t, np.random.default_rng(0).normal(0, 1, (t.size, 1)), cutoff_hz)
    return [float(np.std(x[500:-500, 0])) for x in out]


def test_butterworth_zero_lag_states():
    z = TRUE + np.random.default_rng(4).normal(0, NOISE, T.size)
    q, qd, qdd = butterworth_states(T, z[:, None], cutoff_hz=6.0)
    sl = slice(50, -50)
    # the noise's propagated std x 1.4: 4 sd of an RMS over ~60 independent samples (500 at
    # 12 Hz of bandwidth); the 1 Hz sine passes a 6 Hz filter almost unchanged
    gain = [1.4 * g * NOISE for g in _noise_gains(6.0)]
    assert _rms(q[sl, 0] - TRUE[sl]) < gain[0]  # 0.44 NOISE (was 0.5 NOISE)
    # Zero lag: the filtered sine is not shifted (cross-correlation peak at lag 0).
    lags = range(-5, 6)
    corr = [np.dot(np.roll(q[sl, 0], k), TRUE[sl]) for k in lags]
    assert list(lags)[int(np.argmax(corr))] == 0
    assert _rms(qd[sl, 0] - TRUE_D[sl]) < gain[1]  # 0.046 of the rate's RMS (was 0.1)
    # propagated: 1.4 x 2.1 = 3.0 rad/s^2, looser than 0.2 RMS (2.2): kept, not derived
    assert _rms(qdd[sl, 0] - TRUE_DD[sl]) < 0.2 * _rms(TRUE_DD)
    with pytest.raises(FilterConfigError, match="Nyquist"):
        butterworth_states(T, z[:, None], cutoff_hz=60.0)


def test_settings_are_validated():
    with pytest.raises(FilterConfigError, match="method"):
        FilterSettings(method="magic")
    with pytest.raises(FilterConfigError, match="jerk_psd"):
        FilterSettings(jerk_psd=-1.0)
    with pytest.raises(FilterConfigError, match="even"):
        FilterSettings(order=3)


def _per_coordinate_bank(t, z, settings, scales):
    """Reference: one filterpy KalmanFilter per coordinate (the bank's former form)."""
    from filterpy.common import Q_continuous_white_noise
    from filterpy.kalman import KalmanFilter

    n = z.shape[1]
    kfs = []
    for i in range(n):
        kf = KalmanFilter(dim_x=3, dim_z=1)
        kf.H = np.array([[1.0, 0.0, 0.0]])
        kf.R = np.array([[(settings.noise_std * scales[i]) ** 2]])
        kf.x = np.full((3, 1), np.nan)
        kfs.append(kf)
    out, hist = [], []
    for k, tk in enumerate(t):
        dt = 0.0 if k == 0 else tk - t[k - 1]
        row, step_hist = np.full((6, n), np.nan), []
        for i, kf in enumerate(kfs):
            f, q = np.eye(3), np.zeros((3, 3))
            if np.isnan(kf.x[0, 0]):
                if np.isfinite(z[k, i]):
                    kf.x = np.array([[z[k, i]], [0.0], [0.0]])
                    kf.P = np.diag([kf.R[0, 0], 1e2, 1e4]) * scales[i] ** 2
            else:
                f = np.array([[1.0, dt, 0.5 * dt * dt], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
                q = Q_continuous_white_noise(3, dt, settings.jerk_psd) * scales[i] ** 2
                kf.predict(F=f, Q=q)
                if np.isfinite(z[k, i]):
                    kf.update(np.array([[z[k, i]]]))
            if np.isfinite(kf.x[0, 0]):
                row[:3, i], row[3:, i] = kf.x[:, 0], np.diag(kf.P)
            step_hist.append((kf.x.copy(), kf.P.copy(), f, q))
        out.append(row)
        hist.append(step_hist)
    smoothed = np.full((len(t), n, 3), np.nan)
    smoothed_var = np.full((len(t), n, 3), np.nan)
    for i, kf in enumerate(kfs):
        xs = np.array([h[i][0] for h in hist])
        first = int(np.argmax(np.isfinite(xs[:, 0, 0])))
        xsm, psm, _, _ = kf.rts_smoother(
            xs[first:], *(np.array([h[i][j] for h in hist[first:]]) for j in (1, 2, 3))
        )
        smoothed[first:, i] = xsm[:, :, 0]
        smoothed_var[first:, i] = np.diagonal(psm, axis1=1, axis2=2)
    return np.array(out), (smoothed, smoothed_var)


def test_block_bank_equals_a_filter_per_coordinate():
    """Jittered stamps, coordinates starting late, gaps, one never measured: the bank's
    block-diagonal system gives the per-coordinate filters' numbers (to rounding).
    """
    rng = np.random.default_rng(1)
    t = 100.0 + np.cumsum(0.001 + rng.uniform(-2e-4, 2e-4, 300))
    z = np.sin(np.outer(t, np.arange(1, 6)) * 3) + rng.normal(0, 0.01, (300, 5))
    z[:20, 1] = np.nan
    z[100:130, 2] = np.nan
    z[rng.random(z.shape) < 0.05] = np.nan
    z[:, 4] = np.nan
    scales = np.array([0.1, 1.0, 1.0, 0.1, 1.0])
    settings = FilterSettings(method="rts", noise_std=0.0087)
    bank = KalmanBank(tuple("abcde"), settings, scales, keep_history=True)
    got = np.array(
        [
            np.vstack([e.q, e.qd, e.qdd, e.var_q, e.var_qd, e.var_qdd])
            for e in (bank.step(tk, zk) for tk, zk in zip(t, z, strict=True))
        ]
    )
    want, (want_smoothed, want_var) = _per_coordinate_bank(t, z, settings, scales)
    scale = np.nanmax(np.abs(want), axis=(0, 2), keepdims=True)
    assert np.array_equal(np.isnan(got), np.isnan(want))
    assert np.nanmax(np.abs(got - want) / scale) < 1e-12
    smoothed, var = bank.smooth()  # the bank's batched backward pass against filterpy's
    assert np.array_equal(np.isnan(smoothed), np.isnan(want_smoothed))
    assert np.nanmax(np.abs(smoothed - want_smoothed)) < 1e-12 * np.nanmax(np.abs(want_smoothed))
    want_var[np.isnan(want_smoothed)] = np.nan  # a never-started filter has no variance
    assert np.array_equal(np.isnan(var), np.isnan(want_var))
    # round-off of the same equations multiplied in another order: below cond(P_pred) x eps
    # (variances 1e-9 rad^2 to 1e4 rad^2/s^4 at a start: about 4e7 x 2.2e-16 = 1e-8)
    rel = np.abs(var - want_var) / np.nanmax(np.abs(want_var), axis=(0, 1))
    assert np.nanmax(rel) < 1e-9
