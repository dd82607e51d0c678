"""Step functions shared by the offline pipeline and the live nodes (no rclpy here).

Each input sample is either used or counted as rejected with a reason in :class:`InputStats`.
"""

from __future__ import annotations

import math
import struct
from bisect import bisect_left
from collections import Counter, defaultdict
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from exo_core.errors import ExoError
from exo_core.names import COORDINATES
from exo_dynamics.inverse_dynamics import InverseDynamics, TorqueResult
from exo_dynamics.model import Biped
from exo_msgs_py import topics
from exo_msgs_py.convert import ESTIMATE_FIELDS
from exo_pipeline import plausibility
from exo_sensors.imu_model import GRAVITY
from exo_sensors.joint_filter import (
    START_ACC_VAR,
    Estimate,
    FilterSettings,
    KalmanBank,
    steady_acc_variance,
)

if TYPE_CHECKING:
    from exo_io.config import PipelineConfig

TRANSLATIONS = ("pelvis_x", "pelvis_z")
_NO_MEASUREMENT = np.full(len(COORDINATES), np.nan)  # copied per sample


def all_finite(*arrays: np.ndarray) -> bool:
    """Every value of every array is finite (``np.isfinite`` and a count: no Python-level
    ``ndarray.all`` wrapper; a live per-frame check).
    """
    return all(np.count_nonzero(np.isfinite(a)) == np.size(a) for a in arrays)


INPUT_ERRORS: tuple[type[BaseException], ...] = (ExoError, struct.error, UnicodeDecodeError)
"""Exceptions that mean the sample was bad; anything else a handler raises is a bug."""


def is_input_error(exc: BaseException) -> bool:
    """Whether ``exc`` blames the input (counted as bad input) rather than the code."""
    return isinstance(exc, INPUT_ERRORS)


@dataclass
class InputStats:
    """Per topic: samples received, used, and rejected by reason."""

    received: Counter[str] = field(default_factory=Counter)
    used: Counter[str] = field(default_factory=Counter)
    rejected: defaultdict[str, Counter[str]] = field(default_factory=lambda: defaultdict(Counter))
    notes: Counter[str] = field(default_factory=Counter)  # values dropped inside used samples
    internal: Counter[str] = field(default_factory=Counter)  # handler bugs, by exception type

    def reject(self, topic: str, reason: str, n: int = 1) -> None:
        """Count ``n`` samples of ``topic`` rejected for ``reason``."""
        self.rejected[topic][reason] += n

    def n_rejected(self, topic: str) -> int:
        """Total rejected samples of a topic."""
        return sum(self.rejected[topic].values())

    def counts(self, topic: str) -> tuple[int, int, int]:
        """(received, used, rejected) of a topic, for :meth:`error`."""
        return self.received[topic], self.used[topic], self.n_rejected(topic)

    def error(self, topic: str, exc: BaseException, before: tuple[int, int, int]) -> None:
        """Count one sample whose handling raised ``exc``, given :meth:`counts` from before
        it: received once, and rejected once (a use already counted is taken back).
        """
        received, used, rejected = before
        if self.received[topic] == received:
            self.received[topic] += 1
        if self.n_rejected(topic) > rejected:
            return  # the handler rejected it, then failed
        if self.used[topic] > used:
            self.used[topic] -= 1
        if is_input_error(exc):
            self.reject(topic, f"error: {type(exc).__name__}")
        else:
            self.internal[type(exc).__name__] += 1
            self.reject(topic, f"internal error: {type(exc).__name__}")

    def topics(self) -> list[str]:
        """Every topic seen."""
        return sorted(set(self.received) | set(self.rejected))

    def table(self) -> list[str]:
        """Lines of a received / used / rejected table, one row per topic, reasons last."""
        lines = [f"{'input topic':<34}{'received':>10}{'used':>8}{'rejected':>10}  reasons"]
        for topic in self.topics():
            reasons = ", ".join(f"{r}: {n}" for r, n in self.rejected[topic].items())
            lines.append(
                f"{topic:<34}{self.received[topic]:>10}{self.used[topic]:>8}"
                f"{self.n_rejected(topic):>10}  {reasons}"
            )
        return lines

    def rejected_since(self, before: Mapping[str, Mapping[str, int]]) -> dict[str, Counter[str]]:
        """Rejections per topic and reason added since the snapshot ``before``."""
        out: dict[str, Counter[str]] = {}
        for topic, reasons in self.rejected.items():
            new = Counter({r: n - before.get(topic, {}).get(r, 0) for r, n in reasons.items()})
            new = +new  # drop the zero counts
            if new:
                out[topic] = new
        return out

    def snapshot(self) -> dict[str, dict[str, int]]:
        """The rejections so far, for :meth:`rejected_since`."""
        return {t: dict(r) for t, r in self.rejected.items()}


