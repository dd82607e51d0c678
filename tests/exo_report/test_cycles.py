"""Gait-cycle normalisation against a hand-made signal whose cycles are known exactly."""

import itertools

import numpy as np

from exo_report.cycles import POINTS, cycles_of, normalise, toe_off_percent

STRIKES = np.array([0.30, 1.35, 2.30, 3.50, 4.60])  # uneven cycle lengths on purpose
AMPLITUDE = np.array([1.0, 2.0, 3.0, 4.0])  # one per cycle
DT = 0.005


def _signal(t: np.ndarray) -> np.ndarray:
    """a_k sin(2 pi p): p the fraction through cycle k; 0 outside the strikes."""
    x = np.zeros(t.shape)
    for k, (a, b) in enumerate(itertools.pairwise(STRIKES)):
        inside = (t >= a) & (t <= b)
        x[inside] = AMPLITUDE[k] * np.sin(2 * np.pi * (t[inside] - a) / (b - a))
    return x


def test_cycles_resample_to_the_known_shape_mean_and_sd():
    t = np.arange(0.0, 5.0, DT)
    cs = normalise(t, _signal(t), STRIKES[::-1])  # order of the strikes does not matter
    assert cs.n == 4
    assert cs.dropped == 0
    assert cs.curves.shape == (4, POINTS)
    p = np.linspace(0.0, 1.0, POINTS)
    shape = np.sin(2 * np.pi * p)
    # Linear interpolation of a_k sin over samples 5 ms apart in cycles of about 1 s: the
    # error is at most a_k (2 pi)^2 / 8 (dt / T)^2 = 4 * 4.93 * 2.8e-5 ~ 5.5e-4 (shortest
    # cycle 0.95 s, largest amplitude 4).
    tol = 4 * (2 * np.pi) ** 2 / 8 * (DT / 0.95) ** 2
    np.testing.assert_allclose(cs.curves, AMPLITUDE[:, None] * shape, atol=tol)
    np.testing.assert_allclose(cs.mean, 2.5 * shape, atol=tol)
    np.testing.assert_allclose(cs.sd, np.std(AMPLITUDE, ddof=1) * np.abs(shape), atol=2 * tol)


def test_cycles_with_a_gap_or_outside_the_samples_are_left_out():
    t = np.arange(1.0, 5.0, DT)  # starts after the first heel strike: cycle 1 incomplete
    x = _signal(t)
    x[(t > 2.9) & (t < 2.95)] = np.nan  # a gap inside cycle 3
    cs = normalise(t, x, STRIKES)
    assert cs.n == 2
    assert cs.dropped == 2
    np.testing.assert_allclose(cs.curves[:, 25], [2.0, 4.0], atol=1e-3)  # sin peak at 25 %
    empty = normalise(t, x, [1.5])
    assert empty.n == 0
    assert np.isnan(empty.mean).all()


def test_toe_off_share_and_cycle_list():
    assert cycles_of([2.0, 1.0, 1.0, 3.5]) == [(1.0, 2.0), (2.0, 3.5)]
    to = toe_off_percent(STRIKES, [0.1, 0.93, 1.98, 3.02, 4.26, 4.9])
    np.testing.assert_allclose(to, [60.0, 66.31578947, 60.0, 69.09090909], atol=1e-6)
