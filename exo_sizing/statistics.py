"""Torque/speed statistics of a joint stream (peaks, RMS, positive and negative work) and
its cutting into cycles.
"""

from __future__ import annotations

import itertools
import operator
from collections.abc import Sequence
from dataclasses import dataclass, fields

import numpy as np
from numpy.typing import ArrayLike, NDArray

Arr = NDArray[np.float64]


@dataclass(frozen=True)
class JointStats:
    """Statistics of one joint over one stretch of time (a cycle or the whole recording)."""

    peak_torque: float  # max |tau|, N m
    rms_torque: float  # N m
    peak_speed: float  # max |qd|, rad/s
    peak_power: float  # max |P|, W
    peak_positive_power: float  # max(P, 0), W
    peak_negative_power: float  # min(P, 0), W (<= 0)
    mean_positive_power: float  # time mean of max(P, 0), W
    mean_negative_power: float  # time mean of min(P, 0), W (<= 0)
    positive_work: float  # integral of max(P, 0), J
    negative_work: float  # integral of min(P, 0), J (<= 0)
    p95_torque: float  # of |tau|
    p99_torque: float
    p95_speed: float  # of |qd|
    p99_speed: float
    duration: float  # s


def empty_stats() -> JointStats:
    """Statistics of a stretch without a finite sample: NaN everywhere, duration 0."""
    return JointStats(**{f.name: float("nan") for f in fields(JointStats)} | {"duration": 0.0})


stat_values = operator.attrgetter(*(f.name for f in fields(JointStats)))  # JointStats -> tuple


def _trapz(y: Arr, t: Arr) -> float:
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t))) if y.size > 1 else 0.0


def interval_work(p0: Arr, p1: Arr, dt: Arr) -> tuple[Arr, Arr]:
    """Positive and negative work of each interval from power ``p0`` to ``p1`` over ``dt``
    (elementwise), split at the zero crossing so that a sign change between samples is
    integrated exactly (piecewise linear power).
    """
    same = p0 * p1 >= 0
    area = 0.5 * (p0 + p1) * dt
    pos = np.where(same & (p0 + p1 > 0), area, 0.0)
    neg = np.where(same & (p0 + p1 < 0), area, 0.0)
    cross = ~same
    with np.errstate(divide="ignore", invalid="ignore"):
        frac = np.where(cross, p0 / (p0 - p1), 0.0)  # share of dt before the zero
    a0 = 0.5 * p0 * frac * dt
    a1 = 0.5 * p1 * (1.0 - frac) * dt
    pos += np.where(cross, np.maximum(a0, 0) + np.maximum(a1, 0), 0.0)
    neg += np.where(cross, np.minimum(a0, 0) + np.minimum(a1, 0), 0.0)
    return pos, neg


def _clipped_work(t: Arr, p: Arr) -> tuple[float, float]:
    """Positive and negative work of power samples ``p`` (:func:`interval_work`, summed)."""
    if p.size < 2:
        return 0.0, 0.0
    pos, neg = interval_work(p[:-1], p[1:], np.diff(t))
    return float(pos.sum()), float(neg.sum())


def joint_stats(t: ArrayLike, tau: ArrayLike, qd: ArrayLike) -> JointStats:
    """Statistics of torque ``tau`` (N m) and speed ``qd`` (rad/s) sampled at times ``t``.

    Time means weight samples by the trapezoid rule (uneven sampling is fine).
    """
    t, tau, qd = (np.asarray(x, dtype=float) for x in (t, tau, qd))
    ok = np.isfinite(t) & np.isfinite(tau) & np.isfinite(qd)
    t, tau, qd = t[ok], tau[ok], qd[ok]
    if t.size == 0:
        return empty_stats()
    p = tau * qd
    span = float(t[-1] - t[0])
    pos_w, neg_w = _clipped_work(t, p)
    abs_tau, abs_qd = np.abs(tau), np.abs(qd)
    rms = np.sqrt(_trapz(tau**2, t) / span) if span > 0 else float(abs_tau[0])
    return _stats(float(abs_tau.max()), float(rms), float(abs_qd.max()), float(np.abs(p).max()),
                  float(p.max()), float(p.min()), pos_w, neg_w, span, abs_tau, abs_qd)


