"""Reference normal walking gait as smooth periodic functions with exact derivatives.

Method and sources: ``docs/methods.md`` (The reference gait of the synthetic walks).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from exo_core.errors import ConfigError

JOINTS = ("hip", "knee", "ankle")
CHANNELS = (*JOINTS, "pelvis_tilt")
SPEED_RANGE_KMH = (3.0, 7.0)
REFERENCE_STANCE = 0.62  # toe-off fraction of the key-point tables below (5 km/h)

# Walk ratio per metre of stature [m/(steps/min)/m]: 0.68 m / 111.2 steps/min / 1.728 m.
_WALK_RATIO_PER_HEIGHT = (1.36 / 2.0) / (2.0 * 1.26 / 1.36 * 60.0) / 1.728
_STANCE_SLOPE_PER_MPS = -0.035  # Kirtley et al. (1985)

# Key points (cycle fraction, degrees) at 5 km/h, toe off at REFERENCE_STANCE.
_HIP = (
    (0.00, 30.0), (0.10, 26.5), (0.20, 17.0), (0.30, 6.5), (0.40, -3.0), (0.52, -10.0),
    (0.62, 1.0), (0.72, 20.0), (0.85, 35.0), (0.93, 33.0),
)  # fmt: skip
_KNEE = (
    (0.00, 5.0), (0.05, 11.0), (0.15, 18.0), (0.25, 12.0), (0.40, 5.0), (0.50, 10.0),
    (0.62, 39.0), (0.72, 60.0), (0.80, 50.0), (0.90, 20.0), (0.97, 5.0),
)  # fmt: skip
_ANKLE = (
    (0.00, 0.0), (0.07, -5.0), (0.15, 1.0), (0.30, 6.0), (0.45, 10.0), (0.52, 6.0),
    (0.62, -18.0), (0.70, -8.0), (0.80, 0.0), (0.90, 1.0),
)  # fmt: skip
_KNEE_LR, _KNEE_SWING = 2, 7  # indices of the speed-dependent knee key points
_PELVIS_AMPLITUDE_DEG = 2.0
_PELVIS_POSTERIOR_PEAK = 0.15


def fourier_fit(fraction: ArrayLike, values: ArrayLike, n_harmonics: int) -> NDArray[np.float64]:
    """Least-squares Fourier series of period 1 through samples.

    Args:
        fraction: sample positions, shape (m,), any real values (period 1).
        values: samples, shape (m,) or (m, k).
        n_harmonics: number of harmonics N >= 0; needs m >= 2N + 1 distinct positions.

    Returns:
        Coefficients, shape (2N + 1,) or (2N + 1, k), ordered
        ``[a0, a1, b1, ..., aN, bN]`` for ``a0 + sum a_n cos(2 pi n f) + b_n sin(2 pi n f)``.
    """
    f = np.asarray(fraction, dtype=float).ravel()
    y = np.asarray(values, dtype=float)
    if y.shape[0] != f.size:
        raise ValueError(f"values has {y.shape[0]} rows, fraction has {f.size}")
    if n_harmonics < 0 or f.size < 2 * n_harmonics + 1:
        raise ValueError(f"{f.size} samples cannot determine {n_harmonics} harmonics")
    coeffs, *_ = np.linalg.lstsq(_basis(f, n_harmonics, 0), y, rcond=None)
    return coeffs


def fourier_eval(coeffs: ArrayLike, fraction: ArrayLike, deriv: int = 0) -> NDArray[np.float64]:
    """Evaluate a Fourier series (layout of :func:`fourier_fit`) or its derivative.

    Args:
        coeffs: shape (2N + 1,) or (2N + 1, k).
        fraction: evaluation points, shape (n,) (a scalar is treated as shape (1,)).
        deriv: order of the derivative with respect to the cycle fraction (>= 0).

    Returns:
        Shape (n,) or (n, k).
    """
    c = np.asarray(coeffs, dtype=float)
    if c.shape[0] % 2 != 1:
        raise ValueError(f"coefficient count {c.shape[0]} is not 2N + 1")
    if deriv < 0:
        raise ValueError("deriv must be >= 0")
    f = np.atleast_1d(np.asarray(fraction, dtype=float)).ravel()
    return _basis(f, (c.shape[0] - 1) // 2, deriv) @ c


def _basis(f: NDArray[np.float64], n_harmonics: int, deriv: int) -> NDArray[np.float64]:
    """Design matrix of d^deriv/df^deriv of [1, cos(wf), sin(wf), ...], w = 2 pi n."""
    out = np.empty((f.size, 2 * n_harmonics + 1))
    out[:, 0] = 1.0 if deriv == 0 else 0.0
    for n in range(1, n_harmonics + 1):
        w = 2.0 * np.pi * n
        # d^m/df^m cos(wf) = w^m cos(wf + m pi/2); same shift for sin.
        phase = w * f + deriv * np.pi / 2.0
        out[:, 2 * n - 1] = w**deriv * np.cos(phase)
        out[:, 2 * n] = w**deriv * np.sin(phase)
    return out


def periodic_spline(
    knots: ArrayLike, values: ArrayLike, fraction: ArrayLike
) -> NDArray[np.float64]:
    """C2 periodic (period 1) cubic-spline interpolant through knots, evaluated at ``fraction``.

    Args:
        knots: strictly increasing positions in [0, 1), shape (m,), m >= 3.
        values: values at the knots, shape (m,).
        fraction: evaluation points, shape (n,).
    """
    x = np.asarray(knots, dtype=float)
    y = np.asarray(values, dtype=float)
    m = x.size
    if m < 3 or y.shape != x.shape or np.any(np.diff(x) <= 0) or x[0] < 0 or x[-1] >= 1:
        raise ValueError("need >= 3 strictly increasing knots in [0, 1) with one value each")
    h = np.diff(np.append(x, x[0] + 1.0))  # h[i] = x[i+1] - x[i], cyclic
    slope = (np.roll(y, -1) - y) / h
    A = np.zeros((m, m))
    idx = np.arange(m)
    A[idx, idx] = 2.0 * (np.roll(h, 1) + h)
    A[idx, (idx - 1) % m] += np.roll(h, 1)
    A[idx, (idx + 1) % m] += h
    M = np.linalg.solve(A, 6.0 * (slope - np.roll(slope, 1)))  # second derivatives at knots
    q = np.mod(np.asarray(fraction, dtype=float).ravel() - x[0], 1.0) + x[0]
    i = np.clip(np.searchsorted(x, q, side="right") - 1, 0, m - 1)
    s = q - x[i]
    hi, Mi, Mj = h[i], M[i], M[(i + 1) % m]
    b = slope[i] - hi * (2.0 * Mi + Mj) / 6.0
    return y[i] + s * (b + s * (Mi / 2.0 + s * (Mj - Mi) / (6.0 * hi)))


@dataclass(frozen=True, eq=False)
class GaitPattern:
    """Periodic reference gait: Fourier coefficients plus temporal parameters.

    ``coeffs`` has shape (2N + 1, 4), columns hip, knee, ankle, pelvis_tilt (rad), layout of
    :func:`fourier_fit`, as functions of the right-leg cycle fraction. ``eq=False`` because the
    array field has no scalar equality; instances compare by identity.
    """

    speed: float  # m/s
    stride_time: float  # s (heel strike to next heel strike of the same foot)
    stance_fraction: float  # fraction of the cycle a foot is in stance
    coeffs: NDArray[np.float64]  # (2N + 1, 4): hip, knee, ankle, pelvis_tilt [rad]

    def __post_init__(self) -> None:
        c = np.array(self.coeffs, dtype=float)
        if c.ndim != 2 or c.shape[1] != len(CHANNELS) or c.shape[0] % 2 != 1:
            raise ValueError(f"coeffs must have shape (2N + 1, 4), got {c.shape}")
        if not (self.stride_time > 0 and 0 < self.stance_fraction < 1 and self.speed >= 0):
            raise ValueError("need stride_time > 0, 0 < stance_fraction < 1, speed >= 0")
        c.setflags(write=False)
        object.__setattr__(self, "coeffs", c)

    @property
    def n_harmonics(self) -> int:
        """Number of harmonics N."""
        return (self.coeffs.shape[0] - 1) // 2

    @property
    def stride_length(self) -> float:
        """Distance covered in one stride [m] = speed * stride_time."""
        return self.speed * self.stride_time

    @property
    def cadence(self) -> float:
        """Steps per minute (two steps per stride)."""
        return 120.0 / self.stride_time

    def cycle_fraction(self, t: ArrayLike, leg: str) -> NDArray[np.float64]:
        """Cycle fraction in [0, 1) of ``leg`` at times ``t`` [s].

        Right heel strike at t = 0; the left leg lags by half a cycle (left heel strike at
        t = stride_time / 2). ``leg``: "r"/"right" or "l"/"left".
        """
        return np.mod(self._phase(t, leg), 1.0)

    def in_stance(self, t: ArrayLike, leg: str) -> NDArray[np.bool_]:
        """True where ``leg`` is in stance (cycle fraction below stance_fraction)."""
        return self.cycle_fraction(t, leg) < self.stance_fraction

    def joint_angles(self, t: ArrayLike, leg: str, deriv: int = 0) -> NDArray[np.float64]:
        """Hip, knee, ankle angles of ``leg`` at times ``t``, shape (n, 3).

        ``deriv`` 0, 1, 2 gives rad, rad/s, rad/s^2 (any order >= 0 is exact).
        """
        f = self._phase(t, leg)
        return fourier_eval(self.coeffs[:, :3], f, deriv) / self.stride_time**deriv

    def pelvis_tilt(self, t: ArrayLike, deriv: int = 0) -> NDArray[np.float64]:
        """Pelvis tilt (+ posterior) at times ``t``, shape (n,); twice-per-stride periodic."""
        f = self._phase(t, "r")
        return fourier_eval(self.coeffs[:, 3], f, deriv) / self.stride_time**deriv

    def _phase(self, t: ArrayLike, leg: str) -> NDArray[np.float64]:
        key = leg.lower()
        if key in ("r", "right"):
            offset = 0.0
        elif key in ("l", "left"):
            offset = 0.5
        else:
            raise ValueError(f"leg must be 'r'/'right' or 'l'/'left', got {leg!r}")
        f = np.atleast_1d(np.asarray(t, dtype=float)).ravel() / self.stride_time - offset
        return np.mod(f, 1.0)


def stride_time_for(speed_kmh: float, height: float) -> float:
    """Stride time [s] from the constant walk ratio (see module docstring)."""
    v = speed_kmh / 3.6
    cadence = np.sqrt(60.0 * v / (_WALK_RATIO_PER_HEIGHT * height))  # steps/min
    return float(120.0 / cadence)


def stance_fraction_for(speed_kmh: float) -> float:
    """Stance fraction: Kirtley et al. (1985) slope, 0.62 at 5 km/h."""
    return REFERENCE_STANCE + _STANCE_SLOPE_PER_MPS * (speed_kmh - 5.0) / 3.6


def _warp(fraction: NDArray[np.float64], stance: float) -> NDArray[np.float64]:
    """Map reference key-point timing (toe off at 0.62) to toe off at ``stance``."""
    return np.where(
        fraction <= REFERENCE_STANCE,
        fraction * stance / REFERENCE_STANCE,
        stance + (fraction - REFERENCE_STANCE) * (1.0 - stance) / (1.0 - REFERENCE_STANCE),
    )


def key_points(speed_kmh: float = 5.0) -> dict[str, NDArray[np.float64]]:
    """Speed-adjusted key points per joint, each (m, 2): cycle fraction, angle [deg]."""
    stance = stance_fraction_for(speed_kmh)
    dv = speed_kmh - 5.0
    out = {}
    for name, table in zip(JOINTS, (_HIP, _KNEE, _ANKLE), strict=True):
        pts = np.array(table, dtype=float)
        pts[:, 0] = _warp(pts[:, 0], stance)
        if name == "knee":
            pts[_KNEE_LR, 1] += 1.0 * dv
            pts[_KNEE_SWING, 1] += 1.5 * dv
        out[name] = pts
    return out


def normal_gait(speed_kmh: float = 5.0, height: float = 1.78, n_harmonics: int = 6) -> GaitPattern:
    """Reference normal gait at ``speed_kmh`` (3-7 km/h) for a person of ``height`` [m].

    Key points -> periodic cubic spline -> least-squares Fourier fit with ``n_harmonics``
    harmonics (512 uniform samples). See the module docstring for sources and assumptions.
    """
    lo, hi = SPEED_RANGE_KMH
    if not lo <= speed_kmh <= hi:
        raise ConfigError(f"speed_kmh {speed_kmh} outside the modelled {lo}-{hi} km/h")
    if not 1.2 <= height <= 2.2:
        raise ConfigError(f"height {height} m is implausible")
    if not 2 <= n_harmonics <= 40:
        raise ConfigError("n_harmonics must be in 2..40")
    f = np.arange(512) / 512.0
    columns = []
    for name, pts in key_points(speed_kmh).items():
        y = periodic_spline(pts[:, 0], pts[:, 1], f)
        if name == "hip":
            y = y.mean() + (1.0 + 0.05 * (speed_kmh - 5.0)) * (y - y.mean())
        columns.append(np.deg2rad(y))
    coeffs = np.zeros((2 * n_harmonics + 1, len(CHANNELS)))
    coeffs[:, :3] = fourier_fit(f, np.column_stack(columns), n_harmonics)
    # A cos(4 pi (f - f0)) = A cos(4 pi f0) cos(4 pi f) + A sin(...) sin(...)
    amp, f0 = np.deg2rad(_PELVIS_AMPLITUDE_DEG), _PELVIS_POSTERIOR_PEAK
    coeffs[3, 3] = amp * np.cos(4.0 * np.pi * f0)
    coeffs[4, 3] = amp * np.sin(4.0 * np.pi * f0)
    return GaitPattern(
        speed=speed_kmh / 3.6,
        stride_time=stride_time_for(speed_kmh, height),
        stance_fraction=stance_fraction_for(speed_kmh),
        coeffs=coeffs,
    )
