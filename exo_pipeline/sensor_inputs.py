"""IMU and marker inputs of the pipeline: config, bag reading with validation, estimation,
and their synthesis for ``exo synth``.

``kinematics.source`` selects the input: ``joint_states`` (default), ``imu`` (``/imu/*``,
sensor_msgs/Imu) or ``markers`` (``/mocap/markers``, exo_msgs/MarkerSet or
mocap4r2_msgs/Markers). Every sample is used or counted as rejected (InputStats). IMU
samples of different sensors whose stamps lie within ``sensors.sync_tolerance`` are fused
as one step; marker frames become measured coordinates that go through the configured
joint filter, as joint states would.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, overload

import numpy as np

from exo_core.errors import ConfigError, UsageError
from exo_core.names import COORDINATES
from exo_dynamics.anthropometry import Subject
from exo_dynamics.model import Biped
from exo_io.bagio import read_bag
from exo_msgs_py import topics
from exo_pipeline import plausibility
from exo_pipeline.steps import InputStats, StampGuard
from exo_sensors.accel_only import AccelOnlyEKF
from exo_sensors.chain_ekf import ChainEKF, ChainFilterError, ChainSettings
from exo_sensors.complementary import ComplementaryFilter, ComplementarySettings
from exo_sensors.imu_model import (
    TRUNK_SEGMENT_JOINT,
    ImuModelError,
    ImuReading,
    Mount,
    default_mounts,
)
from exo_sensors.joint_filter import Estimate
from exo_sensors.markers import (
    MarkerError,
    MarkerMap,
    MarkerModel,
    helen_hayes_layout,
    reconstruct_trial,
)
from exo_sim.walk import TrialKinematics

IMU = topics.IMU_MSG
MARKER_SET = topics.MARKER_SET_MSG
MOCAP4R2 = "mocap4r2_msgs/msg/Markers"
SOURCES = ("joint_states", "imu", "markers")
ESTIMATORS = ("ekf", "complementary", "accel_only")
SMOOTHERS = ("none", "rts")


class SensorConfigError(ConfigError):
    """Raised for an invalid ``sensors:`` or ``markers:`` section."""


@dataclass(frozen=True)
class SensorConfig:
    """The validated ``sensors:`` section."""

    mounts: dict[str, Mount]
    estimator: str = "ekf"
    ekf: ChainSettings = field(default_factory=ChainSettings)
    complementary: ComplementarySettings = field(default_factory=ComplementarySettings)
    sync_tolerance: float = 1e-3
    smoother: str = "none"  # offline: "rts" refines the EKF's estimates backwards


def parse_sensors(raw: Mapping[str, Any] | None) -> SensorConfig:
    """Validate ``sensors: {estimator, imu: {segment: {position, rpy}}, ekf: {...},
    complementary: {...}, sync_tolerance, smoother}``.
    """
    raw = dict(raw or {})
    keys = {"estimator", "imu", "ekf", "complementary", "sync_tolerance", "smoother"}
    extra = set(raw) - keys
    if extra:
        raise SensorConfigError(f"sensors: unknown keys {sorted(extra)}")
    est = str(raw.get("estimator", "ekf"))
    if est not in ESTIMATORS:
        raise SensorConfigError(f"sensors.estimator {est!r}: choose one of {ESTIMATORS}")
    try:
        mounts = {
            str(s): Mount.from_config(str(s), dict(c or {}))
            for s, c in (raw.get("imu") or {}).items()
        }
        ekf = ChainSettings(**dict(raw.get("ekf") or {}))
        comp = ComplementarySettings(**dict(raw.get("complementary") or {}))
    except (ImuModelError, ChainFilterError, TypeError) as exc:
        raise SensorConfigError(f"sensors: {exc}") from exc
    tol = float(raw.get("sync_tolerance", 1e-3))
    if not tol >= 0:
        raise SensorConfigError("sensors.sync_tolerance must be >= 0 (s)")
    smoother = str(raw.get("smoother", "none"))
    if smoother not in SMOOTHERS:
        raise SensorConfigError(f"sensors.smoother {smoother!r}: choose one of {SMOOTHERS}")
    return SensorConfig(mounts, est, ekf, comp, tol, smoother)


def parse_markers(raw: Mapping[str, Any] | None) -> MarkerMap:
    """Validate the ``markers:`` section (see :class:`MarkerMap`)."""
    try:
        return MarkerMap.from_config(raw)
    except MarkerError as exc:
        raise SensorConfigError(str(exc)) from exc


def validate_sections(raw: Mapping[str, Any]) -> None:
    """Check the ``sensors``/``markers`` sections and ``kinematics.source`` of a config."""
    parse_sensors(raw.get("sensors"))
    parse_markers(raw.get("markers"))


def _flagged(cov: Any) -> bool:
    c = np.asarray(cov, dtype=float)
    return c.size > 0 and c[0] == -1.0


def _vec(v: Any) -> np.ndarray:
    return np.array([v.x, v.y, v.z], dtype=float)


@dataclass
class _SensorSamples:
    """The used samples of one sensor, as arrays once gathered (NaN rows: field absent)."""

    t: list[np.ndarray] = field(default_factory=list)
    order: list[np.ndarray] = field(default_factory=list)  # bag time (ns) of each
    gyro: list[np.ndarray] = field(default_factory=list)
    accel: list[np.ndarray] = field(default_factory=list)
    quat: list[np.ndarray] = field(default_factory=list)

    def add(self, t: np.ndarray, order: np.ndarray, gyro: np.ndarray, accel: np.ndarray,
            quat: np.ndarray) -> None:
        """Samples (n,) with their fields (n, 3), (n, 3), (n, 4)."""
        self.t.append(t)
        self.order.append(order)
        self.gyro.append(gyro)
        self.accel.append(accel)
        self.quat.append(quat)


def _none_as_nan(v: np.ndarray | None, n: int) -> np.ndarray:
    """``v``, or ``n`` NaN when it is None."""
    return np.full(n, np.nan) if v is None else v


@dataclass
class ImuCollector:
    """Validates ``/imu/<segment>`` messages; groups them into fusion steps."""

    stats: InputStats
    segments: set[str] | None  # mounted segments (None: accept any known segment)
    guards: dict[str, StampGuard] = field(default_factory=dict)
    reject_implausible: bool = False  # reject samples beyond plausibility's IMU ranges
    accel_norms: dict[str, list[float]] = field(default_factory=dict)  # sum, count per segment
    sensors: dict[str, _SensorSamples] = field(default_factory=dict)  # by segment, first seen

    def _segment(self, topic: str, n: int = 1) -> str | None:
        """The topic's segment, or None with its samples rejected."""
        st = self.stats
        seg = topics.segment_of_imu_topic(topic) or ""
        trunk = seg in TRUNK_SEGMENT_JOINT and self.segments is not None and seg in self.segments
        if seg not in topics.IMU_SEGMENTS and not trunk:
            st.reject(topic, "unknown segment", n)
            return None
        if self.segments is not None and seg not in self.segments:
            st.reject(topic, f"no mounting in config (sensors.imu.{seg})", n)
            return None
        return seg

    def add(self, topic: str, t: float, msg: Any, order: int = 0) -> None:
        """Validate one Imu message (used or counted as rejected) and keep it; ``order``: its
        bag time (ns), which orders samples of equal stamps.
        """
        r = self.validate(topic, t, msg)
        if r is not None:
            seg = topics.segment_of_imu_topic(topic) or ""
            self.sensors.setdefault(seg, _SensorSamples()).add(
                np.array([t]), np.array([order], np.int64), _none_as_nan(r.gyro, 3)[None],
                _none_as_nan(r.accel, 3)[None], _none_as_nan(r.orientation, 4)[None])

    def validate(self, topic: str, t: float, msg: Any) -> ImuReading | None:
        """Validate one Imu message: its reading when used, None when rejected (counted)."""
        st = self.stats
        st.received[topic] += 1
        seg = self._segment(topic)
        if seg is None:
            return None
        gyro = None if _flagged(msg.angular_velocity_covariance) else _vec(msg.angular_velocity)
        accel = (
            None if _flagged(msg.linear_acceleration_covariance) else _vec(msg.linear_acceleration)
        )
        quat = None
        if not _flagged(msg.orientation_covariance):
            o = msg.orientation
            quat = np.array([o.x, o.y, o.z, o.w], dtype=float)
            if not np.all(np.isfinite(quat)) or abs(np.linalg.norm(quat) - 1.0) > 1e-3:
                st.notes[f"{topic}: invalid orientation dropped"] += 1
                quat = None
        if gyro is not None and not np.all(np.isfinite(gyro)):
            st.notes[f"{topic}: non-finite angular velocity dropped"] += 1
            gyro = None
        if accel is not None and not np.all(np.isfinite(accel)):
            st.notes[f"{topic}: non-finite acceleration dropped"] += 1
            accel = None
        if gyro is None and accel is None:
            st.reject(topic, "neither angular velocity nor acceleration usable")
            return None
        outside = plausibility.imu_outside(gyro, accel)
        if outside:
            if self.reject_implausible:
                st.reject(topic, outside)
                return None
            st.notes[f"{topic}: {outside.replace('(kinematics.implausible)', '(used)')}"] += 1
        reason = self.guards.setdefault(topic, StampGuard()).check(t)
        if reason:
            st.reject(topic, reason)
            return None
        st.used[topic] += 1
        if accel is not None:
            acc = self.accel_norms.setdefault(seg, [0.0, 0])
            acc[0] += float(np.sqrt(accel @ accel))
            acc[1] += 1
        return ImuReading(gyro, accel, quat)

    def add_many(self, topic: str, t: np.ndarray, order: np.ndarray,
                 fields: Mapping[str, np.ndarray]) -> bool:
        """:meth:`add` over a whole topic at once (``fields``: the decoded Imu arrays):
        True when every sample is used with the same fields present (finite values,
        plausible, accepted stamps), else False with nothing counted (add them one by one).
        """
        n = t.size
        seg = topics.segment_of_imu_topic(topic) or ""
        if not n:
            return True
        if not self._segment_known(seg):
            self.stats.received[topic] += n
            self._segment(topic, n)  # counts them rejected
            return True
        flags = [fields[f"{k}_covariance"][:, 0] == -1.0
                 for k in ("angular_velocity", "linear_acceleration", "orientation")]
        if any(f.any() and not f.all() for f in flags):
            return False
        gyro, accel, quat = (
            None if f[0] else np.column_stack([fields[f"{k}.{a}"] for a in axes])
            for f, k, axes in zip(flags, ("angular_velocity", "linear_acceleration",
                                          "orientation"), ("xyz", "xyz", "xyzw"), strict=True))
        for v in (gyro, accel, quat):
            if v is not None and not np.all(np.isfinite(v)):
                return False
        if gyro is None and accel is None:
            return False
        if quat is not None and np.any(np.abs(np.linalg.norm(quat, axis=1) - 1.0) > 1e-3):
            return False
        if gyro is not None and np.any(np.einsum("ij,ij->i", gyro, gyro)
                                       > plausibility.MAX_GYRO**2):
            return False
        if accel is not None and np.any(np.einsum("ij,ij->i", accel, accel)
                                        > plausibility.MAX_ACCEL**2):
            return False
        guard = self.guards.setdefault(topic, StampGuard())
        if not guard.accepts_all(t):
            return False
        st = self.stats
        st.received[topic] += n
        st.used[topic] += n
        nan3 = np.full((n, 3), np.nan)
        self.sensors.setdefault(seg, _SensorSamples()).add(
            t.copy(), np.asarray(order, np.int64), nan3 if gyro is None else gyro,
            nan3 if accel is None else accel, np.full((n, 4), np.nan) if quat is None else quat)
        if accel is not None:
            acc = self.accel_norms.setdefault(seg, [0.0, 0])
            acc[0] = sum(np.sqrt(np.einsum("ij,ij->i", accel, accel)).tolist(), acc[0])
            acc[1] += n
        return True

    def _segment_known(self, seg: str) -> bool:
        """Whether a topic of ``seg`` is taken (mounted, or any known segment)."""
        trunk = seg in TRUNK_SEGMENT_JOINT and self.segments is not None and seg in self.segments
        if seg not in topics.IMU_SEGMENTS and not trunk:
            return False
        return self.segments is None or seg in self.segments

    def steps(self, tolerance: float) -> ImuStepList:
        """Fusion steps of every sample in stamp order (:class:`ImuSteps`; samples of equal
        stamps in bag order, then by sensor).
        """
        return ImuStepList.group(self.sensors, tolerance)


