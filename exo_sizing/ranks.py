"""Exact percentiles of a stream of samples kept sorted as they come (pure numpy).

``np.percentile`` partitions every sample each time it is called; a sizing after every
stride over every frame so far would do that again for each stride. :class:`SortedColumns`
inserts each chunk's values once into a sorted array per column (and removes trimmed ones),
and :func:`sorted_percentiles` reads the ranks numpy's ``linear`` method interpolates
between, with the same arithmetic, so the numbers are those of ``np.percentile``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

Arr = np.ndarray


def sorted_percentiles(s: Arr, q: Sequence[float]) -> Arr:
    """``np.percentile(s, q)`` (method ``linear``) of a sorted 1-D array ``s`` without
    sorting it (NaN for an empty one).
    """
    return _percentiles(s.size, lambda k: s[k], q)


def _percentiles(n: int, take: Callable[[Arr], Arr], q: Sequence[float]) -> Arr:
    """The ``linear`` percentiles (numpy's) of ``n`` sorted values, ``take(ranks)`` giving the
    values at 0-based ranks.
    """
    qs = np.true_divide(np.asarray(q, float), 100)
    if n == 0:
        return np.full(qs.size, np.nan)
    vi = (n - 1) * qs
    prev = np.floor(vi)
    gamma = vi - prev
    lo = np.clip(prev.astype(np.int64), 0, n - 1)
    hi = np.clip(lo + 1, 0, n - 1)
    a, b = take(lo), take(hi)
    diff = b - a
    out = a + diff * gamma
    return np.where(gamma >= 0.5, b - diff * (1 - gamma), out)  # as numpy's _lerp


def _kth(a: Arr, b: Arr, k: int) -> float:
    """The value of 0-based rank ``k`` among the sorted arrays ``a`` and ``b`` together."""
    lo, hi = max(0, k + 1 - a.size), min(k + 1, b.size)
    while lo < hi:  # i values from b and k + 1 - i from a are the k + 1 smallest
        i = (lo + hi) // 2
        if b[i] < a[k - i]:
            lo = i + 1
        else:
            hi = i
    j = k + 1 - lo
    return float(max(a[j - 1] if j > 0 else -np.inf, b[lo - 1] if lo > 0 else -np.inf))


class SortedColumns:
    """Per column, the values added and not removed, sorted: a large array and a small one
    that new values go into, merged into the large one once it holds an eighth as many
    (so that a growing record is not copied for every chunk).
    """

    def __init__(self, columns: int) -> None:
        """``columns`` empty columns."""
        self.big = [np.empty(0) for _ in range(columns)]
        self.small = [np.empty(0) for _ in range(columns)]

    @property
    def cols(self) -> list[Arr]:
        """Every column's values, sorted (merged)."""
        self._merge()
        return self.big

    def add(self, values: Arr, keep: Arr) -> None:
        """Insert ``values[keep[:, c], c]`` into column ``c`` (``values``, ``keep``: (n, C))."""
        for c, small in enumerate(self.small):
            v = np.sort(values[keep[:, c], c])
            if v.size:
                self.small[c] = np.insert(small, np.searchsorted(small, v), v)
                if self.small[c].size > max(self.big[c].size // 8, _SMALL):
                    self._merge(c)

    def _merge(self, column: int | None = None) -> None:
        for c in range(len(self.big)) if column is None else (column,):
            v = self.small[c]
            if v.size:
                big = self.big[c]
                self.big[c] = np.insert(big, np.searchsorted(big, v), v)
                self.small[c] = np.empty(0)

    def remove(self, values: Arr, keep: Arr) -> None:
        """Take out ``values[keep[:, c], c]`` from column ``c``: values added before."""
        self._merge()
        for c, col in enumerate(self.big):
            v = np.sort(values[keep[:, c], c])
            if not v.size:
                continue
            # equal values take consecutive places: the k-th copy of a value the k-th place
            at = np.searchsorted(col, v) + (np.arange(v.size) - np.searchsorted(v, v))
            if at[-1] >= col.size or not np.array_equal(col[at], v):
                raise ValueError(f"column {c}: removing values that were not added")
            self.big[c] = np.delete(col, at)

    def percentiles(self, q: Sequence[float]) -> Arr:
        """(len(q), C): :func:`sorted_percentiles` of every column."""
        out = []
        for big, small in zip(self.big, self.small, strict=True):
            def take(ranks: Arr, big: Arr = big, small: Arr = small) -> Arr:
                return np.array([_kth(big, small, int(k)) for k in ranks])
            out.append(_percentiles(big.size + small.size, take, q))
        return np.column_stack(out)

    def __len__(self) -> int:
        return len(self.big)


_SMALL = 4096  # values a column's small array may hold before any merge