@dataclass
class StampGuard:
    """Rejects out-of-order, duplicate and far-ahead stamps of one stream, and cannot be
    poisoned by one bad stamp: a stamp more than ``horizon`` s after the last accepted one is
    rejected alone, unless ``confirm`` samples in a row agree on the new time (each within
    ``horizon`` of the one before): then the stream did jump, and the new time is taken
    (``jumps`` counts it). A stamp before the last accepted one is rejected; more than
    ``tolerance`` s before it is named a clock jump back. ``resumed`` names, for the stamp
    just accepted, a jump the stream made before it (ahead, or back: the samples between
    were rejected), else None: the data before and after do not join.
    """

    last: float | None = None
    horizon: float = 5.0
    tolerance: float = 0.5
    confirm: int = 3
    jumps: int = 0
    resumed: str | None = None
    _ahead: list[float] = field(default_factory=list, repr=False)
    _back: int = field(default=0, repr=False)

    def check(self, t: float) -> str | None:
        """Return a rejection reason, or None (and remember ``t``) when ``t`` is new."""
        if not math.isfinite(t):
            return "non-finite stamp"
        last = self.last
        if last is not None:
            if t == last:
                return "duplicate stamp"
            if t < last:
                if last - t > self.tolerance:
                    self._back += 1
                    return "clock jumped back (stamp before the stream's time)"
                return "out-of-order stamp"
            if t - last > self.horizon:
                ahead = self._ahead
                if ahead and not 0.0 < t - ahead[-1] <= self.horizon:
                    ahead.clear()
                ahead.append(t)
                if len(ahead) < self.confirm:
                    return f"stamp more than {self.horizon:g} s ahead of the stream"
                ahead.clear()
                self.jumps += 1
                self.resumed = f"clock jumped ahead {t - last:.3f} s"
                self._ahead.clear()
                self.last = t
                self._back = 0
                return None
        self._ahead.clear()
        self.resumed = None
        if self._back:
            self.resumed = f"clock jumped back ({self._back} samples rejected before)"
            self._back = 0
        self.last = t
        return None

    def accepts_all(self, t: np.ndarray) -> bool:
        """True, with ``t`` (s, in order) taken as :meth:`check` would take each, when every
        stamp is accepted: finite, rising, none more than ``horizon`` after the one before
        (or the last accepted). False, with nothing changed, otherwise.
        """
        if not t.size:
            return True
        first = np.diff(t, prepend=t[0] if self.last is None else self.last)
        if self.last is None:
            first[0] = 1.0  # the first stamp of a stream is taken when finite
        if not (np.all(np.isfinite(t)) and np.all(first > 0.0)
                and np.all(first <= self.horizon)):
            return False
        self._ahead.clear()
        self.resumed, self._back = None, 0
        self.last = float(t[-1])
        return True


