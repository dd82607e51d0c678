"""Motor and gear selection per joint from its torque/speed demand and the catalogue."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields

import numpy as np
from numpy.typing import ArrayLike, NDArray

from exo_sizing.catalogue import Motor, SizingError, SizingSettings
from exo_sizing.statistics import (
    JointStats,
    _cut,
    _trapz,
    cycles_from_events,
    cycles_from_window,
    joint_stats,
    mean_sd_rows,
    stat_values,
    stats_mean_sd,
)

Arr = NDArray[np.float64]


LIMITS = ("continuous_torque", "peak_torque", "speed", "envelope")


NONE_REQUIRED = "none_required"


@dataclass(frozen=True)
class Candidate:
    """One (motor, ratio) pair evaluated against a joint's demand."""

    motor: Motor
    ratio: float
    efficiency: float
    required_continuous_torque: float  # rms motor torque, N m
    required_peak_torque: float  # max |motor torque|, N m
    required_motor_speed: float  # max |motor speed|, rad/s
    margins: dict[str, float]  # LIMITS -> available / required (> 1 is ok)

    @property
    def feasible(self) -> bool:
        """Every margin at least 1."""
        return all(m >= 1.0 for m in self.margins.values())

    @property
    def limiting_factor(self) -> str:
        """The binding limit: the smallest margin; when infeasible, the failing one with the
        smallest margin among continuous torque, peak torque and speed, and ``envelope`` only
        when those three pass (a peak or speed failure implies an envelope failure).
        """
        primary = [k for k in LIMITS[:3] if self.margins[k] < 1.0]
        keys = primary or list(self.margins)
        return min(keys, key=lambda k: self.margins[k])

    @property
    def worst_margin(self) -> float:
        """Smallest margin."""
        return min(self.margins.values())


@dataclass(frozen=True)
class Selection:
    """The chosen pair (None when nothing fits), the closest pair and the limiting factor."""

    chosen: Candidate | None
    closest: Candidate | None
    limiting_factor: str
    candidates: int


def _margin(avail: float | Arr, req: float | Arr) -> float:
    a, r = np.broadcast_arrays(np.asarray(avail, float), np.asarray(req, float))
    with np.errstate(divide="ignore", invalid="ignore"):
        m = np.where(r > 0, a / np.where(r > 0, r, 1.0), np.inf)
    return float(np.min(m)) if m.size else float("inf")


def motor_demand(tau: ArrayLike, qd: ArrayLike, qdd: ArrayLike, motor: Motor, ratio: float,
                 efficiency: float, settings: SizingSettings) -> tuple[Arr, Arr]:
    """Motor torque and speed time series for a pair (see the module docstring)."""
    tau_a, qd_a, qdd_a = (np.nan_to_num(np.asarray(x, dtype=float)) for x in (tau, qd, qdd))
    tau_m = (settings.safety_factor * tau_a / (ratio * efficiency)
             + motor.rotor_inertia * ratio * qdd_a)
    return tau_m, settings.speed_factor * ratio * qd_a


def evaluate(t: ArrayLike, tau: ArrayLike, qd: ArrayLike, qdd: ArrayLike, motor: Motor,
             ratio: float, settings: SizingSettings) -> Candidate:
    """Requirements and margins of one (motor, ratio) pair for one joint."""
    t = np.asarray(t, dtype=float)
    eta = motor.efficiency if motor.efficiency is not None else settings.efficiency
    tau_m, w_m = motor_demand(tau, qd, qdd, motor, ratio, eta, settings)
    span = float(t[-1] - t[0]) if t.size > 1 else 0.0
    rms = np.sqrt(_trapz(tau_m**2, t) / span) if span > 0 else float(np.abs(tau_m).max())
    peak, speed = float(np.abs(tau_m).max()), float(np.abs(w_m).max())
    envelope = _margin(motor.peak_envelope(w_m), np.abs(tau_m))
    return candidate(motor, float(ratio), eta, float(rms), peak, speed, envelope)


def evaluate_ratios(t: ArrayLike, tau: ArrayLike, qd: ArrayLike, qdd: ArrayLike, motor: Motor,
                    ratios: Sequence[float], settings: SizingSettings) -> list[Candidate]:
    """:func:`evaluate` for every ratio of one motor in one numpy pass (same numbers)."""
    n = np.asarray(t).size
    return _prefix_candidates(t, tau, qd, qdd, motor, ratios, settings, [n])[0]