class ImuStepList(Sequence[tuple[float, dict[str, ImuReading]]]):
    """Fusion steps kept as arrays: step ``k`` is ``(t, {segment: ImuReading})``, built when
    asked for (the readings are views into the arrays).
    """

    def __init__(self, segments: list[str], t: np.ndarray, start: np.ndarray,
                 seg: np.ndarray, values: np.ndarray) -> None:
        """``t`` (M,) step stamps; samples ``start[k]:start[k + 1]`` of step k; per sample
        its sensor index ``seg`` and ``values`` (n, 10): gyro, accel, quaternion (NaN: absent).
        """
        self.segments = segments
        self.t = t
        self.start = start
        self.seg = seg
        self.values = values
        self._has = ~np.isnan(values[:, [0, 3, 6]])  # gyro, accel, orientation present

    @classmethod
    def group(cls, sensors: Mapping[str, _SensorSamples], tolerance: float) -> ImuStepList:
        """Sort every sensor's samples by stamp and group them as :class:`ImuSteps`."""
        names = list(sensors)
        parts = [(np.concatenate(s.t), np.concatenate(s.order),
                  np.concatenate([np.concatenate(s.gyro), np.concatenate(s.accel),
                                  np.concatenate(s.quat)], axis=1))
                 for s in sensors.values()]
        if not parts:
            return cls([], np.zeros(0), np.zeros(1, np.intp), np.zeros(0, np.intp),
                       np.zeros((0, 10)))
        t = np.concatenate([p[0] for p in parts])
        order = np.concatenate([p[1] for p in parts])
        seg = np.concatenate([np.full(len(p[0]), i, np.intp) for i, p in enumerate(parts)])
        values = np.concatenate([p[2] for p in parts])
        idx = np.lexsort((seg, order, t))
        t, seg, values = t[idx], seg[idx], values[idx]
        starts: list[int] = []
        pend = -np.inf
        members = 0
        for i, (tk, sk) in enumerate(zip(t.tolist(), seg.tolist(), strict=True)):
            bit = 1 << sk
            if starts and tk - pend <= tolerance and not members & bit:
                members |= bit
            else:
                starts.append(i)
                pend, members = tk, bit
        start = np.array([*starts, len(t)], np.intp)
        return cls(names, t[start[:-1]], start, seg, values)

    def __len__(self) -> int:
        return len(self.t)

    @property
    def has_gyro(self) -> bool:
        """Whether any sample carries an angular velocity."""
        return bool(self._has[:, 0].any())

    def present(self) -> set[str]:
        """The segments with a sample."""
        return {self.segments[i] for i in np.unique(self.seg).tolist()}

    def missing_counts(self, mounted: Iterable[str]) -> dict[str, int]:
        """Per mounted segment, the steps without it."""
        counts = np.zeros(len(self.segments), np.int64)
        np.add.at(counts, self.seg, 1)  # each sensor at most once a step
        index = {s: i for i, s in enumerate(self.segments)}
        return {s: len(self) - (int(counts[index[s]]) if s in index else 0) for s in mounted}

    def _step(self, k: int) -> tuple[float, dict[str, ImuReading]]:
        out = {}
        v, has = self.values, self._has
        for i in range(int(self.start[k]), int(self.start[k + 1])):
            g, a, o = has[i]
            row = v[i]
            out[self.segments[self.seg[i]]] = ImuReading(row[0:3] if g else None,
                                                         row[3:6] if a else None,
                                                         row[6:10] if o else None)
        return float(self.t[k]), out

    @overload
    def __getitem__(self, k: int) -> tuple[float, dict[str, ImuReading]]: ...

    @overload
    def __getitem__(self, k: slice) -> list[tuple[float, dict[str, ImuReading]]]: ...

    def __getitem__(self, k: int | slice) -> Any:
        if isinstance(k, slice):
            return [self._step(i) for i in range(*k.indices(len(self)))]
        if k < 0:
            k += len(self)
        if not 0 <= k < len(self):
            raise IndexError(k)
        return self._step(k)

    def __iter__(self) -> Iterator[tuple[float, dict[str, ImuReading]]]:
        for k in range(len(self)):
            yield self._step(k)


