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
from filterpy.kalman import KalmanFilter
from scipy.interpolate import make_interp_spline
from scipy.signal import butter, filtfilt

METHODS = ("kalman", "rts", "butterworth")


class FilterConfigError(ValueError):
    """Raised for invalid filter settings."""


@dataclass(frozen=True)
class FilterSettings:
    """Kinematic filter settings.

    ``jerk_psd``: spectral density of the white jerk (rad^2/s^5) driving each coordinate;
    ``noise_std``: measurement noise standard deviation (rad; metres for pelvis_x/z use the
    same number, scaled by ``translation_scale``); ``cutoff_hz``/``order``: Butterworth.
    """

    method: str = "rts"
    jerk_psd: float = 1.0e3
    noise_std: float = 0.005
    translation_scale: float = 1.0
    cutoff_hz: float = 6.0
    order: int = 4

    def __post_init__(self) -> None:
        """Validate the settings."""
        if self.method not in METHODS:
            raise FilterConfigError(f"filter method {self.method!r}: choose one of {METHODS}")
        for name in ("jerk_psd", "noise_std", "translation_scale", "cutoff_hz"):
            val = getattr(self, name)
            if not np.isfinite(val) or val <= 0:
                raise FilterConfigError(f"filter {name} must be a positive number, got {val}")
        if self.order < 1 or self.order % 2:
            raise FilterConfigError("Butterworth order must be even (filtfilt doubles it)")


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


_Q_COEF = np.array([[1 / 20, 1 / 8, 1 / 6], [1 / 8, 1 / 3, 1 / 2], [1 / 6, 1 / 2, 1.0]])
_Q_POW = np.array([[5.0, 4.0, 3.0], [4.0, 3.0, 2.0], [3.0, 2.0, 1.0]])


def _white_jerk_q(dt: float, psd: float) -> np.ndarray:
    """The white-jerk process noise of one coordinate: filterpy's
    ``Q_continuous_white_noise(dim=3, dt, psd)`` without its ``block_diag`` (about 40 us a
    call; live stamps jitter, so every step has a new ``dt``).
    """
    return _Q_COEF * np.power(dt, _Q_POW) * psd


