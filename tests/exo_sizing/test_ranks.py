"""Percentiles from sorted columns (``exo_sizing.ranks``) are ``np.percentile``'s, bit for
bit, for any size (1 to a few hundred samples), with ties, after values are added in
chunks and some removed again.
"""

from __future__ import annotations

import numpy as np
import pytest

from exo_sizing.ranks import SortedColumns, _kth, sorted_percentiles

Q = [0, 5, 50, 95, 99, 100]


def test_sorted_percentiles_are_numpys():
    rng = np.random.default_rng(11)
    for k in range(2000):
        n = int(rng.integers(1, 400))
        x = rng.normal(size=n) * 10.0 ** rng.integers(-3, 4)
        if k % 3 == 0:
            x = np.round(x, 1)  # ties
        assert np.array_equal(sorted_percentiles(np.sort(x), Q), np.percentile(x, Q)), n
    assert np.isnan(sorted_percentiles(np.empty(0), Q)).all()


def test_columns_add_and_remove_in_chunks():
    rng = np.random.default_rng(5)
    values = np.round(rng.normal(size=(900, 3)), 1)
    keep = rng.random((900, 3)) > 0.2
    keep[:, 2] = False  # a column without any value
    cols = SortedColumns(3)
    for a in range(0, 900, 70):
        cols.add(values[a:a + 70], keep[a:a + 70])
    cols.remove(values[:210], keep[:210])  # the first three chunks trimmed
    for c in range(2):
        left = values[210:, c][keep[210:, c]]
        assert np.array_equal(cols.cols[c], np.sort(left))
        assert np.array_equal(cols.percentiles([95, 99])[:, c], np.percentile(left, [95, 99]))
    assert np.isnan(cols.percentiles([95])[:, 2]).all()
    with pytest.raises(ValueError, match="not added"):
        cols.remove(values[:1] + 100.0, keep[:1])


def test_rank_among_two_sorted_arrays():
    rng = np.random.default_rng(2)
    for _ in range(300):
        a = np.sort(np.round(rng.normal(size=int(rng.integers(0, 50))), 1))
        b = np.sort(np.round(rng.normal(size=int(rng.integers(0, 50))), 1))
        both = np.sort(np.concatenate([a, b]))
        assert [_kth(a, b, k) for k in range(both.size)] == both.tolist()


def test_growing_columns_merge_and_stay_numpys():
    """A record long enough for the small arrays to be merged into the large ones several
    times: after every chunk the percentiles are np.percentile's of everything added.
    """
    rng = np.random.default_rng(9)
    cols = SortedColumns(2)
    seen = np.empty((0, 2))
    for _ in range(60):
        chunk = np.round(rng.normal(size=(700, 2)) * 20, 2)
        cols.add(chunk, np.ones(chunk.shape, bool))
        seen = np.vstack([seen, chunk])
        want = np.percentile(seen, [95, 99], axis=0)
        assert np.array_equal(cols.percentiles([95, 99]), want)
    assert any(b.size for b in cols.big)  # both in use at the last check
    assert any(s.size for s in cols.small)
    assert all(np.array_equal(c, np.sort(seen[:, i])) for i, c in enumerate(cols.cols))