def note_missing(stats: InputStats, readings: Mapping[str, Any], mounted: Iterable[str]
                 ) -> None:
    """Count one fusion step fused without each mounted sensor absent from ``readings``
    (a sample lost or rejected), offline and live alike.
    """
    for seg in mounted:
        if seg not in readings:
            stats.notes[f"{topics.imu(seg)}: fusion steps without this sensor"] += 1


ImuStep = tuple[float, dict[str, ImuReading], Any]
"""A fusion step: first stamp, readings by segment, and what the caller attached to it."""


@dataclass
class ImuSteps:
    """IMU readings grouped into fusion steps one reading at a time, offline and live:
    readings within ``tolerance`` s of a step's first stamp join it, one per sensor (a second
    reading of the same sensor starts a new step). With ``complete`` (live: the number of
    mounted sensors) a step is done as soon as it has that many readings.
    """

    tolerance: float
    complete: int | None = None
    pending: ImuStep | None = None

    def add(self, t: float, seg: str, reading: ImuReading, meta: Any = None) -> list[ImuStep]:
        """Add one reading (``meta``: kept with the step it starts); the steps it closes."""
        done: list[ImuStep] = []
        p = self.pending
        if p is not None and t - p[0] <= self.tolerance and seg not in p[1]:
            p[1][seg] = reading
        else:
            if p is not None:
                done.append(p)
            self.pending = p = (t, {seg: reading}, meta)
        if self.complete is not None and len(p[1]) == self.complete:
            done.append(p)
            self.pending = None
        return done

    def flush(self) -> ImuStep | None:
        """The open step, closed (None if there is none)."""
        p, self.pending = self.pending, None
        return p


