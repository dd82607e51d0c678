"""Gait events per leg from force plates, a shank gyroscope or model foot kinematics.

Method and sources: ``docs/methods.md`` (Gait events).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from exo_core.names import LEGS  # noqa: F401  (ge.LEGS: the legs every detector loops over)

HEEL_STRIKE = "heel_strike"
FOOT_FLAT = "foot_flat"
MID_STANCE = "mid_stance"
HEEL_OFF = "heel_off"
TOE_OFF = "toe_off"
ACCELERATION = "acceleration"
MID_SWING = "mid_swing"
DECELERATION = "deceleration"
EVENTS = (
    HEEL_STRIKE, FOOT_FLAT, MID_STANCE, HEEL_OFF, TOE_OFF, ACCELERATION, MID_SWING, DECELERATION,
)  # fmt: skip
SOURCE_FORCEPLATE = "forceplate"
SOURCE_IMU = "imu"
SOURCE_KINEMATICS = "kinematics"


@dataclass(frozen=True)
class GaitEvent:
    """A detected event of one leg: when it happened and when it was confirmed (s)."""

    leg: str
    event: str
    time: float
    detected: float
    source: str

    @property
    def latency(self) -> float:
        """Detection delay ``detected - time`` (s)."""
        return self.detected - self.time


def _cross(t0: float, y0: float, t1: float, y1: float, level: float) -> float:
    """Time where the segment (t0, y0)-(t1, y1) crosses ``level`` (linear)."""
    if y1 == y0:
        return t1
    return t0 + (level - y0) * (t1 - t0) / (y1 - y0)


@dataclass
class PlateContactDetector:
    """Contact of one leg from its plate's vertical force (N), with hysteresis.

    ``on``/``off``: thresholds (N, ``off <= on``); ``min_phase``: shortest stance or swing
    accepted (s), a guard against force chatter. Latency: one plate sample.
    """

    leg: str
    on: float = 20.0
    off: float = 10.0
    min_phase: float = 0.1
    contact: bool | None = None  # unknown until the force is clearly on or off
    _last: tuple[float, float] | None = None
    _since: float = -np.inf

    def step(self, t: float, fz: float) -> list[GaitEvent]:
        """Feed one sample; returns a heel strike or toe off when a threshold is crossed."""
        out: list[GaitEvent] = []
        last, self._last = self._last, (t, fz)
        if not np.isfinite(fz):
            return out
        if self.contact is None:
            if fz >= self.on:
                self.contact = True
            elif fz <= self.off:
                self.contact = False
            return out
        if last is None:
            return out
        if not self.contact and fz >= self.on:
            tc = _cross(*last, t, fz, self.on)
            if tc - self._since >= self.min_phase:
                out.append(GaitEvent(self.leg, HEEL_STRIKE, tc, t, SOURCE_FORCEPLATE))
                self.contact, self._since = True, tc
        elif self.contact and fz < self.off:
            tc = _cross(*last, t, fz, self.off)
            if tc - self._since >= self.min_phase:
                out.append(GaitEvent(self.leg, TOE_OFF, tc, t, SOURCE_FORCEPLATE))
                out.append(GaitEvent(self.leg, ACCELERATION, tc, t, SOURCE_FORCEPLATE))
                self.contact, self._since = False, tc
        return out


def detect_plate_events(
    t: np.ndarray, fz: np.ndarray, leg: str, **kwargs: Any
) -> list[GaitEvent]:
    """Run :class:`PlateContactDetector` over a whole record."""
    det = PlateContactDetector(leg, **kwargs)
    return [e for ti, fi in zip(t, fz, strict=True) for e in det.step(float(ti), float(fi))]


def refine_plate_events(
    t: np.ndarray, fz: np.ndarray, events: list[GaitEvent], floor: float | None = None
) -> list[GaitEvent]:
    """Offline: move plate heel strikes back (toe offs forward) to the noise floor.

    ``floor`` (N) defaults to 4 standard deviations above the median of the unloaded samples
    (Fz below 10 N), at least 2 N. Each event then lies where Fz crosses the floor next to
    the threshold crossing (linear interpolation), i.e. the first/last loaded sample.
    """
    t, fz = np.asarray(t, float), np.asarray(fz, float)
    if floor is None:
        quiet = fz[np.isfinite(fz) & (fz < 10.0)]
        floor = 2.0
        if quiet.size > 10:
            floor = max(2.0, float(np.median(quiet) + 4.0 * np.std(quiet)))
    out = []
    for ev in events:
        if ev.event not in (HEEL_STRIKE, TOE_OFF, ACCELERATION):
            out.append(ev)
            continue
        i = int(np.clip(np.searchsorted(t, ev.time), 1, len(t) - 1))
        if ev.event == HEEL_STRIKE:
            j = i
            while j > 0 and fz[j - 1] > floor:
                j -= 1
            tc = _cross(t[j - 1], fz[j - 1], t[j], fz[j], floor) if j > 0 else t[0]
        else:
            j = i - 1
            while j < len(t) - 1 and fz[j + 1] > floor:
                j += 1
            tc = _cross(t[j], fz[j], t[j + 1], fz[j + 1], floor) if j < len(t) - 1 else t[-1]
        out.append(GaitEvent(ev.leg, ev.event, float(tc), ev.detected, ev.source))
    return out


@dataclass
class ShankGyroDetector:
    """Heel strike, toe off and mid swing of one leg from its shank's angular rate (rad/s).

    ``swing_peak``: least rate (rad/s) that counts as a swing (Salarian et al. use 50 deg/s);
    ``band``: rate (rad/s) past zero that confirms a crossing; ``hs_delay``/``to_lead``: bias
    corrections as fractions of the stride time (0 = the published rule as is); ``stride0``:
    stride time assumed until two heel strikes have been seen (s).

    Latency: heel strike is confirmed once the rate passes ``-band`` after the crossing (a few
    ms) and is reported ``hs_delay`` strides later than the crossing, so its latency is about
    ``band / |d omega/dt| - hs_delay * stride`` (negative: a prediction). Toe off is
    confirmed when the rate reaches ``swing_peak``, tens of ms after the crossing.
    """

    leg: str
    swing_peak: float = np.deg2rad(50.0)
    band: float = np.deg2rad(10.0)
    hs_delay: float = 0.0
    to_lead: float = 0.0
    stride0: float = 1.1
    _last: tuple[float, float] | None = None
    _state: str = "stance"  # stance -> rising -> swing -> falling -> stance
    _t_up: float = np.nan
    _t_down: float = np.nan
    _peak: tuple[float, float] = (np.nan, -np.inf)
    _hist: list[tuple[float, float]] = field(default_factory=list)  # last 3 samples
    _hs: list[float] = field(default_factory=list)

    @property
    def stride(self) -> float:
        """Current stride-time estimate (s): last interval between heel strikes."""
        if len(self._hs) >= 2:
            return self._hs[-1] - self._hs[-2]
        return self.stride0

    def step(self, t: float, omega: float) -> list[GaitEvent]:
        """Feed one gyro sample; returns the events it confirms."""
        out: list[GaitEvent] = []
        if not np.isfinite(omega):
            return out
        last, self._last = self._last, (t, omega)
        self._hist = [*self._hist[-2:], (t, omega)]
        if last is None:
            return out
        t0, w0 = last
        up = w0 < 0.0 <= omega
        down = w0 >= 0.0 > omega
        if self._state in ("stance", "rising") and up:
            self._t_up, self._state = _cross(t0, w0, t, omega, 0.0), "rising"
        if self._state == "rising":
            if omega < -self.band:
                self._state = "stance"  # the crossing was noise
            elif omega >= self.swing_peak:
                tc = self._t_up - self.to_lead * self.stride
                out.append(GaitEvent(self.leg, TOE_OFF, tc, t, SOURCE_IMU))
                out.append(GaitEvent(self.leg, ACCELERATION, tc, t, SOURCE_IMU))
                self._state, self._peak = "swing", (t, omega)
        elif self._state == "swing":
            if omega > self._peak[1]:
                self._peak = (t, omega)
            elif omega < 0.8 * self._peak[1] and np.isfinite(self._peak[0]):
                out.append(GaitEvent(self.leg, MID_SWING, self._peak_time(), t, SOURCE_IMU))
                self._peak = (np.nan, self._peak[1])
            if down:
                self._t_down, self._state = _cross(t0, w0, t, omega, 0.0), "falling"
        if self._state == "falling":
            if omega >= 0.0 and not down:
                self._state = "swing"
            elif omega <= -self.band:
                tc = self._t_down + self.hs_delay * self.stride
                out.append(GaitEvent(self.leg, HEEL_STRIKE, tc, t, SOURCE_IMU))
                self._hs = [*self._hs[-1:], tc]
                self._state, self._peak = "stance", (np.nan, -np.inf)
        return out

    def _peak_time(self) -> float:
        """Peak time; the stored sample's (parabolic refinement needs its neighbours)."""
        return float(self._peak[0])


