"""exo_pipeline.steps.JointInput: name mapping, cached per name list, as the plain loop."""

import numpy as np
import pytest

from exo_core.names import COORDINATES
from exo_pipeline.steps import InputStats, JointInput, PlateBuffer


def _loop(names, positions):
    """Reference: the per-name loop (the last finite value of a name wins)."""
    z = np.full(len(COORDINATES), np.nan)
    for n, v in zip(names, positions, strict=True):
        if n in COORDINATES and np.isfinite(v):
            z[COORDINATES.index(n)] = v
    return z


def test_parse_matches_the_loop_with_unknown_repeated_and_nonfinite_names():
    cases = [
        (["hip_r", "elbow", "knee_r"], [0.1, 9.0, 0.2]),
        (["knee_l", "hip_r"], [np.nan, 0.3]),
        (["hip_r", "hip_r", "knee_r"], [0.1, 0.4, 0.2]),
        (["hip_r", "hip_r"], [0.5, np.inf]),
        (["hip_r", "elbow", "knee_r"], [0.7, 1.0, np.nan]),  # the cached mapping again
    ]
    stats = InputStats()
    joints = JointInput("/j", stats)
    for k, (names, values) in enumerate(cases):
        z = joints.parse(float(k), names, np.array(values))
        np.testing.assert_array_equal(z, _loop(names, values))
    assert stats.notes["/j: unknown joint name 'elbow' ignored"] == 2
    assert stats.notes["/j: non-finite knee_l value dropped"] == 1
    assert stats.notes["/j: non-finite hip_r value dropped"] == 1
    assert stats.notes["/j: non-finite knee_r value dropped"] == 1
    assert stats.used["/j"] == len(cases)


def _stats_tuple(st):
    return (dict(st.received), dict(st.used), {k: dict(v) for k, v in st.rejected.items()},
            list(st.notes.items()))


@pytest.mark.parametrize("dirty", [False, True])
def test_bulk_inputs_equal_sample_by_sample(dirty: bool) -> None:
    """``PlateBuffer.add_many`` and ``JointInput.parse_many`` (the offline reader's whole-topic
    calls) give the counts, samples and interpolated values of ``add_wrench`` / ``parse``
    called per sample; with a NaN, a repeated and a backward stamp (they fall back to it).
    """
    rng = np.random.default_rng(2)
    t = 100.0 + np.arange(400) * 1e-3
    w = rng.normal(size=(400, 6))
    names = ("hip_r", "knee_r", "bogus", "ankle_r")
    pos = rng.normal(size=(400, 4))
    if dirty:
        w[7, 2], t[20], t[30], pos[40, 1] = np.nan, t[19], t[29] - 0.2, np.nan
    one, bulk = InputStats(), InputStats()
    a, b = PlateBuffer("p", "/p", one), PlateBuffer("p", "/p", bulk)
    for tk, wk in zip(t.tolist(), w.tolist(), strict=True):
        a.add_wrench(tk, tuple(wk))
    b.add_many(t, w)
    ja, jb = JointInput("/j", one), JointInput("/j", bulk)
    za = [z for tk, p in zip(t, pos, strict=True) if (z := ja.parse(float(tk), names, p))
          is not None]
    tb, zb, _ = jb.parse_many(t, names, pos)
    assert _stats_tuple(one) == _stats_tuple(bulk)
    assert a.t == b.t
    assert np.array_equal(np.asarray(a.w), np.asarray(b.w))
    assert np.array_equal(np.array(za), zb, equal_nan=True)
    assert tb.size == len(za)
    for x in (100.0105, 100.2, 100.3985):
        fa, fb = a.at(x), b.at(x)
        assert np.array_equal(fa[0], fb[0])
        assert np.array_equal(fa[1], fb[1])
    for buf in (a, b):  # a bulk-loaded buffer takes samples one by one, and is pruned
        assert buf.add_wrench(101.0, (1.0,) * 6)
        buf.prune(100.2)
    assert a.t == b.t
    assert a.w == b.w


def test_input_errors_and_bugs_are_counted_apart():
    from exo_core.errors import ConfigError, InputError

    st = InputStats()
    for exc in (InputError("bad sample"), ConfigError("bad"), KeyError("bug"), TypeError("bug")):
        before = st.counts("/t")
        st.error("/t", exc, before)
    assert st.received["/t"] == 4
    assert st.used["/t"] == 0
    assert st.rejected["/t"] == {
        "error: InputError": 1, "error: ConfigError": 1,
        "internal error: KeyError": 1, "internal error: TypeError": 1,
    }
    assert st.internal == {"KeyError": 1, "TypeError": 1}