@dataclass
class MarkerCollector:
    """Validates marker frames (MarkerSet or mocap4r2 Markers) into (T, M, 3) arrays."""

    stats: InputStats
    mmap: MarkerMap
    guard: StampGuard = field(default_factory=StampGuard)
    t: list[float] = field(default_factory=list)
    frames: list[np.ndarray] = field(default_factory=list)
    restarts: dict[int, str] = field(default_factory=dict)  # frame -> clock jump before it

    def add(self, topic: str, msgtype: str, t: float, msg: Any) -> None:
        """Validate one frame; unknown names are ignored, absent map markers are NaN."""
        st = self.stats
        st.received[topic] += 1
        if msgtype == MARKER_SET:
            names = list(msg.names)
            pts = list(msg.positions)
            if len(names) != len(pts):
                st.reject(topic, "names/positions length mismatch")
                return
            pos = {n: (p.x, p.y, p.z) for n, p in zip(names, pts, strict=True)}
        else:
            pos = {m.marker_name: (m.translation.x, m.translation.y, m.translation.z)
                   for m in msg.markers}  # fmt: skip
        frame = np.array([pos.get(n, (np.nan,) * 3) for n in self.mmap.names], dtype=float)
        if not np.isfinite(frame).any():
            st.reject(topic, "no visible marker of the map")
            return
        reason = self.guard.check(t)
        if reason:
            st.reject(topic, reason)
            return
        st.used[topic] += 1
        if self.guard.resumed:
            self.restarts[len(self.t)] = self.guard.resumed
        self.t.append(t)
        self.frames.append(frame)


