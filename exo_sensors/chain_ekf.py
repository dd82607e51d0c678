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
joint whose segment carries no sensor. The update is filterpy's ``ExtendedKalmanFilter``
one (Joseph form), written out on preallocated arrays. On the planar biped the readings and
Jacobians come from :class:`exo_sensors.planar_chain.PlanarChain` (closed form, all sensors
at once; equal to Pinocchio's to rounding), else from Pinocchio frame by frame.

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

import tempfile
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import IO

import numpy as np
import pinocchio as pin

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
from exo_sensors.planar_chain import PlanarChain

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
    samples are what the filter corrects, not a divergence). Kept as arrays: one row per
    stamp, one column per sensor (NaN where a sensor gave no value).
    """

    def __init__(self, window: float, gap: float = 0.1, bound: float = np.inf) -> None:
        """Keep ``window`` s of per-sensor NIS values; ``bound`` the divergence bound of
        :meth:`exceeds`.
        """
        self.window = window
        self.gap = gap
        self.bound = bound
        self.clear(-np.inf)

    def clear(self, t: float) -> None:
        """Forget everything before ``t`` (a (re-)initialisation)."""
        self.names: list[str] = []  # sensors in the order first seen since the clear
        self._col: dict[str, int] = {}
        self._t = np.empty(64)
        self._v = np.full((64, 0), np.nan)
        self._lo = self._hi = 0  # rows in the window: [lo, hi)
        self._high = 0  # values above the bound in rows [lo, hi)
        self._last = np.empty(0)  # last stamp per sensor
        self._from = np.empty(0)  # start of each sensor's current run
        self.since = t  # the last (re-)initialisation

    def columns(self, sensors: Sequence[str]) -> np.ndarray:
        """The columns of ``sensors``, registering new ones."""
        new = [s for s in sensors if s not in self._col]
        if new:
            for s in new:
                self._col[s] = len(self.names)
                self.names.append(s)
            pad = len(new)
            self._v = np.concatenate([self._v, np.full((len(self._v), pad), np.nan)], axis=1)
            self._last = np.concatenate([self._last, np.full(pad, -np.inf)])
            self._from = np.concatenate([self._from, np.full(pad, np.nan)])
        return np.array([self._col[s] for s in sensors], dtype=np.intp)

    def add(self, t: float, sensor: str, nis_per_dof: float) -> None:
        """One sensor's NIS per degree of freedom at ``t``."""
        self.add_many(t, self.columns([sensor]), np.array([nis_per_dof]))

    def add_many(self, t: float, cols: np.ndarray, values: np.ndarray) -> None:
        """The NIS per degree of freedom of the sensors in columns ``cols`` at ``t``."""
        if self._hi == self._lo or self._t[self._hi - 1] != t:
            if self._hi == len(self._t):
                self._compact()
            self._t[self._hi] = t
            self._v[self._hi] = np.nan
            self._hi += 1
        row = self._v[self._hi - 1]
        self._high += int((values > self.bound).sum()) - int((row[cols] > self.bound).sum())
        row[cols] = values
        fresh = t - self._last[cols] > self.gap
        self._from[cols[fresh]] = t
        self._last[cols] = t
        lo, ts = self._lo, self._t
        while lo < self._hi and ts[lo] <= t - self.window:
            if self._high:
                self._high -= int((self._v[lo] > self.bound).sum())
            lo += 1
        self._lo = lo

    def exceeds(self, t: float) -> bool:
        """Whether a sensor's window mean (:meth:`mean_array`) is above the bound: only
        computed when a value in the window is.
        """
        return bool(self._high) and bool(np.any(self.mean_array(t) > self.bound))

    def _compact(self) -> None:
        """Move the window's rows to the front, growing the arrays when it fills them."""
        lo, hi = self._lo, self._hi
        n = hi - lo
        cap = len(self._t) * 2 if n > len(self._t) // 2 else len(self._t)
        t, v = np.empty(cap), np.full((cap, self._v.shape[1]), np.nan)
        t[:n], v[:n] = self._t[lo:hi], self._v[lo:hi]
        self._t, self._v, self._lo, self._hi = t, v, 0, n

    def mean_array(self, t: float) -> np.ndarray:
        """Window mean per column (NaN as :meth:`means`)."""
        rows = self._lo + int(np.searchsorted(self._t[self._lo : self._hi], t - self.window,
                                              side="right"))
        v = self._v[rows : self._hi]
        seen = ~np.isnan(v)
        count = seen.sum(axis=0)
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = np.where(seen, v, 0.0).sum(axis=0) / count
        full = ((t - self._from >= self.window - 1e-9) & (count > 0)
                & (t - self._last <= self.gap))
        return np.where(full, mean, np.nan)

    def means(self, t: float) -> dict[str, float]:
        """Window mean per sensor; NaN for a sensor not seen for a whole window without a
        gap since :meth:`clear`, or silent for ``gap`` s.
        """
        return dict(zip(self.names, self.mean_array(t).tolist(), strict=True))