@dataclass
class JointInput:
    """Maps JointState name/position arrays onto ``COORDINATES`` and validates them."""

    topic: str
    stats: InputStats
    guard: StampGuard = field(default_factory=StampGuard)
    reject_implausible: bool = False  # reject samples with an angle outside anatomy
    # name tuple -> (message indices, coordinate indices, unknown names); None: duplicates
    _maps: dict[tuple[str, ...], tuple[np.ndarray, np.ndarray, list[str]] | None] = field(
        default_factory=dict, repr=False
    )

    def _map(self, names: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray, list[str]] | None:
        if names not in self._maps:
            if len(self._maps) > 64:
                self._maps.clear()
            index = {c: i for i, c in enumerate(COORDINATES)}
            cols = np.array([j for j, n in enumerate(names) if n in index], int)
            rows = np.array([index[n] for n in names if n in index], int)
            unknown = [n for n in names if n not in index]
            self._maps[names] = None if len(set(names)) < len(names) else (cols, rows, unknown)
        return self._maps[names]

    def parse(
        self, t: float, names: Sequence[str], positions: Sequence[float]
    ) -> np.ndarray | None:
        """Return the 9-vector of measured coordinates (NaN = not measured) or None when the
        sample is rejected (the reason is counted).
        """
        st = self.stats
        st.received[self.topic] += 1
        if len(names) != len(positions):
            st.reject(self.topic, "name/position length mismatch")
            return None
        z = _NO_MEASUREMENT.copy()
        mapping = self._map(names if isinstance(names, tuple) else tuple(names))
        if mapping is None:  # a repeated name: the last finite value wins, in order
            index = {c: i for i, c in enumerate(COORDINATES)}
            for name, val in zip(names, positions, strict=True):
                i = index.get(name)
                if i is None:
                    st.notes[f"{self.topic}: unknown joint name {name!r} ignored"] += 1
                elif not np.isfinite(val):
                    st.notes[f"{self.topic}: non-finite {name} value dropped"] += 1
                else:
                    z[i] = val
        else:
            cols, rows, unknown = mapping
            for name in unknown:
                st.notes[f"{self.topic}: unknown joint name {name!r} ignored"] += 1
            vals = np.asarray(positions, float)[cols]
            ok = np.isfinite(vals)
            if ok.all():
                z[rows] = vals
            else:
                for j in cols[~ok]:
                    st.notes[f"{self.topic}: non-finite {names[j]} value dropped"] += 1
                z[rows[ok]] = vals[ok]
        if not np.count_nonzero(np.isfinite(z)):
            st.reject(self.topic, "no finite known coordinate")
            return None
        if self.reject_implausible:
            outside = plausibility.measured_outside(z)
            if outside:
                st.reject(self.topic, outside)
                return None
        reason = self.guard.check(t)
        if reason:
            st.reject(self.topic, reason)
            return None
        st.used[self.topic] += 1
        return z

    def parse_many(
        self, t: np.ndarray, names: Sequence[str], positions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, dict[int, str]]:
        """:meth:`parse` over a whole topic whose samples share ``names`` (``positions``:
        ``(N, len(names))``); (stamps, coordinates ``(M, 9)``) of the samples used, and the
        clock jumps before some of them (index -> ``StampGuard.resumed``). The same counts
        as :meth:`parse` sample by sample, which it falls back to unless every sample is
        used (finite values, accepted stamps).
        """
        names = tuple(names)
        mapping = self._map(names) if positions.shape[1:] == (len(names),) else None
        if mapping is not None and mapping[0].size and t.size:
            cols, rows, unknown = mapping
            vals = positions[:, cols]
            z = np.full((t.size, len(COORDINATES)), np.nan)
            z[:, rows] = vals
            # the stamp guard last: accepts_all takes the stamps when it returns True
            if (np.all(np.isfinite(vals))
                    and not (self.reject_implausible and plausibility.any_measured_outside(z))
                    and self.guard.accepts_all(t)):
                st = self.stats
                st.received[self.topic] += t.size
                for name in unknown:
                    st.notes[f"{self.topic}: unknown joint name {name!r} ignored"] += t.size
                st.used[self.topic] += t.size
                return t.copy(), z, {}
        kept: list[tuple[float, np.ndarray]] = []
        jumps: dict[int, str] = {}
        for tk, p in zip(t.tolist(), positions, strict=True):
            zk = self.parse(tk, names, p)
            if zk is not None:
                if self.guard.resumed:
                    jumps[len(kept)] = self.guard.resumed
                kept.append((tk, zk))
        return (np.array([tk for tk, _ in kept]),
                np.array([z for _, z in kept]).reshape(-1, len(COORDINATES)), jumps)