@dataclass
class ImuTrial:
    """IMU fusion steps of a bag and how to turn them into estimates."""

    steps: Sequence[tuple[float, dict[str, ImuReading]]]
    config: SensorConfig
    mounts: dict[str, Mount]

    def estimator(self, biped: Biped) -> Any:
        """The configured estimator (accelerometer-only when no sample carries a gyro)."""
        cfg = self.config
        steps = self.steps
        has_gyro = (steps.has_gyro if isinstance(steps, ImuStepList)
                    else any(r.gyro is not None for _, rs in steps for r in rs.values()))
        if cfg.estimator == "complementary":
            return ComplementaryFilter(biped, self.mounts, cfg.complementary)
        if cfg.estimator == "accel_only" or not has_gyro:
            return AccelOnlyEKF(biped, self.mounts, cfg.ekf)
        return ChainEKF(biped, self.mounts, cfg.ekf)

    def estimate(
        self, biped: Biped, progress: Callable[[range], Any] | None = None
    ) -> tuple[list[Estimate], list[str]]:
        """Run the estimator causally over every step, then (``smoother: rts``, EKF only)
        the Rauch-Tung-Striebel pass.
        """
        est = self.estimator(biped)
        chain = est.ekf if isinstance(est, AccelOnlyEKF) else est
        rts = self.config.smoother == "rts" and isinstance(chain, ChainEKF)
        if rts:
            chain.keep_history = True
        it = progress(range(len(self.steps))) if progress else range(len(self.steps))
        if rts:  # the smoother gives the estimates: the causal ones are not kept
            for k in it:
                est.step(*self.steps[k])
            out: list[Estimate] = []
        else:
            out = [est.step(*self.steps[k]) for k in it]
        kind = type(est).__name__
        notes = [f"kinematics from {len(self.mounts)} IMUs by {kind} (causal, per sample)"]
        if isinstance(chain, ChainEKF) and chain.reset_times:
            when = ", ".join(f"{s} at {t:.2f} s" for t, s in chain.reset_times[:5])
            more = "" if len(chain.reset_times) <= 5 else ", ..."
            notes.append(
                f"warning: chain EKF re-initialised {len(chain.reset_times)}x after its "
                f"innovations diverged ({when}{more})"
            )
        if rts:
            out = chain.smooth()
            notes.append("sensors.smoother rts: EKF estimates refined by the RTS pass")
        elif self.config.smoother == "rts":
            notes.append(f"sensors.smoother rts needs an EKF estimator: {kind} not smoothed")
        return out, notes


