"""Motor search over a stream of samples, one chunk at a time (pure numpy).

:func:`exo_sizing.selection.select_motor` looks at every sample each time it runs.
A live sizing after every stride over the last two minutes would redo that for every kept
sample. Every requirement of a
(motor, ratio) pair is a sum, a maximum or a minimum over the samples, so here each chunk of
samples is reduced once, when it is complete (:func:`demand_chunk`), and a selection over any
run of consecutive chunks combines those reductions (:func:`select_chunks`): the cost of a
sizing no longer grows with the history kept. The numbers are those of ``select_motor`` on
the same samples, up to the order of the floating-point sums. The whole-record statistics
(:func:`exo_sizing.statistics.joint_stats`) are combined the same way
(:func:`stats_chunk`, :func:`whole_stats`), except their percentiles, which need the samples.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from exo_sizing.catalogue import SizingError, SizingSettings
from exo_sizing.selection import Arr, Selection, candidate, choose
from exo_sizing.statistics import JointStats, empty_stats, interval_work


@dataclass(frozen=True)
class DemandChunk:
    """Reductions of one chunk of samples, per (motor, ratio) pair (rows, catalogue order:
    motors, then their ratios) and joint (columns).
    """

    t0: float  # first sample time
    t1: float  # last sample time
    energy: Arr  # (P, J) trapezoid integral of tau_m^2 between the chunk's samples
    lead: Arr  # (P, J) the same over the interval from the previous chunk's last sample
    peak: Arr  # (P, J) max |tau_m|
    speed: Arr  # (P, J) max |w_m|
    envelope: Arr  # (P, J) min over samples of available / required torque (inf if none)
    biggest: Arr  # (J,) max |tau|


def _rows(x: Arr) -> Arr:
    return np.nan_to_num(np.asarray(x, dtype=float)).reshape(len(x), -1)


def demand_chunk(
    t: Arr,
    tau: Arr,
    qd: Arr,
    qdd: Arr,
    settings: SizingSettings,
    prev: tuple[float, Arr, Arr, Arr] | None = None,
) -> DemandChunk:
    """Reduce samples ``t`` (n,), ``tau``/``qd``/``qdd`` (n, J); ``prev`` is the previous
    chunk's last sample ``(t, tau, qd, qdd)`` (None for the first chunk), for the interval
    that joins them.
    """
    if not settings.motors:
        raise SizingError("the actuator catalogue has no motors")
    t = np.asarray(t, dtype=float)
    tau, qd, qdd = _rows(tau), _rows(qd), _rows(qdd)
    if prev is not None:
        t = np.concatenate([[prev[0]], t])
        tau, qd, qdd = (np.vstack([_rows(np.atleast_2d(p)), x])
                        for p, x in zip(prev[1:], (tau, qd, qdd), strict=True))
    dt = np.diff(t)[:, None]
    skip = 0 if prev is None else 1  # the previous sample only joins the intervals
    parts: dict[str, list[Arr]] = {k: [] for k in ("energy", "lead", "peak", "speed", "env")}
    for m in settings.motors:
        eta = m.efficiency if m.efficiency is not None else settings.efficiency
        r = np.asarray(m.ratios or settings.ratios, dtype=float)[:, None, None]
        tau_m = settings.safety_factor * tau / (r * eta) + m.rotor_inertia * r * qdd
        w_m = settings.speed_factor * r * qd
        sq = tau_m**2
        area = 0.5 * (sq[:, 1:] + sq[:, :-1]) * dt  # (R, n - 1, J)
        parts["lead"].append(area[:, 0] if skip else np.zeros((r.size, tau.shape[1])))
        parts["energy"].append(area[:, skip:].sum(axis=1))
        abs_tau = np.abs(tau_m[:, skip:])
        parts["peak"].append(abs_tau.max(axis=1))
        parts["speed"].append(np.abs(w_m[:, skip:]).max(axis=1))
        with np.errstate(divide="ignore", invalid="ignore"):
            env = m.peak_envelope(w_m[:, skip:])
            share = np.where(abs_tau > 0, env / np.where(abs_tau > 0, abs_tau, 1.0), np.inf)
        parts["env"].append(share.min(axis=1))
    stack = {k: np.concatenate(v) for k, v in parts.items()}
    return DemandChunk(
        float(t[skip]), float(t[-1]), stack["energy"], stack["lead"], stack["peak"],
        stack["speed"], stack["env"], np.abs(tau[skip:]).max(axis=0),
    )


def select_chunks(chunks: Sequence[DemandChunk], settings: SizingSettings) -> list[Selection]:
    """Per joint, ``select_motor`` over the samples of consecutive ``chunks``."""
    if not chunks:
        raise SizingError("no samples to select a motor for")
    energy = np.sum([c.energy for c in chunks], axis=0)
    if len(chunks) > 1:
        energy = energy + np.sum([c.lead for c in chunks[1:]], axis=0)
    peak = np.max([c.peak for c in chunks], axis=0)
    speed = np.max([c.speed for c in chunks], axis=0)
    env = np.min([c.envelope for c in chunks], axis=0)
    biggest = np.max([c.biggest for c in chunks], axis=0)
    span = chunks[-1].t1 - chunks[0].t0
    rms = np.sqrt(energy / span) if span > 0 else peak
    pairs = [
        (m, float(ratio), m.efficiency if m.efficiency is not None else settings.efficiency)
        for m in settings.motors
        for ratio in (m.ratios or settings.ratios)
    ]
    inf = np.inf
    limits = np.array([[m.rated_torque, m.peak_torque, m.no_load_speed] for m, _, _ in pairs])
    with np.errstate(divide="ignore", invalid="ignore"):  # _share of every pair and joint
        margins = np.stack([np.where(rms > 0, limits[:, :1] / rms, inf),
                            np.where(peak > 0, limits[:, 1:2] / peak, inf),
                            np.where(speed > 0, limits[:, 2:] / speed, inf), env])  # (4, P, J)
    worst = margins.min(axis=0)
    out = []
    for j in range(biggest.size):
        p = _pick(pairs, worst[:, j], settings)
        m, ratio, eta = pairs[p]
        picked = candidate(m, ratio, eta, float(rms[p, j]), float(peak[p, j]),
                           float(speed[p, j]), float(env[p, j]))
        out.append(choose([picked], float(biggest[j]), settings, total=len(pairs)))
    return out


def _pick(pairs: Sequence[tuple[Any, float, float]], worst: Arr, settings: SizingSettings
          ) -> int:
    """The pair :func:`~exo_sizing.selection.choose` takes, from each pair's smallest
    margin: the lightest feasible one, else the one with the largest smallest margin.
    """
    order = {m.name: i for i, m in enumerate(settings.motors)}
    ok = [p for p in range(len(pairs)) if worst[p] >= 1.0]
    if ok:
        return min(ok, key=lambda p: (pairs[p][0].mass, pairs[p][1], order[pairs[p][0].name]))
    return max(range(len(pairs)),
               key=lambda p: (float(worst[p]), -pairs[p][0].mass, -pairs[p][1]))


@dataclass(frozen=True)
class StatsChunk:
    """Per joint (columns), the sums, maxima and minima of ``joint_stats`` over one chunk's
    finite samples; the intervals that join chunks are added by :func:`whole_stats`.
    """

    first: Arr  # (3, J) t, tau, qd of each joint's first finite sample (NaN: none)
    last: Arr  # (3, J) and of its last
    energy: Arr  # (J,) trapezoid integral of tau^2 between the finite samples
    pos: Arr  # (J,) positive work
    neg: Arr  # (J,) negative work
    peak: Arr  # (4, J) max |tau|, max |qd|, max |P|, max P (-inf: none)
    low: Arr  # (J,) min P (inf: none)


def stats_chunk(t: Arr, tau: Arr, qd: Arr) -> StatsChunk:
    """Reduce samples ``t`` (n,), ``tau``/``qd`` (n, J) for :func:`whole_stats`."""
    t = np.asarray(t, dtype=float)
    tau, qd = (np.asarray(x, dtype=float).reshape(t.size, -1) for x in (tau, qd))
    n_j = tau.shape[1]
    first, last = np.full((3, n_j), np.nan), np.full((3, n_j), np.nan)
    energy, pos, neg = np.zeros(n_j), np.zeros(n_j), np.zeros(n_j)
    peak, low = np.full((4, n_j), -np.inf), np.full(n_j, np.inf)
    if t.size and np.isfinite(t).all() and np.isfinite(tau).all() and np.isfinite(qd).all():
        return _stats_finite(t, tau, qd)
    for j in range(n_j):
        ok = np.isfinite(t) & np.isfinite(tau[:, j]) & np.isfinite(qd[:, j])
        ts, x, v = t[ok], tau[ok, j], qd[ok, j]
        if ts.size == 0:
            continue
        first[:, j], last[:, j] = (ts[0], x[0], v[0]), (ts[-1], x[-1], v[-1])
        p, dt = x * v, np.diff(ts)
        sq = x**2
        energy[j] = np.sum(0.5 * (sq[1:] + sq[:-1]) * dt)
        w = interval_work(p[:-1], p[1:], dt)
        pos[j], neg[j] = w[0].sum(), w[1].sum()
        peak[:, j] = np.abs(x).max(), np.abs(v).max(), np.abs(p).max(), p.max()
        low[j] = p.min()
    return StatsChunk(first, last, energy, pos, neg, peak, low)


def _stats_finite(t: Arr, tau: Arr, qd: Arr) -> StatsChunk:
    """:func:`stats_chunk` of samples without NaN, every joint at once (rows of ``(J, n)``
    copies, so each sum runs over one contiguous row as the per-joint loop's does).
    """
    x, v = np.ascontiguousarray(tau.T), np.ascontiguousarray(qd.T)
    p, dt = x * v, np.diff(t)
    sq = x**2
    pos, neg = interval_work(p[:, :-1], p[:, 1:], dt)
    ends = (np.vstack([np.full(x.shape[0], t[k]), x[:, k], v[:, k]]) for k in (0, -1))
    first, last = next(ends), next(ends)
    return StatsChunk(
        first, last, np.sum(0.5 * (sq[:, 1:] + sq[:, :-1]) * dt, axis=1),
        pos.sum(axis=1), neg.sum(axis=1),
        np.vstack([np.abs(x).max(axis=1), np.abs(v).max(axis=1), np.abs(p).max(axis=1),
                   p.max(axis=1)]),
        p.min(axis=1),
    )


def whole_stats(chunks: Sequence[StatsChunk], t: Arr, tau: Arr, qd: Arr,
                ranks: Arr | None = None) -> list[JointStats]:
    """Per joint, ``joint_stats`` over the samples of consecutive ``chunks``; ``t`` (n,) and
    ``tau``/``qd`` (n, J) are those samples (for the percentiles), NaN included. ``ranks``
    (4, J): their p95 and p99 of ``|tau|``, then of ``|qd|``, when already known.
    """
    if not chunks:
        raise SizingError("no samples for statistics")
    first = np.stack([c.first for c in chunks])  # (C, 3, J)
    last = np.stack([c.last for c in chunks])
    peak = np.max([c.peak for c in chunks], axis=0)
    low = np.min([c.low for c in chunks], axis=0)
    # a chunk without finite samples of a joint adds zeros to its sums
    sums = {k: np.sum([getattr(c, k) for c in chunks], axis=0) for k in ("energy", "pos", "neg")}
    if ranks is None:
        ranks = _percentiles(t, tau, qd)
    out = []
    for j in range(first.shape[2]):
        k = np.flatnonzero(np.isfinite(first[:, 0, j]))  # chunks with finite samples
        if k.size == 0:
            out.append(empty_stats())
            continue
        a, b = last[k[:-1], :, j], first[k[1:], :, j]  # the joining intervals
        dt = b[:, 0] - a[:, 0]
        lead_pos, lead_neg = interval_work(a[:, 1] * a[:, 2], b[:, 1] * b[:, 2], dt)
        energy = sums["energy"][j] + np.sum(0.5 * (a[:, 1]**2 + b[:, 1]**2) * dt)
        pos_w = float(sums["pos"][j] + lead_pos.sum())
        neg_w = float(sums["neg"][j] + lead_neg.sum())
        span = float(last[k[-1], 0, j] - first[k[0], 0, j])
        if ranks is not None:
            p95_t, p99_t, p95_v, p99_v = ranks[:, j]
        else:
            x, v = np.abs(tau[:, j]), np.abs(qd[:, j])
            ok = np.isfinite(t) & np.isfinite(x) & np.isfinite(v)
            p95_t, p99_t = np.percentile(x[ok], [95, 99])
            p95_v, p99_v = np.percentile(v[ok], [95, 99])
        rms = np.sqrt(energy / span) if span > 0 else abs(first[k[0], 1, j])
        out.append(JointStats(
            peak_torque=float(peak[0, j]),
            rms_torque=float(rms),
            peak_speed=float(peak[1, j]),
            peak_power=float(peak[2, j]),
            peak_positive_power=float(max(peak[3, j], 0.0)),
            peak_negative_power=float(min(low[j], 0.0)),
            mean_positive_power=pos_w / span if span > 0 else 0.0,
            mean_negative_power=neg_w / span if span > 0 else 0.0,
            positive_work=pos_w,
            negative_work=neg_w,
            p95_torque=float(p95_t),
            p99_torque=float(p99_t),
            p95_speed=float(p95_v),
            p99_speed=float(p99_v),
            duration=span,
        ))  # fmt: skip
    return out


def _percentiles(t: Arr, tau: Arr, qd: Arr) -> Arr | None:
    """Rows p95 and p99 of ``|tau|``, then of ``|qd|`` (4, J), in one pass over columns
    without NaN; None when a sample is not finite (then each joint drops its own).
    """
    if not (np.isfinite(t).all() and np.isfinite(tau).all() and np.isfinite(qd).all()):
        return None
    both = np.abs(np.hstack([tau, qd]))
    r = np.percentile(both, [95, 99], axis=0)  # (2, 2J)
    n_j = tau.shape[1]
    return np.vstack([r[:, :n_j], r[:, n_j:]])


def merge_demand(a: DemandChunk, b: DemandChunk) -> DemandChunk:
    """One chunk's reductions from two consecutive ones (``b`` right after ``a``)."""
    return DemandChunk(
        a.t0, b.t1, a.energy + b.lead + b.energy, a.lead, np.maximum(a.peak, b.peak),
        np.maximum(a.speed, b.speed), np.minimum(a.envelope, b.envelope),
        np.maximum(a.biggest, b.biggest),
    )


def merge_stats(a: StatsChunk, b: StatsChunk) -> StatsChunk:
    """One chunk's statistics from two consecutive ones: the interval joining each joint's
    last finite sample in ``a`` to its first in ``b`` is added to the sums.
    """
    both = np.isfinite(a.last[0]) & np.isfinite(b.first[0])
    x0, x1 = np.where(both, a.last, 0.0), np.where(both, b.first, 0.0)
    dt = x1[0] - x0[0]
    lead_pos, lead_neg = interval_work(x0[1] * x0[2], x1[1] * x1[2], dt)
    first = np.where(np.isfinite(a.first[0]), a.first, b.first)
    last = np.where(np.isfinite(b.last[0]), b.last, a.last)
    return StatsChunk(
        first, last, a.energy + b.energy + 0.5 * (x0[1] ** 2 + x1[1] ** 2) * dt,
        a.pos + b.pos + lead_pos, a.neg + b.neg + lead_neg, np.maximum(a.peak, b.peak),
        np.minimum(a.low, b.low),
    )
