"""Signals cut at heel strikes and resampled over the gait cycle (0-100 %, 101 points)."""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from exo_sizing.actuator_sizing import cycle_curves

POINTS = 101  # 0, 1, ..., 100 % of the cycle


@dataclass(frozen=True)
class CycleStats:
    """Curves over the cycle of one signal and leg: rows = cycles kept."""

    curves: np.ndarray  # (n_cycles, POINTS)
    dropped: int  # cycles left out: a gap (NaN) or no sample inside

    @property
    def n(self) -> int:
        """Number of cycles averaged."""
        return int(self.curves.shape[0])

    @property
    def mean(self) -> np.ndarray:
        """Mean curve (NaN when no cycle)."""
        return self.curves.mean(axis=0) if self.n else np.full(POINTS, np.nan)

    @property
    def sd(self) -> np.ndarray:
        """Sample standard deviation across cycles (zero for one cycle)."""
        if self.n < 2:
            return np.zeros(POINTS) if self.n else np.full(POINTS, np.nan)
        return self.curves.std(axis=0, ddof=1)


def cycles_of(strikes: Sequence[float] | np.ndarray) -> list[tuple[float, float]]:
    """Heel strike to next heel strike of one leg, as (start, end) pairs in time order."""
    hs = np.unique(np.asarray(strikes, float))
    return [(float(a), float(b)) for a, b in itertools.pairwise(hs) if b > a]


def normalise(t: np.ndarray, x: np.ndarray, strikes: Sequence[float] | np.ndarray,
              points: int = POINTS) -> CycleStats:
    """``x(t)`` on every complete cycle of ``strikes``, resampled at ``points`` (linear).

    A cycle is kept only when the samples cover it (``t`` starts at or before its heel strike
    and ends at or after the next) and the samples it is interpolated from (those inside it
    and the two bracketing it) carry no NaN.
    """
    t, x = np.asarray(t, float), np.asarray(x, float)
    kept, dropped = [], 0
    for a, b in cycles_of(strikes):
        i0 = max(int(np.searchsorted(t, a, "right")) - 1, 0)
        i1 = int(np.searchsorted(t, b, "left"))
        if t.size == 0 or t[0] > a or t[-1] < b or not np.all(np.isfinite(x[i0:i1 + 1])):
            dropped += 1
            continue
        kept.append((a, b))
    curves = cycle_curves(t, x, kept, points) if kept else np.zeros((0, points))
    return CycleStats(curves, dropped)


def toe_off_percent(strikes: Sequence[float] | np.ndarray,
                    toe_offs: Sequence[float] | np.ndarray) -> np.ndarray:
    """Per complete cycle, the first toe off inside it as % of the cycle (stance share)."""
    to = np.sort(np.asarray(toe_offs, float))
    out = []
    for a, b in cycles_of(strikes):
        inside = to[(to > a) & (to < b)]
        if inside.size:
            out.append(100.0 * (inside[0] - a) / (b - a))
    return np.array(out)