def _prefix_candidates(t: ArrayLike, tau: ArrayLike, qd: ArrayLike, qdd: ArrayLike,
                       motor: Motor, ratios: Sequence[float], settings: SizingSettings,
                       ends: Sequence[int]) -> list[list[Candidate]]:
    """Candidates of one motor's ratios over each prefix ``[:end]`` of the samples, from
    running sums, maxima and minima (one pass however many prefixes).
    """
    t = np.asarray(t, dtype=float)
    tau_a, qd_a, qdd_a = (np.nan_to_num(np.asarray(x, dtype=float)) for x in (tau, qd, qdd))
    eta = motor.efficiency if motor.efficiency is not None else settings.efficiency
    r = np.asarray(ratios, dtype=float)[:, None]
    tau_m = settings.safety_factor * tau_a / (r * eta) + motor.rotor_inertia * r * qdd_a
    w_m = settings.speed_factor * r * qd_a
    abs_tau = np.abs(tau_m)
    sq = tau_m**2
    energy = np.concatenate(
        [np.zeros((r.size, 1)), np.cumsum(0.5 * (sq[:, 1:] + sq[:, :-1]) * np.diff(t), axis=1)],
        axis=1)
    peak = np.maximum.accumulate(abs_tau, axis=1)
    speed = np.maximum.accumulate(np.abs(w_m), axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        env = motor.peak_envelope(w_m)
        env_m = np.minimum.accumulate(
            np.where(abs_tau > 0, env / np.where(abs_tau > 0, abs_tau, 1.0), np.inf), axis=1)
    out = []
    for end in ends:
        k = end - 1
        span = float(t[k] - t[0])
        rms = np.sqrt(energy[:, k] / span) if span > 0 else peak[:, k]
        out.append([candidate(motor, float(ratio), eta, float(rms[i]), float(peak[i, k]),
                              float(speed[i, k]), float(env_m[i, k]))
                    for i, ratio in enumerate(r[:, 0])])
    return out


def _share(avail: float, req: float) -> float:
    return avail / req if req > 0 else float("inf")


def candidate(motor: Motor, ratio: float, eta: float, rms: float, peak: float, speed: float,
              envelope: float) -> Candidate:
    """A pair's candidate from its requirements (rms and peak motor torque, peak motor speed)
    and its envelope margin (the smallest available / required torque over the samples).
    """
    margins = {
        "continuous_torque": _share(motor.rated_torque, rms),
        "peak_torque": _share(motor.peak_torque, peak),
        "speed": _share(motor.no_load_speed, speed),
        "envelope": envelope,
    }
    return Candidate(motor, ratio, eta, rms, peak, speed, margins)


def choose(cands: Sequence[Candidate], peak_torque: float, settings: SizingSettings,
           total: int | None = None) -> Selection:
    """The selection among ``cands`` (catalogue order) of a joint whose peak ``|tau|`` is
    ``peak_torque`` (see :func:`select_motor`); ``total``: the number of pairs searched
    when ``cands`` holds only the one already picked from them.
    """
    count = len(cands) if total is None else total
    if peak_torque <= settings.zero_torque:
        return Selection(None, None, NONE_REQUIRED, 0)
    order = {m.name: i for i, m in enumerate(settings.motors)}
    ok = [c for c in cands if c.feasible]
    if ok:
        best = min(ok, key=lambda c: (c.motor.mass, c.ratio, order[c.motor.name]))
        return Selection(best, best, best.limiting_factor, count)
    closest = max(cands, key=lambda c: (c.worst_margin, -c.motor.mass, -c.ratio))
    return Selection(None, closest, closest.limiting_factor, count)


def select_motor(t: ArrayLike, tau: ArrayLike, qd: ArrayLike, qdd: ArrayLike,
                 settings: SizingSettings) -> Selection:
    """The lightest feasible (motor, ratio); ties: smaller ratio, then catalogue order.

    A joint whose peak torque is below ``settings.zero_torque`` needs no actuator
    (``limiting_factor`` = ``"none_required"``). When nothing fits, ``closest`` is the pair
    with the largest worst margin and ``limiting_factor`` its failing limit.
    """
    return select_motor_prefixes(t, tau, qd, qdd, settings, [np.asarray(t).size])[0]


def select_motor_prefixes(t: ArrayLike, tau: ArrayLike, qd: ArrayLike, qdd: ArrayLike,
                          settings: SizingSettings, ends: Sequence[int]) -> list[Selection]:
    """:func:`select_motor` over each prefix ``[:end]`` of the samples, in linear time."""
    if not settings.motors:
        raise SizingError("the actuator catalogue has no motors")
    tau_a = np.nan_to_num(np.asarray(tau, dtype=float))
    if tau_a.size == 0:
        return [Selection(None, None, NONE_REQUIRED, 0) for _ in ends]
    per_motor = [
        _prefix_candidates(t, tau_a, qd, qdd, m, m.ratios or settings.ratios, settings, ends)
        for m in settings.motors
    ]
    biggest = np.maximum.accumulate(np.abs(tau_a))
    return [choose([c for rows in per_motor for c in rows[e]], float(biggest[end - 1]), settings)
            for e, end in enumerate(ends)]


@dataclass(frozen=True)
class JointSizing:
    """Everything sized for one joint."""

    joint: str
    whole: JointStats  # over the whole recording
    cycle_mean: JointStats  # per-cycle statistics, mean across cycles
    cycle_sd: JointStats  # and their standard deviation
    cycles: list[tuple[float, float]]
    selection: Selection

    @property
    def positive_work_per_cycle(self) -> float:
        """Mean positive work per cycle, J."""
        return self.cycle_mean.positive_work

    @property
    def negative_work_per_cycle(self) -> float:
        """Mean negative work per cycle, J (<= 0)."""
        return self.cycle_mean.negative_work


@dataclass(frozen=True)
class SizingResult:
    """Per-joint sizing, how the cycles were found, and the settings used."""

    joints: list[JointSizing]
    segmentation: str  # e.g. "heel strikes (ground loads, foot_r/foot_l > 20 N)"
    settings: SizingSettings
    t: Arr = field(repr=False)
    tau: Arr = field(repr=False)  # (T, J) joint order of ``joints``
    qd: Arr = field(repr=False)
    qdd: Arr = field(repr=False)

    @property
    def cycles(self) -> int:
        """Number of complete cycles of the reference (first, right) joint."""
        return len(self.joints[0].cycles) if self.joints else 0

    def joint(self, name: str) -> JointSizing:
        """The sizing of joint ``name``."""
        for j in self.joints:
            if j.joint == name:
                return j
        raise KeyError(name)


def leg_of(joint: str) -> str:
    """``"right"`` for ``*_r`` joints, ``"left"`` for ``*_l``, else ``"right"``."""
    return "left" if joint.endswith("_l") else "right"


def size_actuators(
    t: ArrayLike,
    tau: ArrayLike,
    qd: ArrayLike,
    qdd: ArrayLike,
    joints: Sequence[str],
    settings: SizingSettings,
    events: Mapping[str, ArrayLike] | None = None,
    segmentation: str = "",
    selections: Mapping[str, Selection] | None = None,
    cycle_cache: dict[tuple[int, float, float], JointStats] | None = None,
    whole: Sequence[JointStats] | None = None,
) -> SizingResult:
    """Statistics, per-cycle statistics and motor selection for every joint.

    ``tau``, ``qd``, ``qdd``: (T, J) in ``joints`` order. ``events``: heel-strike times per
    leg (``"right"``/``"left"``); a leg with fewer than two uses the other leg's, then the
    ``settings.window`` fallback, then the whole recording as a single cycle.
    ``selections`` (joint -> Selection) skips the motor search when it is already known;
    ``cycle_cache`` keeps per-cycle statistics between calls on growing prefixes; ``whole``
    (``joints`` order) gives the whole-record statistics when they are already known.
    """
    t = np.asarray(t, dtype=float)
    tau, qd, qdd = (np.asarray(x, dtype=float).reshape(t.size, -1) for x in (tau, qd, qdd))
    if tau.shape[1] != len(joints):
        raise SizingError(f"{tau.shape[1]} torque columns for {len(joints)} joints")
    if t.size < 2:
        raise SizingError("need at least two samples to size actuators")
    per_leg: dict[str, list[tuple[float, float]]] = {}
    used: dict[str, str] = {}
    ev = {k: np.asarray(v, dtype=float) for k, v in (events or {}).items()}
    for leg in ("right", "left"):
        other = "left" if leg == "right" else "right"
        for name in (leg, other):
            cyc = [c for c in cycles_from_events(ev.get(name, [])) if c[1] <= t[-1] + 1e-9]
            if cyc:
                per_leg[leg], used[leg] = cyc, f"{name} heel strikes"
                break
        else:
            if settings.window:
                per_leg[leg] = cycles_from_window(t, settings.window)
                used[leg] = f"{settings.window:g} s window"
            else:
                per_leg[leg], used[leg] = [(float(t[0]), float(t[-1]))], "whole recording"
    how = segmentation or "; ".join(f"{leg} leg: {used[leg]}" for leg in ("right", "left"))
    ordered = bool(np.all(np.diff(t) > 0))
    out = []
    for i, j in enumerate(joints):
        cycles = per_leg[leg_of(j)]
        if isinstance(cycle_cache, CycleCache):
            mean, sd = cycle_cache.mean_sd(i, cycles, t, tau[:, i], qd[:, i], ordered)
        else:
            cache = {} if cycle_cache is None else cycle_cache
            per = []
            for a, b in cycles:
                if (i, a, b) not in cache:
                    cache[i, a, b] = joint_stats(*_cut_many(t, tau[:, i], qd[:, i], a, b,
                                                            ordered))
                per.append(cache[i, a, b])
            mean, sd = stats_mean_sd(per)
        sel = (selections or {}).get(j) or select_motor(t, tau[:, i], qd[:, i], qdd[:, i],
                                                         settings)
        w = whole[i] if whole is not None else joint_stats(t, tau[:, i], qd[:, i])
        out.append(JointSizing(j, w, mean, sd, cycles, sel))
    return SizingResult(out, how, settings, t, tau, qd, qdd)


class CycleCache(dict[tuple[int, float, float], JointStats]):
    """Per-cycle statistics kept between sizings of a growing record whose cycles are only
    added at the end or dropped from the start (a stream's): besides each cycle's
    statistics, per joint the rows of values of the cycles last asked for, so that a sizing
    computes only the new cycles and their mean and SD without going over the old ones.
    """

    def __init__(self) -> None:
        """An empty cache."""
        super().__init__()
        self.rows: dict[int, tuple[list[tuple[float, float]], np.ndarray]] = {}

    def mean_sd(self, i: int, cycles: Sequence[tuple[float, float]], t: Arr, tau: Arr,
                qd: Arr, ordered: bool = False) -> tuple[JointStats, JointStats]:
        """:func:`stats_mean_sd` of joint ``i``'s statistics over ``cycles`` (``ordered``:
        see :func:`_cut_many`).
        """
        old, values = self.rows.get(i, ([], np.empty((0, len(fields(JointStats))))))
        keep = 0
        if cycles and cycles[0] in old:
            drop = old.index(cycles[0])  # cycles dropped from the start since
            n = len(old) - drop
            if n <= len(cycles) and cycles[n - 1] == old[-1]:
                keep, values = n, values[drop:]
        new = []
        for a, b in cycles[keep:]:
            if (i, a, b) not in self:
                self[i, a, b] = joint_stats(*_cut_many(t, tau, qd, a, b, ordered))
            new.append(stat_values(self[i, a, b]))
        values = np.vstack([values[:keep], np.array(new)]) if new else values[:keep]
        self.rows[i] = (list(cycles), values)
        return mean_sd_rows(values)


def _cut_many(t: Arr, tau: Arr, qd: Arr, a: float, b: float, ordered: bool = False
              ) -> tuple[Arr, Arr, Arr]:
    """Samples of ``tau`` and ``qd`` on ``[a, b]`` (``statistics._cut``); with ``ordered``
    (``t`` strictly increasing) only the samples from the one before ``a`` to the one after
    ``b`` are looked at, which are all the interpolation uses: the same numbers.
    """
    if ordered:
        lo = max(int(np.searchsorted(t, a, "right")) - 1, 0)
        hi = min(int(np.searchsorted(t, b, "left")) + 1, t.size)
        t, tau, qd = t[lo:hi], tau[lo:hi], qd[lo:hi]
    ts, x = _cut(t, tau, a, b)
    return ts, x, np.interp(ts, t, qd)
