"""Chunked motor search and the live sizing step against the whole-record formulations."""

import dataclasses
import itertools

import numpy as np
import pytest

from exo_core.names import COORDINATES, JOINTS
from exo_pipeline.live_steps import SizingStep
from exo_pipeline.sizing_outputs import DEFAULT_ACTUATORS
from exo_sizing import catalogue, selection, statistics
from exo_sizing.streaming import demand_chunk, select_chunks, stats_chunk, whole_stats

# Reordered sums of n <= 6,000 positive terms differ by at most n * eps relative (~1e-12);
# everything else (maxima, minima, the choice) is exact.
REL = 1e-11


@pytest.fixture(scope="module")
def settings():
    return catalogue.load_actuators(DEFAULT_ACTUATORS)


def _walk(n=6000, seed=3):
    """Gait-like torques of six joints at ~1 kHz (uneven steps): some joints fit a motor,
    one needs none (all zero), one fits nothing (too big); one NaN sample.
    """
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.7e-3, 1.3e-3, n))
    ph = 2 * np.pi * t / 1.1
    amp = np.array([60.0, 45.0, 110.0, 0.0, 2000.0, 8.0])
    tau = amp * np.sin(ph[:, None] + np.arange(6)) + rng.normal(0, 1, (n, 6)) * (amp > 0)
    qd = 4.0 * np.cos(ph[:, None] + np.arange(6))
    qdd = -20.0 * np.sin(ph[:, None] + np.arange(6))
    tau[n // 2, 1] = np.nan
    return t, tau, qd, qdd


def _same(a, b):
    assert (a is None) == (b is None)
    if a is None:
        return
    assert (a.motor.name, a.ratio, a.efficiency) == (b.motor.name, b.ratio, b.efficiency)
    for f in ("required_continuous_torque", "required_peak_torque", "required_motor_speed"):
        assert getattr(a, f) == pytest.approx(getattr(b, f), rel=REL, abs=0.0), f
    assert a.margins.keys() == b.margins.keys()
    for k, v in b.margins.items():
        assert a.margins[k] == pytest.approx(v, rel=REL, abs=0.0), k


def _same_stats(a, b):
    """Whole-record statistics: sums to REL (their order differs), the rest exact."""
    for f in dataclasses.fields(statistics.JointStats):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if np.isnan(y):
            assert np.isnan(x), f.name
        else:
            assert x == pytest.approx(y, rel=REL, abs=1e-12), f.name


def _chunked(t, tau, qd, qdd, settings, bounds):
    demand, stats = [], []
    for a, b in itertools.pairwise(bounds):
        prev = None if a == 0 else (t[a - 1], tau[a - 1], qd[a - 1], qdd[a - 1])
        demand.append(demand_chunk(t[a:b], tau[a:b], qd[a:b], qdd[a:b], settings, prev))
        stats.append(stats_chunk(t[a:b], tau[a:b], qd[a:b]))
    return demand, stats


@pytest.mark.parametrize("nan", [True, False], ids=["nan", "finite"])
def test_chunked_whole_stats_equal_joint_stats(settings, nan):
    """NaN samples (one joint without a finite sample in a whole chunk, one joint without
    any), random chunk bounds, leading chunks dropped: ``joint_stats`` of the samples left.
    Without NaN, the chunks and percentiles take their all-joints-at-once path.
    """
    t, tau, qd, qdd = _walk(3000)
    bounds = [0, 1, 400, 401, 1000, 1700, 2999, 3000]
    if nan:
        tau[400:1000, 2] = np.nan  # chunks 3 and 4 (400-1000) empty for joint 2
        qd[::7, 4] = np.nan
        tau[:, 5] = np.nan
    else:
        tau[np.isnan(tau)] = 0.5
    _, stats = _chunked(t, tau, qd, qdd, settings, bounds)
    for first in (0, 2, 3, 5):
        k = bounds[first]
        got = whole_stats(stats[first:], t[k:], tau[k:], qd[k:])
        for j in range(6):
            _same_stats(got[j], statistics.joint_stats(t[k:], tau[k:, j], qd[k:, j]))
    assert (got[5].duration == 0.0) == nan


@pytest.mark.parametrize("first", [0, 4])
def test_chunked_selection_equals_select_motor(settings, first):
    """Random chunk bounds (single-sample chunks included), with the leading ``first``
    chunks dropped: the selection of each joint is ``select_motor`` on the samples left.
    """
    t, tau, qd, qdd = _walk()
    rng = np.random.default_rng(7)
    cuts = sorted({*rng.choice(np.arange(1, t.size), 25, replace=False), 100, 101})
    bounds = [0, *cuts, t.size]
    chunks, _ = _chunked(t, tau, qd, qdd, settings, bounds)
    k = bounds[first]
    got = select_chunks(chunks[first:], settings)
    kinds = set()
    for j in range(6):
        ref = selection.select_motor(t[k:], tau[k:, j], qd[k:, j], qdd[k:, j], settings)
        assert got[j].limiting_factor == ref.limiting_factor
        assert got[j].candidates == ref.candidates
        _same(got[j].chosen, ref.chosen)
        _same(got[j].closest, ref.closest)
        kinds.add("none" if ref.candidates == 0 else "fits" if ref.chosen else "nothing fits")
    assert kinds == {"none", "fits", "nothing fits"}  # every branch of the choice is checked


def test_chunk_combiners_need_chunks(settings):
    with pytest.raises(catalogue.SizingError):
        select_chunks([], settings)
    with pytest.raises(catalogue.SizingError):
        whole_stats([], np.zeros(0), np.zeros((0, 6)), np.zeros((0, 6)))


def _frames(seconds, rate=1000.0, stride=1.1):
    """Walking frames for SizingStep: COORDINATES-order tau/qd/qdd and foot forces."""
    out = []
    idx = [COORDINATES.index(j) for j in JOINTS]
    for k in range(int(seconds * rate)):
        t = k / rate
        ph = 2 * np.pi * t / stride + np.arange(6)
        tau, qd, qdd = (np.zeros(len(COORDINATES)) for _ in range(3))
        tau[idx], qd[idx], qdd[idx] = 50 * np.sin(ph), 3 * np.cos(ph), -15 * np.sin(ph)
        fz = {leg: 700.0 if ((t + s) % stride) < 0.6 * stride else 0.0
              for leg, s in (("right", 0.0), ("left", 0.5 * stride))}  # fmt: skip
        out.append((t, tau, qd, qdd, fz))
    return out, idx


@pytest.mark.slow
def test_sizing_step_history_is_whole_chunks_and_matches_size_actuators(settings):
    """12 s of walking with a 4-s history: after each stride the sizing equals
    ``size_actuators`` (motor search included, no cache) on the frames the step kept, which
    are whole chunks spanning between ``history`` and ``history + chunk`` s.
    """
    step = SizingStep(settings, history=4.0, chunk=1.0)
    frames, idx = _frames(12.0)
    seen = 0
    for t, tau, qd, qdd, fz in frames:
        done = step.step(t, tau, qd, qdd, fz)
        if done is None:
            continue
        seen += 1
        end, res = done
        kt = step.kept_t
        assert kt[-1] == t
        if t > 6.0:
            assert 4.0 <= kt[-1] - kt[0] <= 5.0 + 1e-9
        assert np.all(np.diff(kt) > 0)  # no frame twice, none out of order
        rows = {round(f[0], 9): f for f in frames}
        tau_k = np.array([rows[round(x, 9)][1][idx] for x in kt])
        qd_k = np.array([rows[round(x, 9)][2][idx] for x in kt])
        qdd_k = np.array([rows[round(x, 9)][3][idx] for x in kt])
        events = {leg: np.array([s for s in hs if kt[0] <= s <= end])
                  for leg, hs in step.strikes.items()}  # fmt: skip
        ref = selection.size_actuators(kt, tau_k, qd_k, qdd_k, JOINTS, settings, events)
        assert res.cycles == ref.cycles >= 1
        for a, b in zip(res.joints, ref.joints, strict=True):
            assert a.cycles == b.cycles
            _same(a.selection.chosen, b.selection.chosen)
            assert a.cycle_mean == b.cycle_mean  # the same frames, the same formula: exact
            _same_stats(a.whole, b.whole)
    assert seen >= 9
    assert step.frames <= (4.0 + 2 * 1.0) * 1000 + 1  # kept chunks and the open one