def detect_gyro_events(
    t: np.ndarray, omega: np.ndarray, leg: str, **kwargs: Any
) -> list[GaitEvent]:
    """Run :class:`ShankGyroDetector` over a whole record."""
    det = ShankGyroDetector(leg, **kwargs)
    return [e for ti, wi in zip(t, omega, strict=True) for e in det.step(float(ti), float(wi))]


def calibrate_offsets(
    detected: list[GaitEvent], reference: list[GaitEvent], stride: float
) -> dict[str, float]:
    """Mean timing bias (reference - detected) per event kind, in fractions of ``stride``.

    Pairs each detected heel strike / toe off with the nearest reference event of the same
    leg and kind (within a quarter stride). Returns ``{"hs_delay": ..., "to_lead": ...}`` for
    :class:`ShankGyroDetector` (``to_lead`` has the opposite sign: TO is moved earlier).
    """
    res = {}
    for kind, key, sign in ((HEEL_STRIKE, "hs_delay", 1.0), (TOE_OFF, "to_lead", -1.0)):
        diffs = []
        for d in (e for e in detected if e.event == kind):
            refs = [r.time for r in reference if r.event == kind and r.leg == d.leg]
            if refs:
                k = int(np.argmin(np.abs(np.asarray(refs) - d.time)))
                if abs(refs[k] - d.time) < 0.25 * stride:
                    diffs.append(refs[k] - d.time)
        res[key] = sign * float(np.mean(diffs)) / stride if diffs else 0.0
    return res