@dataclass
class SensorInputs:
    """Per-bag collectors selected by ``kinematics.source``; fed by ``load_trial``."""

    source: str
    stats: InputStats
    sensors: SensorConfig
    mmap: MarkerMap
    imu: ImuCollector | None = None
    markers: MarkerCollector | None = None

    @classmethod
    def create(cls, cfg: Any, stats: InputStats) -> SensorInputs | None:
        """Collectors for ``cfg`` (a PipelineConfig), or None for joint-state input."""
        source = getattr(cfg, "kinematics_source", "joint_states")
        if source == "joint_states":
            return None
        sc = parse_sensors(getattr(cfg, "sensors", None))
        mm = parse_markers(getattr(cfg, "markers", None))
        out = cls(source, stats, sc, mm)
        if source == "imu":
            out.imu = ImuCollector(stats, set(sc.mounts) or None, reject_implausible=getattr(
                cfg, "kinematics_implausible", "warn") == "reject")
        else:
            out.markers = MarkerCollector(stats, mm)
        return out

    def accept(self, m: Any) -> bool:
        """Take a bag message if it is an input of this source (True when taken)."""
        if self.imu is not None and m.msgtype == IMU and m.topic.startswith(topics.IMU_PREFIX):
            self.imu.add(m.topic, m.stamp, m.msg, getattr(m, "log_ns", 0))
            return True
        if (
            self.markers is not None
            and m.topic == topics.MOCAP_MARKERS
            and m.msgtype in (MARKER_SET, MOCAP4R2)
        ):
            self.markers.add(m.topic, m.msgtype, m.stamp, m.msg)
            return True
        return False

    def finish(self, biped: Biped) -> tuple[np.ndarray, np.ndarray, ImuTrial | None]:
        """(stamps, measured coordinates (T, 9), IMU trial or None)."""
        if self.imu is not None:
            steps = self.imu.steps(self.sensors.sync_tolerance)
            mounts = self.sensors.mounts
            if not mounts:
                segs = sorted(steps.present())
                mounts = default_mounts(biped, segs)
                self.stats.notes["sensors.imu: no mountings in config, defaults used"] += 1
            for seg, n in steps.missing_counts(mounts).items():
                if n:  # as note_missing step by step
                    self.stats.notes[f"{topics.imu(seg)}: fusion steps without this sensor"] += n
            for seg, (total, count) in sorted(self.imu.accel_norms.items()):
                warn = plausibility.accel_unit_warning(topics.imu(seg), total / count)
                if warn:
                    self.stats.notes[warn] += 1
            t = steps.t.copy()
            z = np.full((t.size, len(COORDINATES)), np.nan)
            return t, z, ImuTrial(steps, self.sensors, mounts)
        assert self.markers is not None
        mc = self.markers
        t = np.array(mc.t)
        if not mc.frames:
            return t, np.empty((0, len(COORDINATES))), None
        z, filled = reconstruct_trial(self.mmap, t, self.mmap.names, np.array(mc.frames))
        if filled:
            self.stats.notes[f"{topics.MOCAP_MARKERS}: marker samples gap-filled"] += filled
        missing = int(np.sum(~np.isfinite(z).all(axis=1)))
        if missing:
            self.stats.notes[f"{topics.MOCAP_MARKERS}: frames with a coordinate occluded"] += (
                missing
            )
        return t, z, None


# --- synthesis (exo synth) -------------------------------------------------------------


