"""Model-based extended Kalman filter over the sagittal chain, fed by IMUs.

State: q, qd, qdd of all nine ``COORDINATES`` (27 values; ten with a lumbar joint, whose
torso sensor then drives it), each a constant-acceleration
model driven by white jerk (as :class:`exo_sensors.joint_filter.KalmanBank`). Measurement:
every sensor's gyro rate and specific force predicted by :class:`ImuModel` from the whole
chain (frame velocity and classical acceleration at the sensor, gravity included), with
exact Jacobians from Pinocchio's kinematic derivatives, so the linear acceleration seen by
the accelerometers is modelled, not filtered away. Orientation readings, when provided,
enter as the world-up direction in sensor axes (yaw-free). Pseudo-measurements keep the
unobservable parts bounded: the lowest heel/toe point lies on the ground (sets pelvis_z),
the pelvis stays near the treadmill origin (pelvis_x, weak), and a weak zero prior holds a
joint whose segment carries no sensor. Uses filterpy's ``ExtendedKalmanFilter``.

Start and recovery: the filter starts from the first sample, each segment's inclination
taken from its orientation reading when there is one (a fused orientation is not thrown off
by the linear acceleration of a mid-walk sample, as one accelerometer sample is), else from
its accelerometer. Every step, each sensor's normalised innovation squared (NIS, per degree
of freedom) of its orientation rows (its accelerometer rows without orientations) is kept
over ``nis_window`` s; when one sensor's mean exceeds its bound (``nis_bound``, or
``accel_nis_bound`` for a sensor tested on its accelerometer rows) the filter is
re-initialised from the current readings (``reinit``) and :attr:`ChainEKF.health` says so.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, replace

import numpy as np
import pinocchio as pin
from filterpy.common import Q_continuous_white_noise
from filterpy.kalman import ExtendedKalmanFilter

from exo_core.errors import ExoError
from exo_dynamics.model import Biped
from exo_sensors.imu_model import (
    MOUNT_JOINT,
    ImuModel,
    ImuReading,
    Mount,
    coordinates_from_segments,
    ground_height,
    sagittal_inclination,
    sagittal_rate,
)
from exo_sensors.joint_filter import Estimate

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class ChainFilterError(ExoError, ValueError):
    """Raised for invalid chain-filter settings or input."""


@dataclass(frozen=True)
class ChainSettings:
    """Noise model of the chain filter (SI units).

    ``jerk_psd``: white-jerk spectral density of each joint angle (rad^2/s^5), translations
    use ``translation_scale`` times its square root; ``gyro_std``/``accel_std``: measurement
    std including residual bias and model error; ``up_std``: orientation-derived up vector;
    ``contact_std``: lowest foot point height (m); ``pelvis_x_std``: pelvis fore-aft about
    the treadmill origin (m; 0 disables, for overground); ``prior_std``: zero prior on a
    joint whose segment has no sensor (rad); ``bias_std``/``bias_psd``: initial std (rad/s)
    and random-walk density (rad^2/s^3) of the gyro biases; ``use_gyro``: False for
    accelerometer-only; ``nis_window`` (s) and ``nis_bound``: the divergence test (a
    sensor's mean NIS per degree of freedom over the window above the bound),
    ``accel_nis_bound``: the bound for a sensor without an orientation reading, tested on
    its accelerometer rows (default infinite: reported, never acted on; the accelerometer
    innovations of good tracking on real IMUs overlap those of a wrong start), ``reinit``:
    re-initialise when it fires (False: only report it).
    """

    jerk_psd: float = 1.0e4
    translation_scale: float = 0.3
    gyro_std: float = 0.02
    accel_std: float = 0.2
    up_std: float = 0.03
    contact_std: float = 0.02
    pelvis_x_std: float = 0.02
    prior_std: float = 0.3
    bias_std: float = 0.01
    bias_psd: float = 1.0e-6
    use_gyro: bool = True
    use_orientation: bool = True
    nis_window: float = 0.5
    nis_bound: float = 150.0
    accel_nis_bound: float = float("inf")
    reinit: bool = True

    def __post_init__(self) -> None:
        """Validate the numbers."""
        names = ("jerk_psd", "translation_scale", "gyro_std", "accel_std", "up_std",
                 "nis_window", "nis_bound")
        for name in names:
            val = getattr(self, name)
            if not np.isfinite(val) or val <= 0:
                raise ChainFilterError(f"chain filter {name} must be positive, got {val}")
        if not self.accel_nis_bound > 0:  # infinite allowed: never acted on
            raise ChainFilterError(
                f"chain filter accel_nis_bound must be positive, got {self.accel_nis_bound}")


@dataclass(frozen=True)
class ChainHealth:
    """Innovation consistency of the chain filter after its last step.

    ``nis``: per sensor, the mean NIS per degree of freedom over the window (orientation
    rows, or accelerometer rows without orientations; NaN until the window has filled since
    the last (re-)initialisation); ``bound``: the divergence bound; ``resets``: the
    re-initialisations so far, the last at ``last_reset`` s for ``last_reset_sensor``;
    ``accel_tested``: the sensors tested on their accelerometer rows, against
    ``accel_bound``.
    """

    t: float
    nis: dict[str, float]
    bound: float
    resets: int = 0
    last_reset: float | None = None
    last_reset_sensor: str | None = None
    accel_tested: frozenset[str] = frozenset()
    accel_bound: float = float("inf")

    @property
    def worst(self) -> tuple[str | None, float]:
        """(sensor, NIS) of the least consistent sensor with a full window."""
        full = {s: v for s, v in self.nis.items() if np.isfinite(v)}
        if not full:
            return None, float("nan")
        s = max(full, key=full.__getitem__)
        return s, full[s]

    def bound_of(self, sensor: str) -> float:
        """The divergence bound that applies to ``sensor``."""
        return self.accel_bound if sensor in self.accel_tested else self.bound

    @property
    def over(self) -> str | None:
        """The sensor furthest above its bound now (None: none is above)."""
        ratios = {s: v / self.bound_of(s) for s, v in self.nis.items()
                  if np.isfinite(v) and v > self.bound_of(s)}
        return max(ratios, key=ratios.__getitem__) if ratios else None

    @property
    def diverged(self) -> bool:
        """Whether a sensor's windowed NIS is above its bound now."""
        return self.over is not None


class InnovationMonitor:
    """Windowed NIS per sensor (see :class:`ChainHealth`). A sensor is tested only once it
    has been seen without a gap of ``gap`` s for a whole window (after a dropout its first
    samples are what the filter corrects, not a divergence).
    """

    def __init__(self, window: float, gap: float = 0.1) -> None:
        """Keep ``window`` s of per-sensor NIS values."""
        self.window = window
        self.gap = gap
        self._buf: dict[str, deque[tuple[float, float]]] = {}
        self._seen_from: dict[str, float] = {}  # start of each sensor's current run
        self.since = -np.inf  # the last (re-)initialisation

    def clear(self, t: float) -> None:
        """Forget everything before ``t`` (a (re-)initialisation)."""
        self._buf.clear()
        self._seen_from.clear()
        self.since = t

    def add(self, t: float, sensor: str, nis_per_dof: float) -> None:
        """One sensor's NIS per degree of freedom at ``t``."""
        buf = self._buf.setdefault(sensor, deque())
        if not buf or t - buf[-1][0] > self.gap:
            self._seen_from[sensor] = t
        buf.append((t, nis_per_dof))
        while buf and buf[0][0] <= t - self.window:
            buf.popleft()

    def means(self, t: float) -> dict[str, float]:
        """Window mean per sensor; NaN for a sensor not seen for a whole window without a
        gap since :meth:`clear`, or silent for ``gap`` s.
        """
        out = {}
        for s, b in self._buf.items():
            vals = [v for tv, v in b if tv > t - self.window]
            full = (t - self._seen_from[s] >= self.window - 1e-9 and vals
                    and t - b[-1][0] <= self.gap)
            out[s] = float(np.mean(vals)) if full else float("nan")
        return out


class ChainEKF:
    """Causal per-sample estimator: ``step(t, readings)`` -> :class:`Estimate`.

    With gyros, the state also holds one gyro bias per sensor along the axis that reads
    the sagittal rate (a random walk), so a residual bias does not tilt the chain.
    """

    def __init__(self, biped: Biped, mounts: Mapping[str, Mount], settings: ChainSettings) -> None:
        """Build the sensor model and an uninitialized filter."""
        if not mounts:
            raise ChainFilterError("the chain filter needs at least one IMU")
        self.biped = biped
        self.mounts = dict(mounts)
        self.settings = settings
        self.imu = ImuModel(biped, mounts)
        self._order = biped.full_order
        self._n = N = len(biped.coordinates)
        self._nb = len(mounts) if settings.use_gyro else 0
        self._nx = 3 * N + self._nb
        # Sensor-axes direction of the segment's y axis: the gyro axis of sagittal rate.
        self._bias_axis = np.array([m.rotation.T[:, 1] for m in self.mounts.values()])
        self._ekf = ExtendedKalmanFilter(dim_x=self._nx, dim_z=1)
        self._t: float | None = None
        scale = np.ones(N)
        scale[:2] = settings.translation_scale
        self._scale = scale
        self._cache: dict[float, tuple[np.ndarray, np.ndarray]] = {}
        self._feet = [biped.frame[f"{p}_{s}"] for p in ("heel", "toe") for s in ("r", "l")]
        self._unseen = [biped.coordinates.index(j) for s, j in MOUNT_JOINT.items()
                        if s not in mounts and j in biped.coordinates]
        self._h: np.ndarray = np.empty(0)
        self._hj: np.ndarray = np.empty((0, self._nx))
        self.keep_history = False  # set before the first step to allow :meth:`smooth`
        self._hist: list[tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
        self._blocks: list[tuple[str, slice]] = []  # (sensor, rows) tested by the monitor
        self._accel_tested: set[str] = set()  # sensors last tested on accelerometer rows
        self.monitor = InnovationMonitor(settings.nis_window)
        self.health = ChainHealth(0.0, {}, settings.nis_bound,
                                  accel_bound=settings.accel_nis_bound)
        self.reset_times: list[tuple[float, str]] = []  # (t, sensor) of each re-initialisation

    def _model(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        N = self._n
        key = round(dt, 9)
        if key not in self._cache:
            if len(self._cache) > 64:
                self._cache.clear()
            nx = self._nx
            f = np.eye(nx)
            f[:N, N : 2 * N] = dt * np.eye(N)
            f[:N, 2 * N : 3 * N] = 0.5 * dt * dt * np.eye(N)
            f[N : 2 * N, 2 * N : 3 * N] = dt * np.eye(N)
            q1 = Q_continuous_white_noise(dim=3, dt=dt, spectral_density=self.settings.jerk_psd)
            q = np.zeros((nx, nx))
            for i in range(N):
                idx = [i, N + i, 2 * N + i]
                q[np.ix_(idx, idx)] = q1 * self._scale[i] ** 2
            b = np.arange(3 * N, nx)
            q[b, b] = self.settings.bias_psd * dt
            self._cache[key] = (f, q)
        return self._cache[key]

    def _initialize(self, t: float, readings: Mapping[str, ImuReading]) -> None:
        N = self._n
        angles, rates = {}, {}
        for seg, r in readings.items():
            m = self.mounts[seg]
            if r.orientation is not None and self.settings.use_orientation:
                up = pin.Quaternion(np.asarray(r.orientation, float)).matrix()[2]
                angles[seg] = sagittal_inclination(m, up)  # world up in sensor axes
            elif r.accel is not None:
                angles[seg] = sagittal_inclination(m, r.accel)
            if r.gyro is not None and self.settings.use_gyro:
                rates[seg] = sagittal_rate(m, r.gyro)
        lumbar = self.biped.has_lumbar
        q = coordinates_from_segments(angles, lumbar)
        q[1] = ground_height(self.biped, q)
        qd = coordinates_from_segments(rates, lumbar)
        ekf = self._ekf
        ekf.x = np.concatenate([q, qd, np.zeros(N), np.zeros(self._nb)])
        var_q = np.full(N, 0.1**2)
        var_q[:2] = 0.05**2
        var_qd = np.full(N, 1.0 if not rates else 0.3**2)
        var_b = np.full(self._nb, self.settings.bias_std**2)
        ekf.P = np.diag(np.concatenate([var_q, var_qd, np.full(N, 30.0**2), var_b]))
        self._t = t
        self.monitor.clear(t)

    def _measure(
        self, x: np.ndarray, readings: Mapping[str, ImuReading]
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(z, h(x), H, R diagonal) for the readings at state ``x``."""
        N = self._n
        s = self.settings
        b = self.biped
        nx = self._nx
        q, v, a = (b.to_pin(x[k * N : (k + 1) * N]) for k in range(3))
        p = self.imu.evaluate(q, v, a, jacobians=True)
        o = self._order
        dg_q, dg_v = (d[:, :, o] for d in p.d_gyro)  # type: ignore[union-attr]
        df_q, df_v, df_a = (d[:, :, o] for d in p.d_accel)  # type: ignore[union-attr]
        du_q = p.d_up[:, :, o]  # type: ignore[index]
        zs, hs, rows, rs = [], [], [], []
        blocks: list[tuple[str, slice]] = []
        for i, seg in enumerate(self.imu.segments):
            r = readings.get(seg)
            if r is None:
                continue
            tested = None  # the rows of this sensor the divergence test uses
            if r.gyro is not None and s.use_gyro:
                row = np.zeros((3, nx))
                row[:, :N], row[:, N : 2 * N] = dg_q[i], dg_v[i]
                row[:, 3 * N + i] = self._bias_axis[i]
                zs.append(r.gyro)
                hs.append(p.gyro[i] + x[3 * N + i] * self._bias_axis[i])
                rows.append(row)
                rs.append(np.full(3, s.gyro_std**2))
            if r.accel is not None:
                row = np.zeros((3, nx))
                row[:, :N], row[:, N : 2 * N], row[:, 2 * N : 3 * N] = df_q[i], df_v[i], df_a[i]
                zs.append(r.accel)
                hs.append(p.accel[i])
                rows.append(row)
                rs.append(np.full(3, s.accel_std**2))
                tested = 3 * (len(zs) - 1)
            if r.orientation is not None and s.use_orientation:
                row = np.zeros((3, nx))
                row[:, :N] = du_q[i]
                rot = pin.Quaternion(np.asarray(r.orientation, float)).matrix()
                zs.append(rot[2])  # world up in sensor axes: R^T e_z
                hs.append(p.up[i])
                rows.append(row)
                rs.append(np.full(3, s.up_std**2))
                tested = 3 * (len(zs) - 1)
            if tested is not None:
                blocks.append((seg, slice(tested, tested + 3)))
                if r.orientation is None or not s.use_orientation:
                    self._accel_tested.add(seg)
                else:
                    self._accel_tested.discard(seg)
        # Ground contact: the lowest heel/toe point is on z = 0.
        model, data = self.imu.model, self.imu.data
        heights = [data.oMf[f].translation[2] for f in self._feet]
        low = self._feet[int(np.argmin(heights))]
        jac = pin.computeFrameJacobian(model, data, q, low, _LWA)
        row = np.zeros((1, nx))
        row[0, :N] = jac[2, o]
        zs.append(np.zeros(1))
        hs.append(np.array([min(heights)]))
        rows.append(row)
        rs.append(np.array([s.contact_std**2]))
        extra = []
        if s.pelvis_x_std > 0:
            extra.append((0, s.pelvis_x_std))
        extra += [(j, s.prior_std) for j in self._unseen]
        for j, std in extra:
            e = np.zeros((1, nx))
            e[0, j] = 1.0
            zs.append(np.zeros(1))
            hs.append(x[j : j + 1])
            rows.append(e)
            rs.append(np.array([std**2]))
        self._blocks = blocks
        return np.concatenate(zs), np.concatenate(hs), np.vstack(rows), np.concatenate(rs)

    @property
    def gyro_bias(self) -> np.ndarray:
        """Current sagittal-axis gyro bias estimate per sensor (rad/s)."""
        return self._ekf.x[3 * self._n :].copy()

    def step(self, t: float, readings: Mapping[str, ImuReading]) -> Estimate:
        """Advance to ``t`` (s, increasing) and fuse the readings of the sensors present."""
        unknown = set(readings) - set(self.mounts)
        if unknown:
            raise ChainFilterError(f"readings from unmounted segments {sorted(unknown)}")
        ekf = self._ekf
        f = q = None
        if self._t is None:
            self._initialize(t, readings)
        else:
            if not t > self._t:
                raise ChainFilterError(f"stamp {t} is not after the previous one {self._t}")
            f, q = self._model(t - self._t)
            ekf.F, ekf.Q = f, q
            ekf.predict()
            self._t = t
        z, h, jac, r = self._measure(ekf.x, readings)
        self._h, self._hj = h, jac
        ekf.update(z, lambda _x: self._hj, lambda _x: self._h, R=np.diag(r))
        n = self._n
        ang = ekf.x[2:n]  # a pose a full turn away is the same pose: angles in [-pi, pi)
        ekf.x[2:n] = (ang + np.pi) % (2 * np.pi) - np.pi
        if self._check(t) and self.settings.reinit:
            self._initialize(t, readings)  # from the current readings; no update with them
        if self.keep_history:
            if f is None or q is None:  # the first step: nothing to transition from
                f, q = np.eye(self._nx), np.zeros((self._nx, self._nx))
            self._hist.append((t, ekf.x.copy(), ekf.P.copy(), f, q))
        return self._estimate(t, ekf.x, ekf.P)

    def _check(self, t: float) -> bool:
        """Add this step's NIS per sensor to the monitor; True when one has diverged."""
        y, s_mat = self._ekf.y, self._ekf.S
        for seg, rows in self._blocks:
            yb = y[rows]
            nis = float(yb @ np.linalg.solve(s_mat[rows, rows], yb)) / 3.0
            self.monitor.add(t, seg, nis)
        h = self.health
        s = self.settings
        self.health = replace(h, t=t, nis=self.monitor.means(t), bound=s.nis_bound,
                              accel_tested=frozenset(self._accel_tested),
                              accel_bound=s.accel_nis_bound)
        sensor = self.health.over
        if sensor is None:
            return False
        if self.settings.reinit:
            self.reset_times.append((t, sensor))
            self.health = replace(self.health, resets=h.resets + 1, last_reset=t,
                                  last_reset_sensor=sensor)
        return True

    def smooth(self) -> list[Estimate]:
        """Rauch-Tung-Striebel pass over the steps kept (``keep_history``): the filtered
        means and covariances refined backwards. The process model is linear, so this is the
        extended RTS smoother. Written here rather than with filterpy's ``rts_smoother``
        because that copies every covariance three times (34 x 34 per IMU step); this keeps
        only the filtered ones (about 9 KB a step).
        """
        hist = self._hist
        if not hist:
            return []
        t, x_s, p_s, _, _ = hist[-1]
        out = [self._estimate(t, x_s, p_s)]
        for k in range(len(hist) - 2, -1, -1):
            t, x_f, p_f, _, _ = hist[k]
            f, q = hist[k + 1][3], hist[k + 1][4]  # the transition k -> k + 1
            p_pred = f @ p_f @ f.T + q
            gain = np.linalg.solve(p_pred.T, (p_f @ f.T).T).T  # p_f F^T p_pred^-1
            x_s = x_f + gain @ (x_s - f @ x_f)
            p_s = p_f + gain @ (p_s - p_pred) @ gain.T
            out.append(self._estimate(t, x_s, p_s))
        return out[::-1]

    def _estimate(self, t: float, x: np.ndarray, p: np.ndarray) -> Estimate:
        N = self._n
        var = np.diag(p)
        return Estimate(
            t,
            x[:N].copy(),
            x[N : 2 * N].copy(),
            x[2 * N : 3 * N].copy(),
            var[:N].copy(),
            var[N : 2 * N].copy(),
            var[2 * N : 3 * N].copy(),
        )