@dataclass
class _Extremum:
    """Causal local-extremum tracker confirmed after a ``hysteresis`` reversal; the time is
    refined by a parabola through the extreme sample and its two neighbours.
    """

    sign: float  # +1 maximum, -1 minimum
    hysteresis: float
    best: tuple[float, float] = (np.nan, -np.inf)
    _prev: tuple[float, float] = (np.nan, np.nan)
    _before: tuple[float, float] = (np.nan, np.nan)
    _after: tuple[float, float] = (np.nan, np.nan)

    def reset(self) -> None:
        self.best = (np.nan, -np.inf)

    def step(self, t: float, y: float) -> float | None:
        v = self.sign * y
        prev, self._prev = self._prev, (t, v)
        if v > self.best[1]:
            self.best, self._before, self._after = (t, v), prev, (np.nan, np.nan)
        elif np.isfinite(self.best[0]):
            if not np.isfinite(self._after[0]):
                self._after = (t, v)
            if v < self.best[1] - self.hysteresis:
                tc = self._refined()
                self.reset()
                return tc
        return None

    def _refined(self) -> float:
        (tb, vb), (t0, v0), (t1, v1) = self.best, self._before, self._after
        if not (np.isfinite(t0) and np.isfinite(t1)):
            return tb
        denom = v0 - 2.0 * vb + v1
        if denom >= 0.0:
            return tb
        shift = 0.5 * (v0 - v1) / denom  # in samples, assumes near-uniform spacing
        return tb + float(np.clip(shift, -0.5, 0.5)) * 0.5 * (t1 - t0)