@dataclass(frozen=True)
class SynthSensors:
    """What ``exo synth`` adds: IMUs (segments, rate, accelerometer-only, orientation,
    noise) and markers (rate, noise, occlusion gaps).
    """

    imu_segments: tuple[str, ...] = ()
    imu_rate: float = 200.0
    accel_only: bool = False
    imu_orientation: bool = False
    gyro_std: float = 0.01
    gyro_bias_std: float = 0.005
    accel_std: float = 0.05
    accel_bias_std: float = 0.05
    orientation_deg: float = 1.0
    markers: bool = False
    marker_rate: float = 100.0
    marker_noise_mm: float = 1.0
    occlusions: int = 0
    marker_placement_mm: float = 0.0  # exo_sim.marker_artefacts: placement error std
    marker_skin_mm: float = 0.0  # and soft-tissue motion per rad of the driving joint


def sensor_config(biped: Biped, s: SynthSensors) -> dict[str, Any]:
    """The ``sensors`` section matching a synthetic bag's mountings."""
    mounts = default_mounts(biped, s.imu_segments)
    return {"imu": {seg: m.to_config() for seg, m in mounts.items()}}


def synth_sensor_events(
    writer: Any,
    s: SynthSensors,
    subject: Subject,
    biped: Biped,
    kin: TrialKinematics,
    duration: float,
    seed: int,
) -> Iterator[tuple[float, Callable[[], None]]]:
    """Time-stamped write actions for the synthetic sensor messages (merge them in time)."""
    from exo_sim.imu import ImuNoise, simulate_imus  # synthesis only

    rng = np.random.default_rng(seed + 7919)
    events: list[tuple[float, Callable[[], None]]] = []
    if s.imu_segments:
        mounts = default_mounts(biped, s.imu_segments)
        noise = ImuNoise(
            s.gyro_std, s.gyro_bias_std, s.accel_std, s.accel_bias_std, s.orientation_deg
        )
        st = simulate_imus(biped, kin, mounts, duration, s.imu_rate, noise, rng)
        for k, t in enumerate(st.t):
            for i, seg in enumerate(st.segments):
                events.append((float(t), _imu_writer(writer, s, st, k, i, seg, noise)))
    if s.markers:
        from exo_sim import marker_artefacts as ma  # synthesis only

        mmap = MarkerMap()
        layout = helen_hayes_layout(biped, mmap, subject.hip_separation)
        t_m = np.arange(round(duration * s.marker_rate)) / s.marker_rate
        q = kin.coordinates(t_m)
        if s.marker_placement_mm > 0 or s.marker_skin_mm > 0:  # own stream: noise unchanged
            art = np.random.default_rng(seed + 104729)
            layout = ma.misplaced(layout, s.marker_placement_mm, art)
            skin = ma.skin_offsets(layout, q, s.marker_skin_mm, art)
            model = MarkerModel(biped, layout)
            xyz = np.array([model.positions(qq, d) for qq, d in zip(q, skin, strict=True)])
        else:
            model = MarkerModel(biped, layout)
            xyz = np.array([model.positions(qq) for qq in q])
        xyz += rng.normal(0.0, s.marker_noise_mm * 1e-3, xyz.shape)
        for _ in range(s.occlusions):
            j = int(rng.integers(len(model.names)))
            n = int(rng.integers(3, max(4, round(0.3 * s.marker_rate))))
            k0 = int(rng.integers(0, max(1, t_m.size - n)))
            xyz[k0 : k0 + n, j] = np.nan
        for k, t in enumerate(t_m):
            events.append((float(t), _marker_writer(writer, model.names, t, xyz[k])))
    events.sort(key=lambda e: e[0])
    yield from events


def _imu_writer(
    w: Any, s: SynthSensors, st: Any, k: int, i: int, seg: str, noise: Any
) -> Callable[[], None]:
    def write() -> None:
        msg = w.new(IMU)
        msg.header.frame_id = f"imu_{seg}"
        a, g, o = st.accel[k, i], st.gyro[k, i], st.orientation[k, i]
        la, av, ori = msg.linear_acceleration, msg.angular_velocity, msg.orientation
        la.x, la.y, la.z = (float(v) for v in a)
        msg.linear_acceleration_covariance = np.diag([noise.accel_std**2] * 3).ravel()
        if s.accel_only:
            msg.angular_velocity_covariance = np.array([-1.0] + [0.0] * 8)
        else:
            av.x, av.y, av.z = (float(v) for v in g)
            msg.angular_velocity_covariance = np.diag([noise.gyro_std**2] * 3).ravel()
        if s.imu_orientation and not s.accel_only:
            ori.x, ori.y, ori.z, ori.w = (float(v) for v in o)
            std = np.deg2rad(noise.orientation_deg)
            msg.orientation_covariance = np.diag([std**2] * 3).ravel()
        else:
            ori.w = 1.0
            msg.orientation_covariance = np.array([-1.0] + [0.0] * 8)
        w.write(topics.imu(seg), IMU, float(st.t[k]), msg)

    return write