class _History:
    """What the RTS pass needs of each step: stamp, filtered state and covariance, and the
    step's dt (its transition model is rebuilt from it). Covariances are kept in blocks;
    full blocks go to an unnamed temporary file, so memory stays bounded however long the
    trial. Iterating gives ``(t, x, P, F, Q)`` per step, F and Q the model into the step.
    """

    def __init__(self, nx: int, model: Callable[[float], tuple[np.ndarray, np.ndarray]],
                 block: int = 1024) -> None:
        """``model(dt)``: the filter's (F, Q) for a step of ``dt`` s; ``block``: steps per
        block of covariances.
        """
        self.nx = nx
        self.block = block
        self._model = model
        self.t: list[float] = []
        self.dt: list[float] = []  # 0 for the first step
        self._x = np.empty((self.block, nx))
        self._buf = np.empty((self.block, nx, nx))
        self._file: IO[bytes] | None = None
        self._blocks_on_file = 0

    def __len__(self) -> int:
        return len(self.t)

    def append(self, t: float, dt: float, x: np.ndarray, p: np.ndarray) -> None:
        """Keep one step."""
        k = len(self.t)
        if k == len(self._x):
            self._x = np.concatenate([self._x, np.empty_like(self._x)])
        self._x[k] = x
        i = k - self._blocks_on_file * self.block
        if i == self.block:
            if self._file is None:
                self._file = tempfile.TemporaryFile()  # noqa: SIM115 - closed by close()
            self._file.seek(self._blocks_on_file * self._buf.nbytes)
            self._file.write(self._buf.data)
            self._blocks_on_file += 1
            i = 0
        self._buf[i] = p
        self.t.append(t)
        self.dt.append(dt)

    def covariances(self, b: int) -> np.ndarray:
        """The covariances of block ``b`` (steps ``b * block`` on; a view for the last)."""
        if b == self._blocks_on_file:
            return self._buf[: len(self.t) - b * self.block]
        assert self._file is not None
        out = np.empty_like(self._buf)
        self._file.seek(b * out.nbytes)
        self._file.readinto(out.data)  # type: ignore[attr-defined]
        return out

    def model(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """(F, Q) of the transition into step ``k`` (identity and zero for the first)."""
        if k == 0:
            return np.eye(self.nx), np.zeros((self.nx, self.nx))
        return self._model(self.dt[k])

    def x(self, k: int) -> np.ndarray:
        """The filtered state of step ``k``."""
        return self._x[k]

    def __iter__(self) -> Iterator[tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
        for b in range(self._blocks_on_file + 1):
            ps = self.covariances(b)
            for i in range(len(ps)):
                k = b * self.block + i
                f, q = self.model(k)
                yield self.t[k], self._x[k].copy(), ps[i].copy(), f, q

    def close(self) -> None:
        """Drop the kept steps and the temporary file."""
        if self._file is not None:
            self._file.close()
        self.__init__(self.nx, self._model, self.block)  # type: ignore[misc]


@dataclass
class _Rows:
    """The measurement layout of one presence pattern (which fields each sensor gave)."""

    index: np.ndarray  # rows of the full measurement used, in order
    r: np.ndarray  # their noise variances
    r_mat: np.ndarray  # np.diag(r)
    tested: np.ndarray  # (B, d) rows (of the used ones) of each monitored sensor block
    sensors: list[str]  # segment of each block
    srow: np.ndarray  # (B,) sensor index of each block
    perp: np.ndarray  # (B,) planar: the dropped body-y row of the block (0 accel, 1 up)
    perp_var: np.ndarray  # (B,) its noise variance
    accel_sensors: frozenset[str]  # sensors whose block is their accelerometer (no orientation)
    up_sensors: frozenset[str]  # sensors whose block is their orientation


class ChainEKF:
    """Causal per-sample estimator: ``step(t, readings)`` -> :class:`Estimate`.

    With gyros, the state also holds one gyro bias per sensor along the axis that reads
    the sagittal rate (a random walk), so a residual bias does not tilt the chain.
    ``kinematics``: ``"auto"`` (closed form on a planar model, else Pinocchio) or
    ``"pinocchio"``.
    """

    def __init__(self, biped: Biped, mounts: Mapping[str, Mount], settings: ChainSettings,
                 kinematics: str = "auto") -> None:
        """Build the sensor model and an uninitialized filter."""
        if not mounts:
            raise ChainFilterError("the chain filter needs at least one IMU")
        if kinematics not in ("auto", "pinocchio"):
            raise ChainFilterError(f"kinematics {kinematics!r}: choose auto or pinocchio")
        self.biped = biped
        self.mounts = dict(mounts)
        self.settings = settings
        self.imu = ImuModel(biped, mounts)
        self._order = biped.full_order
        self._n = N = len(biped.coordinates)
        self._nb = len(mounts) if settings.use_gyro else 0
        self._nx = nx = 3 * N + self._nb
        # Sensor-axes direction of the segment's y axis: the gyro axis of sagittal rate.
        self._bias_axis = np.array([m.rotation.T[:, 1] for m in self.mounts.values()])
        self.x = np.zeros(nx)
        self.P = np.eye(nx)
        self._eye = np.eye(nx)
        self.y = np.zeros(0)  # the last update's innovation and its covariance
        self.S = np.zeros((0, 0))
        self._t: float | None = None
        scale = np.ones(N)
        scale[:2] = settings.translation_scale
        self._scale = scale
        self._cache: dict[float, tuple[np.ndarray, np.ndarray]] = {}
        self._feet = [biped.frame[f"{p}_{s}"] for p in ("heel", "toe") for s in ("r", "l")]
        self._unseen = [biped.coordinates.index(j) for s, j in MOUNT_JOINT.items()
                        if s not in mounts and j in biped.coordinates]
        self._planar = (PlanarChain.build(self.imu, self._order, self._feet)
                        if kinematics == "auto" else None)
        self._extra = ([(0, settings.pelvis_x_std)] if settings.pelvis_x_std > 0 else []) + [
            (j, settings.prior_std) for j in self._unseen]
        self._layouts: dict[tuple[tuple[bool, bool, bool], ...], _Rows] = {}
        S = len(self.imu.segments)
        # The full measurement: per sensor gyro, accel, up rows (3 each in sensor axes; on
        # the planar chain 1, 2, 2 in body axes: the body-y components of accel and up are
        # zero in the model, so those rows carry no state information), then the contact
        # row and the priors. A step uses the rows of the fields it has.
        self._w = w = 5 if self._planar is not None else 9
        nf = w * S + 1 + len(self._extra)
        self._zs = np.zeros((S, 3, 3))  # sensor readings: gyro, accel, up (sensor axes)
        self._z = np.zeros(nf)
        self._perp = np.zeros((S, 2))
        self._hfull = np.zeros(nf)
        self._hjac = np.zeros((nf, nx))
        if self._planar is not None:
            hj = self._hjac[: w * S].reshape(S, w, nx)
            self._hp = self._hfull[: w * S].reshape(S, w)
            # views of H: accel x, z (S, 3, N: d/dq, d/dqd, d/dqdd), up x, z (S, N)
            self._hjp = (hj[:, 1, : 3 * N].reshape(S, 3, N), hj[:, 2, : 3 * N].reshape(S, 3, N),
                         hj[:, 3, :N], hj[:, 4, :N])
            assert all(np.shares_memory(v, self._hjac) for v in self._hjp)
            hj[:, 0, N : 2 * N] = self._planar.s
            for i in range(self._nb):
                hj[i, 0, 3 * N + i] = 1.0
        else:
            hj9 = self._hjac[: w * S].reshape(S, 3, 3, nx)
            for i in range(self._nb):
                hj9[i, 0, :, 3 * N + i] = self._bias_axis[i]
        for e, (j, _) in enumerate(self._extra):
            self._hjac[w * S + 1 + e, j] = 1.0
        self._hist_obj = _History(nx, self._model)
        self.keep_history = False  # set before the first step to allow :meth:`smooth`
        self._accel_tested: set[str] = set()  # sensors last tested on accelerometer rows
        # the window means are looked at once a value passes the smaller bound
        self.monitor = InnovationMonitor(
            settings.nis_window, bound=min(settings.nis_bound, settings.accel_nis_bound))
        self._health = ChainHealth(0.0, {}, settings.nis_bound,
                                   accel_bound=settings.accel_nis_bound)
        self._health_at: float | None = None  # stamp of the step to build it from
        self.reset_times: list[tuple[float, str]] = []  # (t, sensor) of each re-initialisation

    @property
    def _hist(self) -> _History:
        """The steps kept for :meth:`smooth`."""
        return self._hist_obj

    @property
    def health(self) -> ChainHealth:
        """Innovation consistency after the last step."""
        if self._health_at is not None:
            t = self._health_at
            nis = self.monitor.mean_array(t)
            h = self._health
            names = self.monitor.names
            st = self.settings
            self._health = replace(h, t=t, nis=dict(zip(names, nis.tolist(), strict=True)),
                                   bound=st.nis_bound, accel_bound=st.accel_nis_bound,
                                   accel_tested=frozenset(self._accel_tested))
            self._health_at = None
        return self._health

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
            from filterpy.common import Q_continuous_white_noise  # lazy: pulls in scipy.stats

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
        self.x = np.concatenate([q, qd, np.zeros(N), np.zeros(self._nb)])
        var_q = np.full(N, 0.1**2)
        var_q[:2] = 0.05**2
        var_qd = np.full(N, 1.0 if not rates else 0.3**2)
        var_b = np.full(self._nb, self.settings.bias_std**2)
        self.P = np.diag(np.concatenate([var_q, var_qd, np.full(N, 30.0**2), var_b]))
        self._t = t
        self.monitor.clear(t)

    def _layout(self, key: tuple[tuple[bool, bool, bool], ...]) -> _Rows:
        """Rows, noise and monitored blocks of a presence pattern (cached)."""
        lay = self._layouts.get(key)
        if lay is not None:
            return lay
        s = self.settings
        planar = self._planar is not None
        w = self._w
        offsets, sizes = ((0, 1, 3), (1, 2, 2)) if planar else ((0, 3, 6), (3, 3, 3))
        stds = (s.gyro_std, s.accel_std, s.up_std)
        rows: list[int] = []
        r: list[float] = []
        tested, sensors, srow, perp, perp_var = [], [], [], [], []
        for i, (seg, fields) in enumerate(zip(self.imu.segments, key, strict=True)):
            block = None
            for kind, used in enumerate(fields):
                if used:
                    if kind > 0:
                        block = (len(rows), kind)
                    first = w * i + offsets[kind]
                    rows += range(first, first + sizes[kind])
                    r += [stds[kind] ** 2] * sizes[kind]
            if block is not None:
                tested.append(range(block[0], block[0] + sizes[block[1]]))
                sensors.append(seg)
                srow.append(i)
                perp.append(block[1] - 1)
                perp_var.append(stds[block[1]] ** 2)
        base = w * len(self.imu.segments)
        rows.append(base)
        r.append(s.contact_std**2)
        for e, (_, std) in enumerate(self._extra):
            rows.append(base + 1 + e)
            r.append(std**2)
        lay = _Rows(np.array(rows, dtype=np.intp), np.array(r), np.diag(r),
                    np.array(tested, dtype=np.intp).reshape(len(tested), -1 if tested else 0),
                    sensors,
                    np.array(srow, dtype=np.intp), np.array(perp, dtype=np.intp),
                    np.array(perp_var),
                    frozenset(g for g, k in zip(sensors, perp, strict=True) if k == 0),
                    frozenset(g for g, k in zip(sensors, perp, strict=True) if k == 1))
        self._layouts[key] = lay
        return lay

    def _measure(
        self, x: np.ndarray, readings: Mapping[str, ImuReading]
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, _Rows]:
        """(z, h(x), H, layout) for the readings at state ``x``."""
        s = self.settings
        gyro_on, orient_on = s.use_gyro, s.use_orientation
        zs = self._zs
        key = []
        for i, seg in enumerate(self.imu.segments):
            r = readings.get(seg)
            if r is None:
                key.append((False, False, False))
                continue
            g = r.gyro is not None and gyro_on
            a = r.accel is not None
            o = r.orientation is not None and orient_on
            if g:
                zs[i, 0] = r.gyro
            if a:
                zs[i, 1] = r.accel
            if o:
                zs[i, 2] = _up_of_quaternion(np.asarray(r.orientation, float))
            key.append((g, a, o))
        lay = self._layout(tuple(key))
        S = len(zs)
        if self._planar is not None:
            zb = (zs @ self._planar.rot.transpose(0, 2, 1)).reshape(S, 9)  # body axes
            self._z[: 5 * S].reshape(S, 5)[:] = zb[:, _BODY_ROWS]
            self._perp[:] = zb[:, _PERP_ROWS]
            self._fill_planar(x)
        else:
            self._z[: 9 * S] = zs.reshape(-1)
            self._fill_pinocchio(x)
        idx = lay.index
        return self._z[idx], self._hfull[idx], self._hjac[idx], lay

    def _fill_planar(self, x: np.ndarray) -> None:
        """The full h(x) and H (body axes) from the closed-form chain."""
        N, S = self._n, len(self.imu.segments)
        pc = self._planar
        assert pc is not None
        c = pc.body_x(x)
        h, hj = self._hp, self._hjp
        if self._nb:
            np.add(c.rate, x[3 * N :], out=h[:, 0])
        else:
            h[:, 0] = c.rate
        h[:, 1], h[:, 2] = c.accel.real, c.accel.imag
        h[:, 3], h[:, 4] = c.up.real, c.up.imag
        hj[0][...] = c.d_accel.real
        hj[1][...] = c.d_accel.imag
        hj[2][...] = c.d_up.real
        hj[3][...] = c.d_up.imag
        low = int(c.foot_z.argmin())
        self._hfull[5 * S] = c.foot_z[low]
        self._hjac[5 * S, :N] = pc.foot_row(c, low)
        self._fill_priors(x)

    def _fill_pinocchio(self, x: np.ndarray) -> None:
        """The full h(x) and H (sensor axes) from Pinocchio, frame by frame."""
        N, S = self._n, len(self.imu.segments)
        b = self.biped
        q, v, a = (b.to_pin(x[k * N : (k + 1) * N]) for k in range(3))
        p = self.imu.evaluate(q, v, a, jacobians=True)
        o = self._order
        dg_q, dg_v = (d[:, :, o] for d in p.d_gyro)  # type: ignore[union-attr]
        df_q, df_v, df_a = (d[:, :, o] for d in p.d_accel)  # type: ignore[union-attr]
        h = self._hfull[: 9 * S].reshape(S, 3, 3)
        hj = self._hjac[: 9 * S].reshape(S, 3, 3, self._nx)
        h[:, 0] = p.gyro
        if self._nb:
            h[:, 0] += x[3 * N :, None] * self._bias_axis
        h[:, 1] = p.accel
        h[:, 2] = p.up
        hj[:, 0, :, :N] = dg_q
        hj[:, 0, :, N : 2 * N] = dg_v
        hj[:, 1, :, :N] = df_q
        hj[:, 1, :, N : 2 * N] = df_v
        hj[:, 1, :, 2 * N : 3 * N] = df_a
        hj[:, 2, :, :N] = p.d_up[:, :, o]  # type: ignore[index]
        # Ground contact: the lowest heel/toe point is on z = 0.
        model, data = self.imu.model, self.imu.data
        heights = [data.oMf[f].translation[2] for f in self._feet]
        low = self._feet[int(np.argmin(heights))]
        jac = pin.computeFrameJacobian(model, data, q, low, _LWA)
        self._hfull[9 * S] = min(heights)
        self._hjac[9 * S, :N] = jac[2, o]
        self._fill_priors(x)

    def _fill_priors(self, x: np.ndarray) -> None:
        base = self._w * len(self.imu.segments) + 1
        for e, (j, _) in enumerate(self._extra):
            self._hfull[base + e] = x[j]

    @property
    def gyro_bias(self) -> np.ndarray:
        """Current sagittal-axis gyro bias estimate per sensor (rad/s)."""
        return self.x[3 * self._n :].copy()

    def step(self, t: float, readings: Mapping[str, ImuReading]) -> Estimate:
        """Advance to ``t`` (s, increasing) and fuse the readings of the sensors present."""
        for seg in readings:
            if seg not in self.mounts:
                unknown = set(readings) - set(self.mounts)
                raise ChainFilterError(f"readings from unmounted segments {sorted(unknown)}")
        dt = 0.0
        if self._t is None:
            self._initialize(t, readings)
        else:
            if not t > self._t:
                raise ChainFilterError(f"stamp {t} is not after the previous one {self._t}")
            dt = t - self._t
            f, q = self._model(dt)
            self.x = f @ self.x
            self.P = (f @ self.P) @ f.T + q
            self._t = t
        z, h, jac, lay = self._measure(self.x, readings)
        self._update(z, h, jac, lay)
        n = self._n
        ang = self.x[2:n]  # a pose a full turn away is the same pose: angles in [-pi, pi)
        self.x[2:n] = (ang + np.pi) % (2 * np.pi) - np.pi
        if self._check(t, lay) and self.settings.reinit:
            self._initialize(t, readings)  # from the current readings; no update with them
        if self.keep_history:
            self._hist_obj.append(t, dt, self.x, self.P)
        return self._estimate(t, self.x, self.P)

    def _update(self, z: np.ndarray, h: np.ndarray, jac: np.ndarray, lay: _Rows) -> None:
        """The update of filterpy's ``ExtendedKalmanFilter`` (Joseph form; R diagonal)."""
        p = self.P
        pht = p @ jac.T
        self.S = jac @ pht + lay.r_mat
        k = np.linalg.solve(self.S, pht.T).T  # S is symmetric: P H^T S^-1
        self.y = z - h
        self.x = self.x + k @ self.y
        ikh = self._eye - k @ jac
        self.P = (ikh @ p) @ ikh.T + (k * lay.r) @ k.T

    def _check(self, t: float, lay: _Rows) -> bool:
        """Add this step's NIS per sensor to the monitor; True when one has diverged."""
        mon = self.monitor
        if lay.sensors:
            tested = lay.tested
            yb = self.y[tested]
            sb = self.S[tested[:, :, None], tested[:, None, :]]
            quad = (yb * np.linalg.solve(sb, yb[..., None])[..., 0]).sum(axis=1)
            if self._planar is not None:  # plus the body-y row (its own variance)
                yp = self._perp[lay.srow, lay.perp]
                quad += yp * yp / lay.perp_var
            mon.add_many(t, mon.columns(lay.sensors), quad / 3.0)
        self._accel_tested |= lay.accel_sensors
        self._accel_tested -= lay.up_sensors
        self._health_at = t
        if not mon.exceeds(t):
            return False
        h = self.health
        sensor = h.over  # the window means against each sensor's own bound
        if sensor is None:
            return False
        if self.settings.reinit:
            self.reset_times.append((t, sensor))
            self._health = replace(h, resets=h.resets + 1, last_reset=t,
                                   last_reset_sensor=sensor)
        return True

    def smooth(self) -> list[Estimate]:
        """Rauch-Tung-Striebel pass over the steps kept (``keep_history``): the filtered
        means and covariances refined backwards. The process model is linear, so this is the
        extended RTS smoother. The gains of a block of steps are computed at once (they need
        only the filtered covariances); the recursion itself runs step by step.
        """
        hist = self._hist_obj
        n = len(hist)
        if not n:
            return []
        last = (n - 1) // hist.block
        x_s, p_s = hist.x(n - 1).copy(), hist.covariances(last)[-1].copy()
        out = [self._estimate(hist.t[n - 1], x_s, p_s)]
        for b in range(last, -1, -1):
            p_f = hist.covariances(b)
            lo = b * hist.block
            ks = range(lo, min(lo + len(p_f), n - 1))  # steps with a successor
            if not ks:
                continue
            models = [hist.model(k + 1) for k in ks]
            f = np.stack([m[0] for m in models])
            ft = np.swapaxes(f, 1, 2)
            pf = p_f[: len(ks)]
            pft = pf @ ft
            p_pred = f @ pft + np.stack([m[1] for m in models])
            gain = np.swapaxes(np.linalg.solve(np.swapaxes(p_pred, 1, 2),
                                               np.swapaxes(pft, 1, 2)), 1, 2)
            for i in range(len(ks) - 1, -1, -1):
                k = ks[i]
                x_f = hist.x(k)
                g = gain[i]
                x_s = x_f + g @ (x_s - f[i] @ x_f)
                p_s = pf[i] + g @ (p_s - p_pred[i]) @ g.T
                out.append(self._estimate(hist.t[k], x_s, p_s))
        return out[::-1]

    def _estimate(self, t: float, x: np.ndarray, p: np.ndarray) -> Estimate:
        n3 = 3 * self._n
        xs = x[:n3].reshape(3, -1).copy()
        vs = p.diagonal()[:n3].reshape(3, -1).copy()
        return Estimate(t, xs[0], xs[1], xs[2], vs[0], vs[1], vs[2])


_BODY_ROWS = np.array([1, 3, 5, 6, 8])  # gyro y; accel x, z; up x, z of (3, 3) body readings
_PERP_ROWS = np.array([4, 7])  # accel y, up y


def _up_of_quaternion(quat: np.ndarray) -> np.ndarray:
    """The third row of the rotation matrix of quaternion ``(x, y, z, w)``: world up in
    sensor axes (Eigen's ``toRotationMatrix`` formula).
    """
    x, y, z, w = quat
    tx, ty, tz = 2.0 * x, 2.0 * y, 2.0 * z
    return np.array([tz * x - ty * w, tz * y + tx * w, 1.0 - (tx * x + ty * y)])