@dataclass
class FootKinematicsDetector:
    """All eight events of one leg from model foot kinematics (Zeni et al. 2008 and seed 003).

    Feed, per sample, the horizontal positions (m) of this leg's heel and toe, the pelvis,
    both ankles, and this leg's shank and foot absolute angles (rad, DESIGN.md signs), e.g.
    from :func:`exo_dynamics.model.foot_points` on the estimated coordinates.
    ``hysteresis``: distance (m) past an extremum that confirms it; ``flat_tol``: foot pitch
    (rad) that counts as flat; ``min_phase``: s after a heel strike (toe off) before a toe off
    (heel strike) is looked for, a floor under any walking stance or swing, so jitter of
    real kinematics right after an event cannot confirm the next one. Latency: the time to
    move ``hysteresis`` past the extremum (about 10-20 ms for 5 mm at walking speeds,
    measured in the tests).
    """

    leg: str
    hysteresis: float = 0.005
    flat_tol: float = np.deg2rad(3.0)
    min_phase: float = 0.15
    _state: str = "unknown"  # unknown, stance, swing
    _since: float = -np.inf  # time of the last heel strike or toe off
    _hs: _Extremum = field(default_factory=lambda: _Extremum(1.0, 0.005))
    _to: _Extremum = field(default_factory=lambda: _Extremum(-1.0, 0.005))
    _flat: bool = False
    _heel_off: bool = False
    _adjacent: bool = False
    _vertical: bool = False
    _last: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self._hs.hysteresis = self._to.hysteresis = self.hysteresis

    def step(
        self,
        t: float,
        heel_x: float,
        toe_x: float,
        pelvis_x: float,
        ankle_x: float,
        other_ankle_x: float,
        shank: float,
        foot: float,
    ) -> list[GaitEvent]:
        """Feed one frame; returns the events it confirms."""
        out: list[GaitEvent] = []
        last = self._last
        lead = ankle_x - other_ankle_x
        self._last = {"t": t, "lead": lead, "shank": shank, "foot": foot}

        def ev(kind: str, when: float) -> None:
            out.append(GaitEvent(self.leg, kind, when, t, SOURCE_KINEMATICS))

        settled = t - self._since >= self.min_phase
        if self._state in ("unknown", "swing"):
            hs = self._hs.step(t, heel_x - pelvis_x) if settled else None
            if self._state == "swing" and last:
                if not self._adjacent and last["lead"] < 0.0 <= lead:
                    ev(MID_SWING, _cross(last["t"], last["lead"], t, lead, 0.0))
                    self._adjacent = True
                if self._adjacent and not self._vertical and last["shank"] < 0.0 <= shank:
                    ev(DECELERATION, _cross(last["t"], last["shank"], t, shank, 0.0))
                    self._vertical = True
            if hs is not None and (self._state == "swing" or heel_x - pelvis_x > 0):
                ev(HEEL_STRIKE, hs)
                self._state, self._flat, self._heel_off = "stance", False, False
                self._to.reset()
                self._since, settled = hs, t - hs >= self.min_phase
        if self._state == "stance":
            to = self._to.step(t, toe_x - pelvis_x) if settled else None
            if last:
                if not self._flat and abs(foot) <= self.flat_tol:
                    ev(FOOT_FLAT, t)
                    self._flat = True
                if self._flat and not self._heel_off and foot < -self.flat_tol:
                    ev(HEEL_OFF, _cross(last["t"], last["foot"], t, foot, -self.flat_tol))
                    self._heel_off = True
                if last["lead"] > 0.0 >= lead:
                    ev(MID_STANCE, _cross(last["t"], last["lead"], t, lead, 0.0))
            if to is not None:
                ev(TOE_OFF, to)
                ev(ACCELERATION, to)
                self._state, self._adjacent, self._vertical = "swing", False, False
                self._hs.reset()
                self._since = to
        return out


def shank_rate(q: np.ndarray, qd: np.ndarray, leg: str) -> np.ndarray:
    """Shank angular rate (rad/s) about the medio-lateral axis from coordinates (COORDINATES
    order, rows = samples): d/dt (pelvis_tilt + hip - knee); + = rotating forward.
    """
    hip, knee = (3, 4) if leg == "right" else (6, 7)
    return qd[:, 2] + qd[:, hip] - qd[:, knee]


def match_events(
    detected: list[GaitEvent], truth: np.ndarray, kind: str, leg: str, window: float
) -> tuple[np.ndarray, int, int]:
    """Pair detected ``kind`` events of ``leg`` with true times (one-to-one, nearest within
    ``window`` s). Returns (errors detected - true in s for the matched, missed, extra);
    detections outside the span of ``truth`` (+- ``window``) are ignored.
    """
    truth = np.sort(np.asarray(truth, float))
    det = np.sort([e.time for e in detected if e.event == kind and e.leg == leg])
    if truth.size:
        det = det[(det >= truth[0] - window) & (det <= truth[-1] + window)]
    used = np.zeros(det.size, bool)
    errs = []
    missed = 0
    for tt in truth:
        if det.size == 0:
            missed += 1
            continue
        d = np.abs(det - tt)
        d[used] = np.inf
        k = int(np.argmin(d))
        if d[k] <= window:
            used[k] = True
            errs.append(det[k] - tt)
        else:
            missed += 1
    return np.asarray(errs), missed, int((~used).sum())
