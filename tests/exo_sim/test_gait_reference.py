"""Tests of the Fourier reference gait (exo_sim.gait_reference)."""

from __future__ import annotations

import numpy as np
import pytest

from exo_sim.gait_reference import (
    GaitPattern,
    fourier_eval,
    fourier_fit,
    key_points,
    normal_gait,
    periodic_spline,
)

EPS = np.finfo(float).eps


def _deriv_bound(coeffs: np.ndarray, m: int) -> np.ndarray:
    """Upper bound of |d^m/df^m| of a Fourier series: sum_n (2 pi n)^m sqrt(a_n^2 + b_n^2)."""
    c = np.atleast_2d(np.asarray(coeffs).T).T
    n = np.arange(1, (c.shape[0] - 1) // 2 + 1)
    amp = np.hypot(c[1::2], c[2::2])
    bound = ((2 * np.pi * n) ** m) @ amp
    if m == 0:
        bound = bound + np.abs(c[0])
    return bound


def _peak(f: np.ndarray, y: np.ndarray, lo: float, hi: float, kind: str) -> tuple[float, float]:
    m = (f >= lo) & (f <= hi)
    i = np.argmax(y[m]) if kind == "max" else np.argmin(y[m])
    return float(f[m][i]), float(y[m][i])


# ---------------------------------------------------------------- Fourier helpers


def test_fourier_fit_interpolates_2n_plus_1_samples() -> None:
    rng = np.random.default_rng(0)
    n = 6
    f = np.arange(2 * n + 1) / (2 * n + 1)
    y = rng.normal(size=(f.size, 3))
    c = fourier_fit(f, y, n)
    assert c.shape == (2 * n + 1, 3)
    np.testing.assert_allclose(fourier_eval(c, f), y, atol=1e-12)


def test_fourier_fit_recovers_trig_polynomial_from_scattered_samples() -> None:
    rng = np.random.default_rng(1)
    true = rng.normal(size=9)  # 4 harmonics
    f = np.sort(rng.uniform(-1.0, 2.0, 200))
    c = fourier_fit(f, fourier_eval(true, f), 4)
    np.testing.assert_allclose(c, true, atol=1e-12)


def test_fourier_eval_known_derivatives() -> None:
    f = np.linspace(0, 1, 37)
    c = np.array([0.3, 0.0, 1.0, 2.0, 0.0])  # 0.3 + sin(2 pi f) + 2 cos(4 pi f)
    w1, w2 = 2 * np.pi, 4 * np.pi
    np.testing.assert_allclose(
        fourier_eval(c, f), 0.3 + np.sin(w1 * f) + 2 * np.cos(w2 * f), atol=1e-13
    )
    np.testing.assert_allclose(
        fourier_eval(c, f, 1), w1 * np.cos(w1 * f) - 2 * w2 * np.sin(w2 * f), atol=1e-12
    )
    np.testing.assert_allclose(
        fourier_eval(c, f, 2), -(w1**2) * np.sin(w1 * f) - 2 * w2**2 * np.cos(w2 * f), atol=1e-11
    )


def test_fourier_rejects_bad_input() -> None:
    with pytest.raises(ValueError):
        fourier_fit(np.arange(5) / 5, np.zeros(5), 3)  # 5 samples < 2*3+1
    with pytest.raises(ValueError):
        fourier_eval(np.zeros(4), [0.0])
    with pytest.raises(ValueError):
        fourier_eval(np.zeros(3), [0.0], deriv=-1)


def test_periodic_spline_interpolates_and_is_periodic() -> None:
    x = np.array([0.0, 0.1, 0.35, 0.5, 0.8])
    y = np.array([1.0, -2.0, 0.5, 3.0, 0.0])
    np.testing.assert_allclose(periodic_spline(x, y, x), y, atol=1e-12)
    np.testing.assert_allclose(periodic_spline(x, y, x + 1.0), y, atol=1e-12)
    # The periodic C2 spline is unique, so rotating the knots (moving the wrap point into the
    # interior) must give the same curve: checks the cyclic continuity conditions.
    shift = 0.27
    xs = np.mod(x + shift, 1.0)
    order = np.argsort(xs)
    f = np.linspace(0, 1, 101)
    np.testing.assert_allclose(
        periodic_spline(xs[order], y[order], f + shift), periodic_spline(x, y, f), atol=1e-12
    )


# ---------------------------------------------------------------- derivatives vs FD


@pytest.mark.parametrize("speed", [3.0, 5.0, 7.0])
@pytest.mark.parametrize("leg", ["r", "l"])
def test_joint_derivatives_match_central_differences(speed: float, leg: str) -> None:
    """Central differences of the same function, tolerance from their truncation error.

    D1 = (q(t+h) - q(t-h)) / 2h has error <= h^2/6 max|q'''| + eps max|q| / h;
    D2 = (q(t+h) - 2q(t) + q(t-h)) / h^2 has error <= h^2/12 max|q''''| + 4 eps max|q| / h^2.
    max|q^(m)| is bounded by sum (2 pi n / T)^m |c_n|. A safety factor 2 covers rounding
    in the evaluation itself.
    """
    g = normal_gait(speed)
    T = g.stride_time
    t = np.linspace(-0.3, 2.5, 301)
    c = g.coeffs[:, :3]
    B = [_deriv_bound(c, m) / T**m for m in range(5)]
    for h in (1e-3, 1e-4):
        d1 = (g.joint_angles(t + h, leg) - g.joint_angles(t - h, leg)) / (2 * h)
        d2 = (
            g.joint_angles(t + h, leg) - 2 * g.joint_angles(t, leg) + g.joint_angles(t - h, leg)
        ) / h**2
        tol1 = 2 * (h**2 / 6 * B[3] + 4 * EPS * B[0] / h)
        tol2 = 2 * (h**2 / 12 * B[4] + 16 * EPS * B[0] / h**2)
        assert np.all(np.abs(g.joint_angles(t, leg, 1) - d1) <= tol1)
        assert np.all(np.abs(g.joint_angles(t, leg, 2) - d2) <= tol2)
    # The tolerance is tight enough to catch a wrong chain-rule factor (e.g. missing 1/T).
    assert np.max(np.abs(g.joint_angles(t, leg, 1) * T - d1)) > 10 * tol1.max()


def test_pelvis_derivatives_match_central_differences() -> None:
    g = normal_gait(5.0)
    T, h = g.stride_time, 1e-4
    t = np.linspace(0, 2 * T, 200)
    B = [_deriv_bound(g.coeffs[:, 3], m)[0] / T**m for m in range(5)]
    d1 = (g.pelvis_tilt(t + h) - g.pelvis_tilt(t - h)) / (2 * h)
    d2 = (g.pelvis_tilt(t + h) - 2 * g.pelvis_tilt(t) + g.pelvis_tilt(t - h)) / h**2
    assert np.all(np.abs(g.pelvis_tilt(t, 1) - d1) <= 2 * (h**2 / 6 * B[3] + 4 * EPS * B[0] / h))
    assert np.all(
        np.abs(g.pelvis_tilt(t, 2) - d2) <= 2 * (h**2 / 12 * B[4] + 16 * EPS * B[0] / h**2)
    )


# ---------------------------------------------------------------- curve content


def test_fourier_curves_pass_near_key_points() -> None:
    """6 harmonics keep the spline through the key points within 1 deg at every key point."""
    g = normal_gait(5.0)
    for j, pts in enumerate(key_points(5.0).values()):
        q = np.rad2deg(g.joint_angles(pts[:, 0] * g.stride_time, "r")[:, j])
        np.testing.assert_allclose(q, pts[:, 1], atol=1.0)


# (joint column, window lo, hi, max/min, value range deg, timing range) from the sources'
# key points (Winter 2009; Kadaba et al. 1990; Perry & Burnfield 2010), 5 km/h.
FEATURES = {
    "hip peak extension": (0, 0.40, 0.70, "min", (-15, -5), (0.48, 0.58)),
    "hip peak flexion": (0, 0.70, 1.00, "max", (30, 40), (0.80, 0.92)),
    "knee loading peak": (1, 0.00, 0.30, "max", (12, 25), (0.10, 0.20)),
    "knee mid-stance min": (1, 0.25, 0.50, "min", (0, 10), (0.33, 0.47)),
    "knee swing peak": (1, 0.50, 0.95, "max", (55, 70), (0.68, 0.76)),
    "ankle loading PF": (2, 0.00, 0.20, "min", (-10, 0), (0.03, 0.12)),
    "ankle stance DF": (2, 0.20, 0.58, "max", (7, 15), (0.40, 0.52)),
    "ankle push-off PF": (2, 0.50, 0.80, "min", (-25, -12), (0.58, 0.68)),
}


@pytest.mark.parametrize("name", list(FEATURES))
def test_key_features_within_source_ranges(name: str) -> None:
    col, lo, hi, kind, (vmin, vmax), (tmin, tmax) = FEATURES[name]
    g = normal_gait(5.0)
    f = np.arange(4000) / 4000
    q = np.rad2deg(g.joint_angles(f * g.stride_time, "r")[:, col])
    at, val = _peak(f, q, lo, hi, kind)
    assert vmin <= val <= vmax, f"{name}: {val:.1f} deg"
    assert tmin <= at <= tmax, f"{name}: at {at:.3f}"


def test_heel_strike_values_and_swing_ankle() -> None:
    g = normal_gait(5.0)
    hip, knee, ankle = np.rad2deg(g.joint_angles([0.0], "r")[0])
    # heel-strike posture of the FEATURES sources: hip about 30 deg flexed, knee and ankle
    # near neutral (ranges: the sources' spread, not this generator's output)
    assert 25 <= hip <= 35
    assert 0 <= knee <= 10
    assert -5 <= ankle <= 5
    f = np.linspace(0.8, 1.0, 50)
    ankle_swing = np.rad2deg(g.joint_angles(f * g.stride_time, "r")[:, 2])
    assert np.all(np.abs(ankle_swing) < 5)  # sources: the swing ankle is held near neutral
    knee_all = np.rad2deg(g.joint_angles(np.linspace(0, g.stride_time, 500), "r")[:, 1])
    assert knee_all.min() > 0  # no hyperextension


def test_pelvis_tilt_twice_per_cycle_few_degrees() -> None:
    g = normal_gait(5.0)
    f = np.arange(1000) / 1000
    p = np.rad2deg(g.pelvis_tilt(f * g.stride_time))
    assert 2 <= np.ptp(p) <= 6  # sagittal pelvis tilt range of a few degrees (sources)
    assert abs(p.mean()) < 1e-9  # zero-mean by construction: round-off
    np.testing.assert_allclose(p[:500], p[500:], atol=1e-12)  # period = half a stride
    # the generator's key point at 15 % of the cycle; 0.01: a margin (not derived)
    assert _peak(f, p, 0.0, 0.5, "max")[0] == pytest.approx(0.15, abs=0.01)


# ---------------------------------------------------------------- temporal parameters


def test_stride_length_is_speed_times_stride_time_and_plausible() -> None:
    g = normal_gait(5.0, 1.78)
    assert g.speed == pytest.approx(5.0 / 3.6)
    assert g.stride_length == pytest.approx(g.speed * g.stride_time)
    assert 1.2 <= g.stride_length <= 1.6  # adult stride at 5 km/h (Perry & Burnfield: ~1.4 m)
    assert 0.95 <= g.stride_time <= 1.15  # ~105-125 steps/min at a normal pace
    assert g.cadence == pytest.approx(120 / g.stride_time)
    assert (
        normal_gait(5.0, 1.95).stride_length
        > g.stride_length
        > normal_gait(5.0, 1.60).stride_length
    )


def test_speed_dependence() -> None:
    gaits = [normal_gait(v) for v in (3.0, 5.0, 7.0)]
    T = [g.stride_time for g in gaits]
    assert T[0] > T[1] > T[2]
    for g, target in zip(gaits, (0.65, 0.62, 0.59), strict=True):
        # rounded shares; Kirtley et al. (1985)'s slope gives 0.639 / 0.601 (0.015: not derived)
        assert g.stance_fraction == pytest.approx(target, abs=0.015)
    assert gaits[1].stance_fraction == pytest.approx(0.62)
    f = np.arange(2000) / 2000
    q = [np.rad2deg(g.joint_angles(f * g.stride_time, "r")) for g in gaits]
    hip_rom = [np.ptp(x[:, 0]) for x in q]
    knee_peak = [x[:, 1].max() for x in q]
    ankle_rom = [np.ptp(x[:, 2]) for x in q]
    assert hip_rom[0] < hip_rom[1] < hip_rom[2]
    assert knee_peak[0] < knee_peak[1] < knee_peak[2]
    assert knee_peak[2] - knee_peak[0] < 10  # mild (a plausibility margin, not derived)
    assert max(ankle_rom) - min(ankle_rom) < 2  # ankle range ~unchanged
    for g, x in zip(gaits, q, strict=True):  # push-off PF tracks toe off
        at = f[np.argmin(np.where((f > 0.5) & (f < 0.8), x[:, 2], np.inf))]
        assert abs(at - g.stance_fraction) < 0.03  # FEATURES: push-off PF 0.58-0.68 vs TO 0.62


def test_speed_and_height_validated() -> None:
    with pytest.raises(ValueError):
        normal_gait(2.0)
    with pytest.raises(ValueError):
        normal_gait(8.0)
    with pytest.raises(ValueError):
        normal_gait(5.0, height=0.5)


# ---------------------------------------------------------------- legs, shapes


@pytest.mark.parametrize("deriv", [0, 1, 2])
def test_left_leg_is_right_leg_half_cycle_later(deriv: int) -> None:
    g = normal_gait(5.5)
    t = np.linspace(0, 3, 257)
    half = g.stride_time / 2
    np.testing.assert_allclose(
        g.joint_angles(t, "l", deriv), g.joint_angles(t - half, "r", deriv), atol=1e-9
    )
    np.testing.assert_allclose(
        g.joint_angles(t, "left", deriv), g.joint_angles(t, "l", deriv), atol=0
    )
    assert not np.allclose(g.joint_angles(t, "l", deriv), g.joint_angles(t, "r", deriv))


def test_cycle_fraction_and_stance() -> None:
    g = normal_gait(5.0)
    T = g.stride_time
    t = np.array([0.0, T / 4, T / 2, T, 1.5 * T])
    np.testing.assert_allclose(g.cycle_fraction(t, "r"), [0, 0.25, 0.5, 0, 0.5], atol=1e-12)
    np.testing.assert_allclose(g.cycle_fraction(t, "l"), [0.5, 0.75, 0, 0.5, 0], atol=1e-12)
    tt = np.linspace(0, 10 * T, 100001)[:-1]
    # sampling: 10,000 samples a stride, each contact boundary off by < 1e-4 of a stride
    assert g.in_stance(tt, "r").mean() == pytest.approx(g.stance_fraction, abs=2e-4)  # was 1e-3
    both = g.in_stance(tt, "r") & g.in_stance(tt, "l")
    assert both.mean() == pytest.approx(2 * g.stance_fraction - 1, abs=4e-4)  # double support


def test_periodic_and_shapes() -> None:
    g = normal_gait(4.0, n_harmonics=8)
    assert g.n_harmonics == 8
    assert g.coeffs.shape == (17, 4)
    t = np.linspace(0, 1, 11)
    q = g.joint_angles(t, "r")
    assert q.shape == (11, 3)
    assert g.pelvis_tilt(t).shape == (11,)
    assert g.joint_angles(0.2, "r").shape == (1, 3)
    np.testing.assert_allclose(g.joint_angles(t + 3 * g.stride_time, "r"), q, atol=1e-12)
    with pytest.raises(ValueError):
        g.joint_angles(t, "x")
    with pytest.raises(ValueError):
        g.coeffs[0, 0] = 1.0  # read-only
    with pytest.raises(ValueError):
        GaitPattern(speed=1.0, stride_time=1.0, stance_fraction=0.6, coeffs=np.zeros((4, 4)))
