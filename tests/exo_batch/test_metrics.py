"""Gait-cycle normalisation and stance share against closed forms."""

from __future__ import annotations

import numpy as np

from exo_batch.metrics import CURVE_POINTS, cycle_curves, stance_fractions


def test_cycle_curves_recover_a_periodic_signal() -> None:
    # strides of changing length; y is sin over each stride's own phase
    hs = np.array([0.1, 1.1, 2.15, 3.1])
    t = np.arange(0.0, 3.5, 0.001)
    phase = np.interp(t, hs, np.arange(hs.size), left=np.nan, right=np.nan)
    y = np.sin(2 * np.pi * phase)
    c = cycle_curves(t, y, hs)
    assert c.shape == (3, CURVE_POINTS)
    # The stride ends lie on the 1 ms sample grid, so the only error is linear
    # interpolation's, h^2 / 8 * max|y''| = 1e-6 / 8 * (2 pi / 0.95 s)^2 = 5.5e-6.
    expected = np.sin(2 * np.pi * np.linspace(0.0, 1.0, CURVE_POINTS))
    np.testing.assert_allclose(c, np.tile(expected, (3, 1)), atol=6e-6)


def test_cycle_curves_leave_out_strides_with_gaps() -> None:
    hs = np.array([0.0, 1.0, 2.0])
    t = np.arange(0.0, 2.0, 0.01)
    y = np.ones_like(t)
    y[150] = np.nan
    assert cycle_curves(t, y, hs).shape == (1, CURVE_POINTS)


def test_stance_fractions() -> None:
    hs = np.array([0.0, 1.0, 2.2])
    to = np.array([-0.4, 0.6, 1.9, 2.5])
    np.testing.assert_allclose(stance_fractions(hs, to), [0.6, 0.9 / 1.2])
