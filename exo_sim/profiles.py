"""The minimum-jerk profile every synthetic motion uses (Flash and Hogan 1985)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

Arr = NDArray[np.float64]


def min_jerk(
    t: ArrayLike, t0: float, t1: float, a: ArrayLike, b: ArrayLike
) -> tuple[Arr, Arr, Arr]:
    """Minimum-jerk move from ``a`` to ``b`` over [t0, t1], held outside: value, rate and
    acceleration at the times ``t``. Scalar ``a``/``b`` give arrays shaped like ``t``;
    vectors (n,) give (len(t), n).
    """
    T = t1 - t0
    s = np.clip((np.asarray(t, dtype=float) - t0) / T, 0.0, 1.0)
    a = np.asarray(a, dtype=float)
    d = np.asarray(b, dtype=float) - a
    if d.ndim:
        s = s[..., None]
    x = a + d * (10 * s**3 - 15 * s**4 + 6 * s**5)
    xd = d * (30 * s**2 - 60 * s**3 + 30 * s**4) / T
    xdd = d * (60 * s - 180 * s**2 + 120 * s**3) / T**2
    return x, xd, xdd
