"""Hypothesis strategies for exo's inputs: stamp streams with faults, joint-state samples,
plate wrenches, configuration mappings. ``EXO_FUZZ_EXAMPLES`` sets the examples per test
(a short run in the test suite, a long one from ``bench/fuzz.py``).
"""

from __future__ import annotations

import os

from hypothesis import HealthCheck, Phase, settings
from hypothesis import strategies as st

from exo_core.names import COORDINATES

EXAMPLES = int(os.environ.get("EXO_FUZZ_EXAMPLES", "40"))
# Derandomized in the test suite (the same examples every run); random in the long run.
FUZZ = settings(
    max_examples=EXAMPLES, deadline=None, database=None,
    derandomize=os.environ.get("EXO_FUZZ_RANDOM") != "1",
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    phases=(Phase.explicit, Phase.generate),  # no shrinking: a failure shows its example
)

WEIRD_FLOATS = st.sampled_from(
    [float("nan"), float("inf"), -float("inf"), 0.0, -0.0, 1e300, -1e300, 2.0**31 - 1, 1e-300]
)
VALUES = st.one_of(st.floats(-4.0, 4.0), WEIRD_FLOATS, st.floats(allow_nan=True))


@st.composite
def stamp_streams(draw: st.DrawFn, n_max: int = 80, rate: float = 100.0) -> list[float]:
    """A regular stream with faults: duplicates, swaps, jumps back and ahead, stalls,
    non-finite, zero and far-future stamps.
    """
    n = draw(st.integers(2, n_max))
    t = [1.0 + k / rate for k in range(n)]
    for _ in range(draw(st.integers(0, 6))):
        k = draw(st.integers(0, n - 1))
        op = draw(st.sampled_from(
            ["dup", "swap", "back", "ahead", "stall", "weird", "zero"]))
        if op == "dup" and k:
            t[k] = t[k - 1]
        elif op == "swap" and k + 1 < n:
            t[k], t[k + 1] = t[k + 1], t[k]
        elif op in ("back", "ahead", "stall"):
            size = draw(st.floats(0.02, 8.0))
            shift = -size if op == "back" else size
            t[k:] = [x + shift for x in t[k:]]
        elif op == "weird":
            t[k] = draw(WEIRD_FLOATS)
        elif op == "zero":
            t[k] = 0.0
    return t


NAMES = st.one_of(
    st.just(list(COORDINATES)),
    st.permutations(list(COORDINATES)),
    st.lists(st.sampled_from([*COORDINATES, "knee", "hip_r", "", "x" * 300]), max_size=12),
)


@st.composite
def joint_samples(draw: st.DrawFn) -> tuple[list[str], list[float]]:
    """A JointState's name and position arrays (lengths may disagree)."""
    names = draw(NAMES)
    n = len(names) + draw(st.sampled_from([0, 0, 0, 0, -1, 1]))
    base = [0.0, 0.93, 0.0, 0.2, 0.3, 0.0, -0.1, 0.2, 0.0]
    pos = [
        base[COORDINATES.index(nm)] if nm in COORDINATES else 0.0 for nm in names
    ][: max(n, 0)]
    pos += [0.0] * (max(n, 0) - len(pos))
    for _ in range(draw(st.integers(0, 3))):
        if pos:
            pos[draw(st.integers(0, len(pos) - 1))] = draw(VALUES)
    return names, pos


WRENCHES = st.tuples(*([st.one_of(st.floats(-2000, 2000), WEIRD_FLOATS)] * 6))