@dataclass
class PlateBuffer:
    """Time-ordered samples of one plate; linear interpolation at kinematic times."""

    name: str
    topic: str
    stats: InputStats
    max_gap: float = 0.05
    t: list[float] = field(default_factory=list)
    # force, moment (plate frame): tuples, or one (N, 6) array after a bulk add_many
    w: list[tuple[float, ...]] | np.ndarray = field(default_factory=list)
    guard: StampGuard = field(default_factory=StampGuard)
    max_force: float = math.inf  # N: a larger vertical force is implausible (units, mass)
    reject_implausible: bool = False  # reject such samples instead of warning

    def add(self, t: float, force: Sequence[float], moment: Sequence[float]) -> bool:
        """Append a sample; False (counted) when it is non-finite or its stamp is rejected
        (:class:`StampGuard`).
        """
        return self.add_wrench(t, (*force, *moment))

    def add_wrench(self, t: float, wrench: tuple[float, ...]) -> bool:
        """:meth:`add` with force and moment as one 6-tuple."""
        self.stats.received[self.topic] += 1
        if not all(map(math.isfinite, wrench)):
            self.stats.reject(self.topic, "non-finite wrench")
            return False
        if abs(wrench[2]) > self.max_force:
            what = (f"vertical force above {self.max_force:.0f} N (5 body weights): wrong "
                    "units or subject.mass?")
            if self.reject_implausible:
                self.stats.reject(self.topic, what)
                return False
            self.stats.notes[f"{self.topic}: {what} (used: grf.implausible: warn)"] += 1
        reason = self.guard.check(t)
        if reason:
            self.stats.reject(self.topic, reason)
            return False
        self.t.append(t)
        self._rows().append(wrench)
        self.stats.used[self.topic] += 1
        return True

    def add_many(self, t: np.ndarray, wrench: np.ndarray) -> None:
        """:meth:`add_wrench` over a whole topic (``wrench``: ``(N, 6)``), at array speed
        when every sample is taken, else sample by sample (the same counts either way).
        """
        if (t.size and np.all(np.isfinite(wrench))
                and not np.any(np.abs(wrench[:, 2]) > self.max_force)
                and self.guard.accepts_all(t)):
            self.stats.received[self.topic] += t.size
            if self.t:
                self._rows().extend(map(tuple, wrench.tolist()))
            else:
                self.w = np.array(wrench, np.float64)  # 48 bytes a sample, not a tuple
            self.t.extend(t.tolist())
            self.stats.used[self.topic] += t.size
            return
        for tk, w in zip(t.tolist(), wrench.tolist(), strict=True):
            self.add_wrench(tk, tuple(w))

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray] | None:
        """(force, moment) at time ``t``, linear between the bracketing samples; None when
        ``t`` is outside the samples or a bracketing sample is farther than ``max_gap``.
        """
        i = bisect_left(self.t, t)
        if i < len(self.t) and self.t[i] == t:
            w = np.array(self.w[i])
        elif 0 < i < len(self.t):
            t0, t1 = self.t[i - 1], self.t[i]
            if t - t0 > self.max_gap or t1 - t > self.max_gap:
                return None
            s = (t - t0) / (t1 - t0)
            w = (1.0 - s) * np.array(self.w[i - 1]) + s * np.array(self.w[i])
        else:
            return None
        return w[:3], w[3:]

    def ready(self, t: float) -> bool:
        """True when a sample at or after ``t`` exists (live: wait for it before ``at``)."""
        return bool(self.t) and self.t[-1] >= t

    def prune(self, before: float) -> None:
        """Drop samples older than the one preceding ``before`` (bounded memory live)."""
        i = bisect_left(self.t, before) - 1
        if i > 0:
            del self.t[:i], self._rows()[:i]

    def _rows(self) -> list[tuple[float, ...]]:
        """``w`` as a list of tuples (from the array of a bulk add, once)."""
        if isinstance(self.w, np.ndarray):
            self.w = list(map(tuple, self.w.tolist()))
        return self.w


@dataclass(frozen=True)
class Segment:
    """A stretch of kinematic frames filtered as one: where it starts and why."""

    start: float  # s, stamp of its first frame
    index: int  # its first frame among the frames stepped
    reason: str


