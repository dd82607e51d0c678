"""Exact percentiles of a stream of samples kept sorted as they come (pure numpy).

``np.percentile`` partitions every sample each time it is called; a sizing after every
stride over every frame so far would do that again for each stride. :class:`SortedColumns`
inserts each chunk's values once into a sorted array per column (and removes trimmed ones),
and :func:`sorted_percentiles` reads the ranks numpy's ``linear`` method interpolates
between, with the same arithmetic, so the numbers are those of ``np.percentile``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

Arr = np.ndarray


def sorted_percentiles(s: Arr, q: Sequence[float]) -> Arr:
    """``np.percentile(s, q)`` (method ``linear``) of a sorted 1-D array ``s`` without
    sorting it (NaN for an empty one).
    """
    qs = np.true_divide(np.asarray(q, float), 100)
    n = s.size
    if n == 0:
        return np.full(qs.size, np.nan)
    vi = (n - 1) * qs
    prev = np.floor(vi)
    gamma = vi - prev
    lo = np.clip(prev.astype(np.int64), 0, n - 1)
    hi = np.clip(lo + 1, 0, n - 1)
    a, b = s[lo], s[hi]
    diff = b - a
    out = a + diff * gamma
    return np.where(gamma >= 0.5, b - diff * (1 - gamma), out)  # as numpy's _lerp


class SortedColumns:
    """Per column, the values added and not removed, sorted."""

    def __init__(self, columns: int) -> None:
        """``columns`` empty columns."""
        self.cols = [np.empty(0) for _ in range(columns)]

    def add(self, values: Arr, keep: Arr) -> None:
        """Insert ``values[keep[:, c], c]`` into column ``c`` (``values``, ``keep``: (n, C))."""
        for c, col in enumerate(self.cols):
            v = np.sort(values[keep[:, c], c])
            if v.size:
                self.cols[c] = np.insert(col, np.searchsorted(col, v), v)

    def remove(self, values: Arr, keep: Arr) -> None:
        """Take out ``values[keep[:, c], c]`` from column ``c``: values added before."""
        for c, col in enumerate(self.cols):
            v = np.sort(values[keep[:, c], c])
            if not v.size:
                continue
            # equal values take consecutive places: the k-th copy of a value the k-th place
            at = np.searchsorted(col, v) + (np.arange(v.size) - np.searchsorted(v, v))
            if at[-1] >= col.size or not np.array_equal(col[at], v):
                raise ValueError(f"column {c}: removing values that were not added")
            self.cols[c] = np.delete(col, at)

    def percentiles(self, q: Sequence[float]) -> Arr:
        """(len(q), C): :func:`sorted_percentiles` of every column."""
        return np.column_stack([sorted_percentiles(col, q) for col in self.cols])

    def __len__(self) -> int:
        return len(self.cols)
