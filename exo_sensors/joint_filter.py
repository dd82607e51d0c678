"""Joint states (q, qd, qdd and variances) from measured angles.

Live and offline share :class:`KalmanBank`: a Kalman filter per coordinate (filterpy's
equations, run for all coordinates at once) with a constant-acceleration state and continuous
white-jerk process noise. Offline, its estimates may be refined by the Rauch-Tung-Striebel
smoother (same filters, run backwards) or replaced by a zero-lag Butterworth low-pass with
spline derivatives, as gait labs do (OpenSim's ID tool commonly low-passes coordinates at 6 Hz).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from exo_core.errors import ConfigError

METHODS = ("kalman", "rts", "butterworth")


class FilterConfigError(ConfigError):
    """Raised for invalid filter settings."""


@dataclass(frozen=True)
class FilterSettings:
    """Kinematic filter settings.

    ``jerk_psd``: spectral density of the white jerk (rad^2/s^5) driving each coordinate;
    ``noise_std``: measurement noise standard deviation (rad; metres for pelvis_x/z use the
    same number, scaled by ``translation_scale``); ``cutoff_hz``/``order``: Butterworth;
    ``max_gap``: a longer gap between kinematic stamps ends a filter segment.
    """

    method: str = "rts"
    jerk_psd: float = 1.0e3
    noise_std: float = 0.005
    translation_scale: float = 1.0
    cutoff_hz: float = 6.0
    order: int = 4
    max_gap: float = 0.25  # s; a longer gap between kinematic stamps starts a new segment

    def __post_init__(self) -> None:
        """Validate the settings."""
        if self.method not in METHODS:
            raise FilterConfigError(f"filter method {self.method!r}: choose one of {METHODS}")
        for name in ("jerk_psd", "noise_std", "translation_scale", "cutoff_hz", "max_gap"):
            val = getattr(self, name)
            if not np.isfinite(val) or val <= 0:
                raise FilterConfigError(f"filter {name} must be a positive number, got {val}")
        if self.order < 1 or self.order % 2:
            raise FilterConfigError("Butterworth order must be even (filtfilt doubles it)")


START_ACC_VAR = 1e4  # a coordinate's acceleration variance when its filter starts, rad^2/s^4


@dataclass(frozen=True)
class Estimate:
    """One frame's estimate; arrays in the bank's coordinate order."""

    t: float
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    var_q: np.ndarray
    var_qd: np.ndarray
    var_qdd: np.ndarray


# A coordinate's filter as one row of 10: the state x0, x1, x2, the covariance's upper
# triangle P00, P01, P02, P11, P12, P22, and the coordinate's process-noise scale (constant).
_TRI = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))
_OUT = np.array([0, 1, 2, 3, 6, 8])  # q, qd, qdd, var_q, var_qd, var_qdd
# The update: row[:9] -= K[A] * u[B] with u = (x0 - z, P00, P01, P02) and K = P[:, 0] / S.
_U = np.array([0, 3, 4, 5])
_A = np.array([0, 1, 2] + [i for i, _ in _TRI])
_B = np.array([0, 0, 0] + [1 + j for _, j in _TRI])


def _predict_basis() -> np.ndarray:
    """``B`` (6, 100) with ``powers(dt) @ B`` = the predict map ``M`` (10x10, row-major, so
    that ``row @ M.T`` is the predicted row: ``F x``, ``F P F^T + scale * Q`` and the scale
    again). Every entry is a polynomial in ``dt`` with exact binary coefficients; ``Q`` is
    the white-jerk noise.
    """
    # (out, in, power of dt, coefficient) of x' = F x and of F P F^T on the triangle.
    terms = [(0, 0, 0, 1.0), (0, 1, 1, 1.0), (0, 2, 2, 0.5), (1, 1, 0, 1.0), (1, 2, 1, 1.0)]
    terms += [(2, 2, 0, 1.0)]
    a, b, c, e, f, g = range(3, 9)
    terms += [(a, a, 0, 1.0), (a, b, 1, 2.0), (a, c, 2, 1.0), (a, e, 2, 1.0), (a, f, 3, 1.0)]
    terms += [(a, g, 4, 0.25), (b, b, 0, 1.0), (b, c, 1, 1.0), (b, e, 1, 1.0), (b, f, 2, 1.5)]
    terms += [(b, g, 3, 0.5), (c, c, 0, 1.0), (c, f, 1, 1.0), (c, g, 2, 0.5), (e, e, 0, 1.0)]
    terms += [(e, f, 1, 2.0), (e, g, 2, 1.0), (f, f, 0, 1.0), (f, g, 1, 1.0), (g, g, 0, 1.0)]
    # Q on the triangle, times the scale (column 9), which maps to itself.
    terms += [(a, 9, 5, 1 / 20), (b, 9, 4, 1 / 8), (c, 9, 3, 1 / 6), (e, 9, 3, 1 / 3)]
    terms += [(f, 9, 2, 0.5), (g, 9, 1, 1.0), (9, 9, 0, 1.0)]
    out = np.zeros((6, 100))
    for o, i, k, coef in terms:
        out[k, 10 * o + i] = coef
    return out


_PREDICT = _predict_basis()


def _predict_map(dt: float) -> np.ndarray:
    """The predict map ``M`` (10x10) over ``dt``: ``F`` is ``M[:3, :3]`` and the white-jerk
    ``Q`` (filterpy's ``Q_continuous_white_noise(3, dt, 1)``) is ``M[3:9, 9]`` on the triangle.
    """
    d2 = dt * dt
    d3 = d2 * dt
    return (np.array((1.0, dt, d2, d3, d3 * dt, d3 * d2)) @ _PREDICT).reshape(10, 10)


def _full(tri: np.ndarray) -> np.ndarray:
    """Symmetric 3x3 matrices (..., 3, 3) from their upper triangles (..., 6) in ``_TRI``
    order.
    """
    out = np.empty((*tri.shape[:-1], 3, 3))
    for c, (i, j) in enumerate(_TRI):
        out[..., i, j] = out[..., j, i] = tri[..., c]
    return out


@dataclass
class KalmanBank:
    """A constant-acceleration Kalman filter per coordinate; ``step`` is the live step.

    The coordinates are independent and each measures its position only, so the bank keeps
    each coordinate's filter as a row (state, covariance triangle) and runs all of them at
    once: filterpy's ``predict`` as one product with a 10x10 map built from powers of ``dt``,
    and its Joseph-form ``update`` with a scalar innovation, which for ``H = e0`` is
    ``P - P[:,0] P[0,:] / S`` on the triangle (about 15 array operations a step in all;
    ``tests/exo_sensors/test_joint_filter.py`` checks the numbers against one filterpy
    ``KalmanFilter`` per coordinate to 1e-12). Coordinates not yet started are left out; a
    missing measurement leaves its coordinate predicted only.
    """

    names: tuple[str, ...]
    settings: FilterSettings
    scales: np.ndarray | None = None  # per-coordinate noise scale (translations vs angles)
    keep_history: bool = False
    _t: float | None = field(init=False, default=None)
    _history: list[tuple[np.ndarray, float, np.ndarray]] = field(init=False, default_factory=list)

    def __post_init__(self) -> None:
        """Allocate the stacked rows (coordinates unstarted until their sample)."""
        n = len(self.names)
        self.scales = np.ones(n) if self.scales is None else np.asarray(self.scales, float)
        self._r = (self.settings.noise_std * self.scales) ** 2  # measurement variances
        self._s = np.full((n, 10), np.nan)
        self._q_scale = self.scales**2 * self.settings.jerk_psd
        self._s[:, 9] = self._q_scale
        self._started = np.zeros(n, bool)
        self._all_started = False

    def _start(self, z: np.ndarray, new: np.ndarray) -> None:
        """Start the coordinates ``new`` from their first sample (position, zero rates)."""
        sc2 = self.scales[new] ** 2  # type: ignore[index]
        rows = np.zeros((int(new.sum()), 10))
        rows[:, 0] = z[new]
        rows[:, 3], rows[:, 6], rows[:, 8] = self._r[new] * sc2, 1e2 * sc2, START_ACC_VAR * sc2
        rows[:, 9] = self._q_scale[new]
        self._s[new] = rows
        self._started |= new
        self._all_started = bool(self._started.all())

    @staticmethod
    def _update(s: np.ndarray, z: np.ndarray, r: np.ndarray) -> None:
        """Update rows ``s`` (m, 10) in place with position measurements ``z`` (m,) of
        variances ``r`` (m,): ``x += K y`` and ``P -= K P[0, :]``, ``K = P[:, 0] / S``.
        """
        u = s.take(_U, 1)  # x0, P00, P01, P02
        k = u[:, 1:] / (u[:, 1] + r)[:, None]  # gain P H^T S^-1
        u[:, 0] -= z  # -y
        s[:, :9] -= k.take(_A, 1) * u.take(_B, 1)

    def step(self, t: float, z: np.ndarray) -> Estimate:
        """Advance to time ``t`` (s, strictly increasing) and fuse measurement ``z`` (NaN =
        missing for that coordinate; the filter then only predicts).
        """
        if self._t is not None and not t > self._t:
            raise ValueError(f"stamp {t} is not after the previous one {self._t}")
        dt = 0.0 if self._t is None else t - self._t
        self._t = t
        z = np.asarray(z, float)
        finite = np.isfinite(z)
        n_finite = np.count_nonzero(finite)
        m = _predict_map(dt).T
        if self._all_started:
            s = self._s = self._s @ m
            if n_finite == len(z):
                self._update(s, z, self._r)
            elif n_finite:
                self._update_some(finite, z)
            run = self._started
        else:
            run = self._started.copy()  # predicted (and updated) this step
            if run.any():
                self._s[run] = self._s[run] @ m
                if (upd := run & finite).any():
                    self._update_some(upd, z)
            self._start(z, ~run & finite)
        if self.keep_history:
            self._history.append((self._s.copy(), dt, run.copy()))
        out = self._s.T.take(_OUT, 0)
        if not self._all_started:
            out[:, ~self._started] = np.nan
        return Estimate(t, out[0], out[1], out[2], out[3], out[4], out[5])

    def _update_some(self, sel: np.ndarray, z: np.ndarray) -> None:
        """Update the coordinates ``sel`` only."""
        s = self._s[sel]
        self._update(s, z[sel], self._r[sel])
        self._s[sel] = s

    def smooth(self) -> tuple[np.ndarray, np.ndarray]:
        """RTS smoothing of the kept history: (states (T, n, 3), variances (T, n, 3))."""
        if not self.keep_history:
            raise RuntimeError("KalmanBank was created with keep_history=False")
        rows = np.stack([h[0] for h in self._history])  # (T, n, 10)
        n_t, n = rows.shape[:2]
        xs = rows[:, :, :3, None]
        ps = _full(rows[:, :, 3:9])
        eye, zero = np.eye(3), np.zeros((3, 3))
        fs = np.empty((n_t, n, 3, 3))
        qs = np.empty((n_t, n, 3, 3))
        for k, (_, dt, run) in enumerate(self._history):
            m = _predict_map(dt)  # the step's own F and Q
            fs[k] = np.where(run[:, None, None], m[:3, :3], eye)
            qs[k] = np.where(run[:, None, None], _full(m[3:9, 9]), zero)
        qs *= self._q_scale[:, None, None]
        valid = np.isfinite(xs[:, :, 0, 0])  # (T, n): a coordinate is valid from its start
        xs = np.where(valid[:, :, None, None], xs, 0.0)
        ps = np.where(valid[:, :, None, None], ps, eye)
        x_sm, p_sm = rts_backward(xs, ps, fs, qs)
        x_out = np.where(valid[:, :, None], x_sm[..., 0], np.nan)
        v_out = np.where(valid[:, :, None], np.diagonal(p_sm, axis1=2, axis2=3), np.nan)
        return x_out, v_out


def rts_backward(xs: np.ndarray, ps: np.ndarray, fs: np.ndarray, qs: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
    """The Rauch-Tung-Striebel backward pass (filterpy's ``rts_smoother``) for independent
    filters at once: ``xs`` (T, n, 3, 1) and ``ps`` (T, n, 3, 3) the filtered states and
    covariances, ``fs``/``qs`` (T, n, 3, 3) the transition and process noise that predict
    step k from k - 1. Returns the smoothed states and covariances.
    """
    x, p = xs.copy(), ps.copy()
    for k in range(xs.shape[0] - 2, -1, -1):
        f, ft = fs[k + 1], np.swapaxes(fs[k + 1], 1, 2)
        pp = f @ p[k] @ ft + qs[k + 1]
        gain = p[k] @ ft @ np.linalg.inv(pp)
        x[k] += gain @ (x[k + 1] - f @ x[k])
        p[k] += gain @ (p[k + 1] - pp) @ np.swapaxes(gain, 1, 2)
    return x, p


def steady_acc_variance(bank_factory: object, dt: float, steps: int = 20000) -> np.ndarray:
    """The steady-state acceleration variance per coordinate of a fresh bank
    (``bank_factory()``) measured every ``dt`` s: the Riccati recursion run to convergence.
    """
    bank = bank_factory()  # type: ignore[operator]
    z = np.zeros(len(bank.names))
    prev = None
    for k in range(steps):
        v = bank.step(k * dt, z).var_qdd
        if prev is not None and np.all(np.abs(v - prev) <= 1e-12 * np.abs(v)):
            break
        prev = v
    return v


def zero_lag_lowpass(t: np.ndarray, z: np.ndarray, cutoff_hz: float, order: int = 4) -> np.ndarray:
    """Butterworth low-pass of samples ``z`` (T, n) at times ``t`` run forward and backward
    (``order`` is the two-pass order: each pass is half of it); gaps (NaN) are linearly
    bridged first, a column with fewer than two samples stays NaN.
    """
    dt = float(np.median(np.diff(t)))
    fs = 1.0 / dt
    if cutoff_hz >= fs / 2:
        raise FilterConfigError(f"cut-off {cutoff_hz} Hz is above Nyquist ({fs / 2:.1f} Hz)")
    from scipy.signal import butter, filtfilt  # lazy: scipy.signal is slow to import

    b, a = butter(order // 2, cutoff_hz / (fs / 2))
    zf = np.empty_like(z)
    for j in range(z.shape[1]):
        col = z[:, j]
        ok = np.isfinite(col)
        if ok.sum() < 2:
            zf[:, j] = np.nan
            continue
        filled = np.interp(t, t[ok], col[ok])
        padlen = min(3 * max(len(a), len(b)) * 10, len(t) - 1)
        zf[:, j] = filtfilt(b, a, filled, padlen=padlen, padtype="odd")
    return zf


def butterworth_states(
    t: np.ndarray,
    z: np.ndarray,
    cutoff_hz: float,
    order: int = 4,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Zero-lag low-pass of samples ``z`` (T, n) at times ``t`` (:func:`zero_lag_lowpass`),
    then q, qd, qdd from a quintic interpolating spline of the filtered signal. ``order`` 4
    is Winter's zero-lag 4th-order filter; OpenSim's ID tool (a 3rd-order IIR run both ways)
    corresponds to 6.
    """
    zf = zero_lag_lowpass(t, z, cutoff_hz, order)
    good = np.all(np.isfinite(zf), axis=0)
    q, qd, qdd = (np.full_like(zf, np.nan) for _ in range(3))
    if good.any() and len(t) > 5:
        from scipy.interpolate import make_interp_spline  # lazy, as scipy.signal above

        spline = make_interp_spline(t, zf[:, good], k=5)
        q[:, good] = spline(t)
        qd[:, good] = spline(t, 1)
        qdd[:, good] = spline(t, 2)
    return q, qd, qdd