@dataclass
class JointStateStep:
    """Measured coordinates in, the Kalman estimate out, the same offline and live.

    A new filter segment starts at the first frame, at ``restart`` (the stamp guard saw the
    clock jump) and after a stamp gap longer than ``settings.max_gap``: the bank is started
    afresh, so no derivative spans the gap (:class:`TorqueGate` then holds the torques back
    while it settles).
    """

    settings: FilterSettings
    keep_history: bool = False
    segments: list[Segment] = field(default_factory=list)
    banks: list[KalmanBank] = field(default_factory=list)  # one per segment (offline: RTS)
    frames: int = 0
    _last: float | None = field(default=None, repr=False)

    def step(self, t: float, z: np.ndarray, restart: str | None = None) -> Estimate:
        """Filter one frame."""
        last = self._last
        if last is None:
            restart = "start"
        elif restart is None and t - last > self.settings.max_gap:
            gap = self.settings.max_gap
            restart = f"stamp gap of {t - last:.3f} s (kinematics.max_gap {gap:g})"
        if restart is not None:
            self.segments.append(Segment(t, self.frames, restart))
            bank = new_estimator(self.settings, self.keep_history)
            self.banks = [*self.banks, bank] if self.keep_history else [bank]
        est = self.banks[-1].step(t, z)
        self._last = t
        self.frames += 1
        return est

    def summary(self) -> list[str]:
        """Lines for a summary: the segments after the first."""
        return [f"filter segment from {s.start:.3f} s: {s.reason}" for s in self.segments[1:]]


BRIDGE_STD_DEG = 2.0  # a coordinate whose position std exceeds this was bridged too long
SETTLE_FACTOR = 2.0  # a frame is settled once var(qdd) <= this x its steady state


@dataclass
class TorqueGate:
    """Torques only from settled, measured joint states; others are left out and counted.

    Two causes, each a frame whose torque would be made of something else than data:

    - bridged: a coordinate the filter only predicts (its samples missing) grows in
      variance; once its position std is above the larger of ``BRIDGE_STD_DEG`` and twice
      the measurement noise (scaled like the noise for the pelvis translations), the angles
      are extrapolated (with the default ``jerk_psd`` after a gap of about 0.12 s);
    - settling (``settling=True``, the causal filter): a coordinate's acceleration variance
      above ``SETTLE_FACTOR`` times the filter's steady state at the stream's time step (the
      median of the last steps), as at the start of a stream or of a filter segment.
    """

    settings: FilterSettings
    settling: bool = True
    bridged: Counter[str] = field(default_factory=Counter)  # coordinate -> frames
    unsettled: int = 0
    frames: int = 0  # frames left without torques
    _last: float | None = field(default=None, repr=False)
    _dts: list[float] = field(default_factory=list, repr=False)
    _steady: dict[int, np.ndarray] = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        """The per-coordinate variance bound."""
        std = max(np.deg2rad(BRIDGE_STD_DEG), 2.0 * self.settings.noise_std)
        self._scales2 = measurement_scales() ** 2
        self._bound = std**2 * self._scales2

    def __call__(self, est: Estimate) -> bool:
        """True when ``est`` may give a torque."""
        ok = True
        if self.settling and not self._settled(est):
            self.unsettled += 1
            ok = False
        v = est.var_q
        over = ~np.isfinite(v) | (v > self._bound)  # not measured yet, or bridged too long
        if over.any():
            for i in np.flatnonzero(over):
                self.bridged[COORDINATES[i]] += 1
            ok = False
        self.frames += not ok
        return ok

    def _settled(self, est: Estimate) -> bool:
        if self._last is not None and est.t > self._last:
            self._dts = [*self._dts[-4:], est.t - self._last]
        self._last = est.t
        v = est.var_qdd
        started = np.isfinite(v)
        if not self._dts:  # a stream's first frame: settled unless it is a filter's start
            return bool(np.all(v[started] < 0.5 * START_ACC_VAR * self._scales2[started]))
        key = round(float(np.median(self._dts)) * 1e5)  # 10 us bins
        steady = self._steady.get(key)
        if steady is None:
            if len(self._steady) > 256:
                self._steady.clear()
            steady = steady_acc_variance(lambda: new_estimator(self.settings), key * 1e-5)
            self._steady[key] = steady
        return bool(np.all(v[started] <= SETTLE_FACTOR * steady[started]))

    def summary(self) -> list[str]:
        """Lines for the summary: frames left without torques, and why."""
        lines = []
        if self.unsettled:
            lines.append(
                f"{self.unsettled} frames without torques (NaN) while the joint-state filter "
                f"settled (stream or segment start: var(qdd) above {SETTLE_FACTOR:g}x steady)"
            )
        if self.bridged:
            which = ", ".join(f"{c} {n}" for c, n in self.bridged.items())
            lines.append(
                f"warning: frames without torques (NaN): a coordinate not measured yet or "
                f"missing too long to bridge (position std above {BRIDGE_STD_DEG:g} deg; "
                f"frames per coordinate: {which})"
            )
        return lines