def _stats(peak_tau: float, rms: float, peak_qd: float, peak_p: float, p_max: float,
           p_min: float, pos_w: float, neg_w: float, span: float, abs_tau: Arr, abs_qd: Arr
           ) -> JointStats:
    """A JointStats from its extremes and sums; percentiles of ``abs_tau`` and ``abs_qd``."""
    (p95_tau, p99_tau), (p95_qd, p99_qd) = (np.percentile(x, (95, 99)).tolist()
                                            for x in (abs_tau, abs_qd))
    return JointStats(
        peak_torque=peak_tau,
        rms_torque=rms,
        peak_speed=peak_qd,
        peak_power=peak_p,
        peak_positive_power=max(p_max, 0.0),
        peak_negative_power=min(p_min, 0.0),
        mean_positive_power=pos_w / span if span > 0 else 0.0,
        mean_negative_power=neg_w / span if span > 0 else 0.0,
        positive_work=pos_w,
        negative_work=neg_w,
        p95_torque=p95_tau,
        p99_torque=p99_tau,
        p95_speed=p95_qd,
        p99_speed=p99_qd,
        duration=span,
    )


def stats_mean_sd(items: Sequence[JointStats]) -> tuple[JointStats, JointStats]:
    """Field-wise mean and (sample, ddof=1; 0 for one item) standard deviation."""
    return mean_sd_rows(np.array([stat_values(s) for s in items]).reshape(
        len(items), len(fields(JointStats))))


def mean_sd_rows(a: Arr) -> tuple[JointStats, JointStats]:
    """:func:`stats_mean_sd` of statistics given as rows of their values (n, fields)."""
    if not len(a):
        nan = [float("nan")] * len(fields(JointStats))
        return JointStats(*nan), JointStats(*nan)
    sd = a.std(axis=0, ddof=1) if len(a) > 1 else np.zeros(a.shape[1])
    return JointStats(*a.mean(axis=0).tolist()), JointStats(*sd.tolist())


def heel_strikes_from_force(t: ArrayLike, fz: ArrayLike, threshold: float = 20.0) -> Arr:
    """Times where the vertical foot force rises through ``threshold`` (linear interpolation
    between samples; NaN counts as unloaded).
    """
    t = np.asarray(t, dtype=float)
    f = np.nan_to_num(np.asarray(fz, dtype=float), nan=0.0)
    k = np.flatnonzero((f[:-1] < threshold) & (f[1:] >= threshold))
    frac = (threshold - f[k]) / (f[k + 1] - f[k])
    return t[k] + frac * (t[k + 1] - t[k])


def cycles_from_events(events: ArrayLike) -> list[tuple[float, float]]:
    """Complete cycles ``[e_k, e_k+1)`` between consecutive events (sorted, deduplicated)."""
    e = np.unique(np.asarray(events, dtype=float)).tolist()
    return list(itertools.pairwise(e))


def cycles_from_window(t: ArrayLike, window: float) -> list[tuple[float, float]]:
    """Complete windows of ``window`` s from the first sample (a trailing partial one dropped)."""
    t = np.asarray(t, dtype=float)
    if t.size < 2 or window <= 0:
        return []
    n = int(np.floor((t[-1] - t[0]) / window + 1e-9))
    return [(t[0] + k * window, t[0] + (k + 1) * window) for k in range(n)]


def _cut(t: Arr, x: Arr, a: float, b: float) -> tuple[Arr, Arr]:
    """Samples of ``x`` on ``[a, b]`` with interpolated end points (exact cycle bounds)."""
    inner = (t > a) & (t < b)
    ts = np.concatenate([[a], t[inner], [b]])
    return ts, np.interp(ts, t, x)


def cycle_curves(t: ArrayLike, x: ArrayLike, cycles: Sequence[tuple[float, float]],
                 n: int = 101) -> Arr:
    """``x`` on each cycle resampled at ``n`` points of 0..100 % (rows = cycles)."""
    t, x = np.asarray(t, dtype=float), np.asarray(x, dtype=float)
    pct = np.linspace(0.0, 1.0, n)
    return np.array([np.interp(a + pct * (b - a), t, x) for a, b in cycles]).reshape(-1, n)