@dataclass
class KalmanBank:
    """A constant-acceleration Kalman filter per coordinate; ``step`` is the live step.

    The coordinates are independent and each measures its position only, so the bank runs
    every coordinate's 3x3 filter at once as stacked arrays: filterpy's ``predict`` and its
    Joseph-form ``update`` with a scalar innovation, written for a stack (filterpy has no
    batched form; ``tests/exo_sensors/test_joint_filter.py`` checks the numbers against one
    filterpy ``KalmanFilter`` per coordinate to 1e-12). Coordinates not yet started are left
    out; a missing measurement leaves its coordinate predicted only.
    """

    names: tuple[str, ...]
    settings: FilterSettings
    scales: np.ndarray | None = None  # per-coordinate noise scale (translations vs angles)
    keep_history: bool = False
    _t: float | None = field(init=False, default=None)
    _history: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = field(
        init=False, default_factory=list
    )

    def __post_init__(self) -> None:
        """Allocate the stacked state (coordinates unstarted until their sample)."""
        n = len(self.names)
        self.scales = np.ones(n) if self.scales is None else np.asarray(self.scales, float)
        self._r = (self.settings.noise_std * self.scales) ** 2  # measurement variances
        self._x = np.full((n, 3), np.nan)
        self._p = np.tile(np.eye(3), (n, 1, 1))  # KalmanFilter's initial P
        self._q_scale = (self.scales**2 * self.settings.jerk_psd)[:, None, None]
        self._eye = np.tile(np.eye(3), (n, 1, 1))
        self._started = np.zeros(n, bool)
        self._all_started = False

    def _start(self, z: np.ndarray, new: np.ndarray) -> None:
        """Start the coordinates ``new`` from their first sample (position, zero rates)."""
        for i in np.flatnonzero(new):
            self._x[i] = (z[i], 0.0, 0.0)
            self._p[i] = np.diag([self._r[i], 1e2, 1e4]) * self.scales[i] ** 2  # type: ignore[index]
        self._started |= new
        self._all_started = bool(self._started.all())

    def _update(self, x: np.ndarray, p: np.ndarray, y: np.ndarray, r: np.ndarray) -> None:
        """Joseph-form update in place of stacked states ``x`` (m, 3) and covariances ``p``
        (m, 3, 3) with position innovations ``y`` (m,) of variances ``r`` (m,).
        """
        k = p[:, :, 0] / (p[:, 0, 0] + r)[:, None]  # gain P H^T S^-1
        x += k * y[:, None]
        a = self._eye[: len(p)].copy()
        a[:, :, 0] -= k  # I - K H
        p[:] = a @ p @ a.transpose(0, 2, 1) + r[:, None, None] * (k[:, :, None] * k[:, None, :])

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
        run = self._started.copy()  # predicted (and updated) this step
        all_run = self._all_started
        f = np.array([[1.0, dt, 0.5 * dt * dt], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
        q = _white_jerk_q(dt, 1.0)[None] * self._q_scale
        if all_run:
            self._x = self._x @ f.T
            self._p = f @ self._p @ f.T + q
            if finite.all():
                self._update(self._x, self._p, z - self._x[:, 0], self._r)
            elif finite.any():
                self._update_some(finite, z)
        elif run.any():
            self._x[run] = self._x[run] @ f.T
            self._p[run] = f @ self._p[run] @ f.T + q[run]
            if (upd := run & finite).any():
                self._update_some(upd, z)
        if not all_run:
            self._start(z, ~run & finite)
        out = np.vstack((self._x.T, np.diagonal(self._p, axis1=1, axis2=2).T))
        if self.keep_history:
            fs = np.where(run[:, None, None], f, np.eye(3))
            qs = np.where(run[:, None, None], q, 0.0)
            self._history.append((self._x[:, :, None].copy(), self._p.copy(), fs, qs))
        if not self._all_started:
            out[:, ~self._started] = np.nan
        return Estimate(t, out[0], out[1], out[2], out[3], out[4], out[5])

    def _update_some(self, sel: np.ndarray, z: np.ndarray) -> None:
        """Update the coordinates ``sel`` only."""
        x, p = self._x[sel], self._p[sel]
        self._update(x, p, z[sel] - x[:, 0], self._r[sel])
        self._x[sel], self._p[sel] = x, p

    def smooth(self) -> tuple[np.ndarray, np.ndarray]:
        """RTS smoothing of the kept history: (states (T, n, 3), variances (T, n, 3))."""
        if not self.keep_history:
            raise RuntimeError("KalmanBank was created with keep_history=False")
        xs = np.stack([h[0] for h in self._history])  # (T, n, 3, 1)
        ps = np.stack([h[1] for h in self._history])
        fs = np.stack([h[2] for h in self._history])
        qs = np.stack([h[3] for h in self._history])
        n_t, n = xs.shape[:2]
        x_out = np.full((n_t, n, 3), np.nan)
        v_out = np.full((n_t, n, 3), np.nan)
        kf = KalmanFilter(dim_x=3, dim_z=1)  # its smoother, per coordinate
        for i in range(n):
            valid = np.isfinite(xs[:, i, 0, 0])
            if not valid.any():
                continue
            first = int(np.argmax(valid))
            # filterpy's smoother uses Fs[k+1], Qs[k+1] to predict step k+1 from k.
            xsm, psm, _, _ = kf.rts_smoother(
                xs[first:, i], ps[first:, i], fs[first:, i], qs[first:, i]
            )
            x_out[first:, i] = xsm[:, :, 0]
            v_out[first:, i] = np.diagonal(psm, axis1=1, axis2=2)
        return x_out, v_out


def butterworth_states(
    t: np.ndarray,
    z: np.ndarray,
    cutoff_hz: float,
    order: int = 4,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Zero-lag low-pass of samples ``z`` (T, n) at times ``t``, then q, qd, qdd from a
    quintic interpolating spline of the filtered signal. Gaps (NaN) are linearly bridged
    before filtering. ``order`` is the order of the forward-backward filter (each pass is
    half of it): 4 is Winter's zero-lag 4th-order filter; OpenSim's ID tool (a 3rd-order
    IIR run both ways) corresponds to 6.
    """
    dt = float(np.median(np.diff(t)))
    fs = 1.0 / dt
    if cutoff_hz >= fs / 2:
        raise FilterConfigError(f"cut-off {cutoff_hz} Hz is above Nyquist ({fs / 2:.1f} Hz)")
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
    good = np.all(np.isfinite(zf), axis=0)
    q, qd, qdd = (np.full_like(zf, np.nan) for _ in range(3))
    if good.any() and len(t) > 5:
        spline = make_interp_spline(t, zf[:, good], k=5)
        q[:, good] = spline(t)
        qd[:, good] = spline(t, 1)
        qdd[:, good] = spline(t, 2)
    return q, qd, qdd
