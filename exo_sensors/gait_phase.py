"""Gait phase per leg from heel strikes and toe offs: stance sub-phases, swing sub-phases,
a continuous cycle fraction, stride time and cadence.

Definitions
-----------
* Stance sub-phases (seed 002, seed 003's double/single/double support): I from the leg's
  heel strike to the other leg's toe off (first double support, loading); II from the other
  leg's toe off to its heel strike (single support); III from the other leg's heel strike to
  this leg's toe off (second double support, pre-swing).
* Swing sub-phases (Perry J, Burnfield JM, *Gait Analysis*, 2nd ed., 2010): initial, mid and
  terminal swing, each about a third of swing (60-73, 73-87, 87-100 % of the cycle). Live
  they are thirds of the predicted swing time; with kinematic mid swing (feet adjacent) and
  deceleration (tibia vertical) events they follow those.
* Cycle fraction: time since the last heel strike over the predicted stride time, the mean of
  the last ``n_strides`` strides, held below 1 until the next heel strike: the time-based
  percent-of-stride estimate used by exoskeleton controllers (e.g. Ding Y et al., IEEE TNSRE
  25(2):119-130, 2017, soft exosuit assistance timed from gyro-detected heel strikes and
  the previous strides' mean duration). Offline, :func:`offline_cycle_fraction` interpolates
  linearly between consecutive heel strikes (exact for a constant-speed stride).
* Cadence: steps per minute, 120 over the predicted stride time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from exo_sensors.gait_events import (
    DECELERATION,
    HEEL_STRIKE,
    LEGS,
    MID_SWING,
    SOURCE_KINEMATICS,
    TOE_OFF,
    GaitEvent,
)

STANCE_SUB = ("I", "II", "III")
SWING_SUB = ("initial_swing", "mid_swing", "terminal_swing")
_ONE = float(np.nextafter(1.0, 0.0))


@dataclass(frozen=True)
class LegPhase:
    """Phase of one leg at one instant; ``phase``/``sub_phase`` "unknown" before events."""

    leg: str
    phase: str  # "stance", "swing" or "unknown"
    sub_phase: str  # STANCE_SUB, SWING_SUB or "unknown"
    cycle_fraction: float  # [0, 1), NaN before the first stride is known
    stride_time: float  # s, last complete stride (NaN before it)


@dataclass
class _Leg:
    hs: list[float] = field(default_factory=list)
    stride: float = np.nan  # mean of the last strides (set with hs)
    to: float = np.nan
    mid_swing: float = np.nan
    deceleration: float = np.nan
    stance_share: float = 0.6  # stance / stride of the last complete cycle


@dataclass
class GaitPhaseEstimator:
    """Causal phase estimator: feed events with :meth:`add`, query with :meth:`at`.

    Events must be added in order of their ``time`` and :meth:`at` asked for times after
    the last event (live use: ``at(now)`` after adding what the detectors returned).
    """

    n_strides: int = 3
    predict_toe_off: bool = True
    legs: dict[str, _Leg] = field(default_factory=lambda: {leg: _Leg() for leg in LEGS})

    def add(self, ev: GaitEvent) -> None:
        """Take one heel strike, toe off, mid swing or deceleration event."""
        lg = self.legs[ev.leg]
        if ev.event == HEEL_STRIKE:
            if lg.hs and lg.to > lg.hs[-1]:
                lg.stance_share = (lg.to - lg.hs[-1]) / max(ev.time - lg.hs[-1], 1e-6)
            lg.hs = [*lg.hs[-self.n_strides :], ev.time]
            lg.stride = float(np.mean(np.diff(lg.hs))) if len(lg.hs) >= 2 else np.nan
        elif ev.event == TOE_OFF:
            lg.to = ev.time
        elif ev.event == MID_SWING and ev.source == SOURCE_KINEMATICS:
            lg.mid_swing = ev.time  # feet adjacent; the gyro's rate peak is later (Aminian)
        elif ev.event == DECELERATION and ev.source == SOURCE_KINEMATICS:
            lg.deceleration = ev.time

    def stride_time(self, leg: str) -> float:
        """Predicted stride time (s): mean of the last strides, NaN before two heel strikes."""
        return self.legs[leg].stride

    def last_stride(self, leg: str) -> float:
        """Duration of the last complete stride (s), NaN before two heel strikes."""
        hs = self.legs[leg].hs
        return hs[-1] - hs[-2] if len(hs) >= 2 else np.nan

    def cadence(self) -> float:
        """Steps per minute from the predicted stride times of both legs (NaN if unknown)."""
        st = [s for s in (self.stride_time(leg) for leg in LEGS) if math.isfinite(s)]
        return 120.0 / (sum(st) / len(st)) if st else np.nan  # == np.mean for two

    def _in_stance(self, leg: str, t: float) -> bool | None:
        lg = self.legs[leg]
        if not lg.hs and not math.isfinite(lg.to):
            return None
        if not lg.hs:
            return False
        if math.isfinite(lg.to) and lg.to > lg.hs[-1]:
            return False
        return not (self.predict_toe_off and t >= self.predicted_toe_off(leg))

    def predicted_toe_off(self, leg: str) -> float:
        """Toe off expected after the last heel strike: that time plus the last cycle's
        stance share of the predicted stride (inf when unknown). Live, a leg counts as in
        swing from then on even before a (late-confirmed) toe off arrives.
        """
        lg = self.legs[leg]
        stride = self.stride_time(leg)
        if not lg.hs or not math.isfinite(stride):
            return np.inf
        return lg.hs[-1] + lg.stance_share * stride

    def at(self, t: float, leg: str) -> LegPhase:
        """Phase of ``leg`` at time ``t``."""
        lg = self.legs[leg]
        other = LEGS[1 - LEGS.index(leg)]
        stride = self.stride_time(leg)
        frac = np.nan
        if lg.hs and math.isfinite(stride):
            frac = min(max((t - lg.hs[-1]) / stride, 0.0), _ONE)
        stance = self._in_stance(leg, t)
        if stance is None:
            return LegPhase(leg, "unknown", "unknown", frac, self.last_stride(leg))
        if stance:
            ol = self.legs[other]
            o_stance = self._in_stance(other, t)
            if o_stance is None:
                sub = "unknown"
            elif not o_stance:
                sub = "II"
            else:
                o_hs = ol.hs[-1] if ol.hs else -np.inf
                sub = "I" if lg.hs[-1] >= o_hs else "III"
            return LegPhase(leg, "stance", sub, frac, self.last_stride(leg))
        sub = self._swing_sub(t, lg, stride, self.predicted_toe_off(leg))
        return LegPhase(leg, "swing", sub, frac, self.last_stride(leg))

    @staticmethod
    def _swing_sub(t: float, lg: _Leg, stride: float, to_pred: float) -> str:
        to = lg.to if math.isfinite(lg.to) and (not lg.hs or lg.to > lg.hs[-1]) else to_pred
        if math.isfinite(lg.deceleration) and lg.deceleration > to:
            return SWING_SUB[2]
        if math.isfinite(lg.mid_swing) and lg.mid_swing > to:
            return SWING_SUB[1]
        if not (math.isfinite(stride) and math.isfinite(to)):
            return SWING_SUB[0]
        swing = max(stride * (1.0 - lg.stance_share), 1e-3)
        k = int(min(max((t - to) / swing * 3.0, 0.0), 2.0))
        return SWING_SUB[k]


def run_phases(
    events: list[GaitEvent], times: np.ndarray, n_strides: int = 3, live: bool = True
) -> dict[str, list[LegPhase]]:
    """Replay ``events`` (any order) through :class:`GaitPhaseEstimator` and query each leg at
    ``times`` (increasing). ``live``: an event enters when it was detected (the live output,
    with toe off predicted); else when it happened (offline, hindsight).
    """
    key = (lambda e: e.detected) if live else (lambda e: e.time)
    evs = sorted(events, key=key)
    est = GaitPhaseEstimator(n_strides, predict_toe_off=live)
    out: dict[str, list[LegPhase]] = {leg: [] for leg in LEGS}
    k = 0
    for t in np.asarray(times, float):
        while k < len(evs) and key(evs[k]) <= t:
            est.add(evs[k])
            k += 1
        for leg in LEGS:
            out[leg].append(est.at(float(t), leg))
    return out


def offline_cycle_fraction(heel_strikes: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Cycle fraction by linear interpolation between consecutive heel strikes (hindsight);
    NaN outside the first and last heel strike.
    """
    hs = np.sort(np.asarray(heel_strikes, float))
    t = np.asarray(times, float)
    out = np.full(t.shape, np.nan)
    if hs.size < 2:
        return out
    i = np.searchsorted(hs, t, side="right") - 1
    ok = (i >= 0) & (i < hs.size - 1)
    out[ok] = (t[ok] - hs[i[ok]]) / (hs[i[ok] + 1] - hs[i[ok]])
    return np.minimum(out, _ONE)


def phase_error(estimate: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Circular difference of cycle fractions, wrapped to [-0.5, 0.5)."""
    return np.mod(np.asarray(estimate) - np.asarray(truth) + 0.5, 1.0) - 0.5


def transitions(phases: list[LegPhase], times: np.ndarray) -> list[tuple[float, str]]:
    """(time, new sub-phase) at every change of sub-phase in a sampled phase sequence."""
    out = []
    prev = None
    for ph, t in zip(phases, times, strict=True):
        if ph.sub_phase != prev:
            out.append((float(t), ph.sub_phase))
            prev = ph.sub_phase
    return out
