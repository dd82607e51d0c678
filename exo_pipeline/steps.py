"""Step functions shared by the offline pipeline and the live nodes (no rclpy here).

Each input sample is either used or counted as rejected with a reason in :class:`InputStats`.
"""

from __future__ import annotations

import math
from bisect import bisect_left
from collections import Counter, defaultdict
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from exo_dynamics.inverse_dynamics import InverseDynamics, TorqueResult
from exo_dynamics.model import COORDINATES, Biped
from exo_sensors.joint_filter import Estimate, KalmanBank

TRANSLATIONS = ("pelvis_x", "pelvis_z")
_NO_MEASUREMENT = np.full(len(COORDINATES), np.nan)  # copied per sample


def all_finite(*arrays: np.ndarray) -> bool:
    """Every value of every array is finite (``np.isfinite`` and a count: no Python-level
    ``ndarray.all`` wrapper; a live per-frame check).
    """
    return all(np.count_nonzero(np.isfinite(a)) == np.size(a) for a in arrays)


@dataclass
class InputStats:
    """Per topic: samples received, used, and rejected by reason."""

    received: Counter[str] = field(default_factory=Counter)
    used: Counter[str] = field(default_factory=Counter)
    rejected: defaultdict[str, Counter[str]] = field(default_factory=lambda: defaultdict(Counter))
    notes: Counter[str] = field(default_factory=Counter)  # values dropped inside used samples

    def reject(self, topic: str, reason: str, n: int = 1) -> None:
        """Count ``n`` samples of ``topic`` rejected for ``reason``."""
        self.rejected[topic][reason] += n

    def n_rejected(self, topic: str) -> int:
        """Total rejected samples of a topic."""
        return sum(self.rejected[topic].values())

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
    ``tolerance`` s before it is named a clock jump back.
    """

    last: float | None = None
    horizon: float = 5.0
    tolerance: float = 0.5
    confirm: int = 3
    jumps: int = 0
    _ahead: list[float] = field(default_factory=list, repr=False)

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
        self._ahead.clear()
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
        self.last = float(t[-1])
        return True


@dataclass
class JointInput:
    """Maps JointState name/position arrays onto ``COORDINATES`` and validates them."""

    topic: str
    stats: InputStats
    guard: StampGuard = field(default_factory=StampGuard)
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
        reason = self.guard.check(t)
        if reason:
            st.reject(self.topic, reason)
            return None
        st.used[self.topic] += 1
        return z

    def parse_many(
        self, t: np.ndarray, names: Sequence[str], positions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`parse` over a whole topic whose samples share ``names`` (``positions``:
        ``(N, len(names))``); (stamps, coordinates ``(M, 9)``) of the samples used. The same
        counts as :meth:`parse` sample by sample, which it falls back to unless every sample
        is used (finite values, accepted stamps).
        """
        names = tuple(names)
        mapping = self._map(names) if positions.shape[1:] == (len(names),) else None
        if mapping is not None and mapping[0].size and t.size:
            cols, rows, unknown = mapping
            vals = positions[:, cols]
            if np.all(np.isfinite(vals)) and self.guard.accepts_all(t):
                st = self.stats
                st.received[self.topic] += t.size
                for name in unknown:
                    st.notes[f"{self.topic}: unknown joint name {name!r} ignored"] += t.size
                z = np.full((t.size, len(COORDINATES)), np.nan)
                z[:, rows] = vals
                st.used[self.topic] += t.size
                return t.copy(), z
        kept = [(float(tk), self.parse(float(tk), names, p)) for tk, p in zip(t, positions,
                                                                              strict=True)]
        kept = [(tk, z) for tk, z in kept if z is not None]
        return (np.array([tk for tk, _ in kept]),
                np.array([z for _, z in kept]).reshape(-1, len(COORDINATES)))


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
        if t.size and np.all(np.isfinite(wrench)) and self.guard.accepts_all(t):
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


def measurement_scales() -> np.ndarray:
    """Noise scale per coordinate: translations in m are 1/10 of the angle noise in rad
    (about 0.5 mm against 0.3 deg), a typical lab ratio.
    """
    return np.array([0.1 if c in TRANSLATIONS else 1.0 for c in COORDINATES])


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