def _marker_writer(w: Any, names: list[str], t: float, xyz: np.ndarray) -> Callable[[], None]:
    def write() -> None:
        msg = w.new(MARKER_SET)
        msg.header.frame_id = "world"
        msg.names = list(names)
        pts = []
        for p in xyz:
            pt = w.new(topics.POINT_MSG)
            pt.x, pt.y, pt.z = (float(v) for v in p)
            pts.append(pt)
        msg.positions = pts
        w.write(topics.MOCAP_MARKERS, MARKER_SET, float(t), msg)

    return write


def synth_sensors_from_args(args: Any) -> SynthSensors:
    """The :class:`SynthSensors` of parsed ``exo synth`` options."""
    segs = (
        tuple(topics.IMU_SEGMENTS)
        if args.imu == "all"
        else tuple(s for s in args.imu.split(",") if s)
    )
    bad = [s for s in segs if s not in topics.IMU_SEGMENTS]
    if bad:
        raise UsageError(f"--imu: unknown segments {bad}; known {list(topics.IMU_SEGMENTS)}")
    return SynthSensors(
        imu_segments=segs,
        imu_rate=args.imu_rate,
        accel_only=args.accel_only,
        imu_orientation=args.imu_orientation,
        gyro_std=args.gyro_noise,
        gyro_bias_std=args.gyro_bias,
        accel_std=args.accel_noise,
        accel_bias_std=args.accel_bias,
        markers=args.markers,
        marker_rate=args.marker_rate,
        marker_noise_mm=args.marker_noise,
        occlusions=args.occlusions,
        marker_placement_mm=args.marker_placement,
        marker_skin_mm=args.marker_skin,
    )


# --- accuracy against a synthetic bag's truth ------------------------------------------


def truth_errors(bag: Any, res: Any, skip: float = 0.0) -> dict[str, np.ndarray]:
    """Per-coordinate RMSE of q, qd, qdd (``COORDINATES`` order) and of the joint torques
    (``JOINTS`` order) of a processed bag against its ``/truth/*`` topics, over the frames
    whose stamps match a truth sample and are at least ``skip`` s after the first.
    """
    truth: dict[float, tuple[np.ndarray, ...]] = {}
    for m in read_bag(bag, [topics.TRUTH_ESTIMATE]):
        idx = [list(m.msg.name).index(c) for c in COORDINATES]
        msg = m.msg
        truth[round(m.stamp, 6)] = tuple(
            np.asarray(getattr(msg, f))[idx] for f in ("position", "velocity", "acceleration")
        )
    tau: dict[float, np.ndarray] = {}
    joints = [c for c in COORDINATES if c not in ("pelvis_x", "pelvis_z", "pelvis_tilt")]
    for m in read_bag(bag, [topics.TRUTH_JOINT_TORQUES]):
        names = list(m.msg.name)
        tau[round(m.stamp, 6)] = np.array([m.msg.effort[names.index(j)] for j in joints])
    t0 = res.estimates[0].t if res.estimates else 0.0
    rows = []
    jidx = [COORDINATES.index(j) for j in joints]
    for k, e in enumerate(res.estimates):
        key = round(e.t, 6)
        if key in truth and key in tau and e.t - t0 >= skip:
            tq, tqd, tqdd = truth[key]
            rows.append((e.q - tq, e.qd - tqd, e.qdd - tqdd, res.tau[k, jidx] - tau[key]))
    if not rows:
        raise ValueError("no estimate matches a truth sample")
    out = {}
    for name, i in (("q", 0), ("qd", 1), ("qdd", 2), ("tau", 3)):
        err = np.array([r[i] for r in rows])
        out[name] = np.sqrt(np.nanmean(err**2, axis=0))
    out["frames"] = np.array([len(rows)])
    return out