def gate_applies(kinematics_source: str, kinematics_topic: str | None) -> bool:
    """The bridge gate is for the joint-state Kalman filter's own estimates."""
    return kinematics_topic is None and kinematics_source in ("joint_states", "markers")


def measurement_scales() -> np.ndarray:
    """Noise scale per coordinate: translations in m are 1/10 of the angle noise in rad
    (about 0.5 mm against 0.3 deg), a typical lab ratio.
    """
    return np.array([0.1 if c in TRANSLATIONS else 1.0 for c in COORDINATES])


def joint_input(cfg: PipelineConfig, stats: InputStats) -> JointInput:
    """The measured joint-state input, with the config's plausibility rule."""
    return JointInput(topics.JOINT_STATES_MEASURED, stats,
                      reject_implausible=cfg.kinematics_implausible == "reject")


def plate_buffers(cfg: PipelineConfig, stats: InputStats) -> dict[str, PlateBuffer]:
    """One buffer per configured plate, with the config's gap and plausibility rules."""
    limit = plausibility.PEAK_BW * cfg.subject.mass * GRAVITY
    return {
        name: PlateBuffer(name, topics.forceplate_wrench(name), stats, cfg.grf.max_gap,
                          max_force=limit,
                          reject_implausible=cfg.grf.implausible == "reject")
        for name in cfg.plates
    }


@dataclass
class TorqueStep:
    """Estimate plus plate buffers in, torques out: the inverse-dynamics step."""

    biped: Biped
    dynamics: InverseDynamics
    plates: dict[str, PlateBuffer]
    missing_plate: Counter[str] = field(default_factory=Counter)

    def __call__(self, est: Estimate) -> TorqueResult:
        """Torques at the estimate's time, each plate's wrench interpolated there."""
        wrenches = {}
        for name, buf in self.plates.items():
            w = buf.at(est.t)
            if w is None:
                self.missing_plate[name] += 1
            else:
                wrenches[name] = w
        return self.dynamics.step(est.q, est.qd, est.qdd, wrenches)


def new_estimator(settings: object, keep_history: bool = False) -> KalmanBank:
    """The joint-state Kalman bank over ``COORDINATES``."""
    return KalmanBank(COORDINATES, settings, measurement_scales(), keep_history)  # type: ignore[arg-type]


def upstream_estimate(
    msg: object, t: float, guard: StampGuard, stats: InputStats, topic: str
) -> Estimate | None:
    """One upstream estimate message (``kinematics.input``) checked as offline and live
    check it: every coordinate named, finite, stamps in order; counted in ``stats``.
    """
    stats.received[topic] += 1
    names = list(msg.name)  # type: ignore[attr-defined]
    try:
        idx = [names.index(c) for c in COORDINATES]
    except ValueError:
        stats.reject(topic, "estimate lacks a coordinate")
        return None
    arrays = [np.asarray(getattr(msg, f))[idx] for f in ESTIMATE_FIELDS]
    if not np.all(np.isfinite(arrays[:3])):
        stats.reject(topic, "non-finite estimate")
        return None
    reason = guard.check(t)
    if reason:
        stats.reject(topic, reason)
        return None
    stats.used[topic] += 1
    return Estimate(t, *arrays)
