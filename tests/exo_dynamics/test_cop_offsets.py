"""Per-foot COP offsets of the rolling COP (``cop_offset``) and their estimate from the
moment row (``foot_cop_offsets``), on the synthetic walk whose true COPs are known.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from exo_dynamics import ground_reaction as gr
from exo_dynamics.anthropometry import make_subject
from exo_dynamics.model import build_biped
from exo_sim.gait_reference import normal_gait
from exo_sim.walk import sample_trial, treadmill_kinematics


def test_offsets_move_the_rolling_cops_by_their_size() -> None:
    b = build_biped(make_subject(65.0, 1.78))
    s = sample_trial(b, treadmill_kinematics(b, normal_gait(5.0, 1.78)), np.array([0.55]))[0]
    kin = gr.frame_kinematics(b, b.to_pin(s.q))
    w = np.array([30.0, 700.0, -60.0])
    single = gr.Support(("foot_r",), s_single=0.3)
    double = gr.Support(("foot_r", "foot_l"), 0.4, (40.0, 300.0), 0.7, 0.1, fixed_cop=True)
    for sup in (single, double):
        base = gr.split(w, sup, kin)
        moved = gr.split(w, replace(sup, cop_offsets=(0.03, -0.02)), kin)
        for foot, off in (("foot_r", 0.03), ("foot_l", -0.02)):
            if foot in base:
                assert abs(moved[foot].cop[0] - base[foot].cop[0] - off) < 1e-12


@pytest.mark.slow
def test_moment_row_offsets_find_the_true_cop_course() -> None:
    """With exact kinematics the moment row is the true single-support COP, so after moving
    each foot's rolling COP by its offset the mean single-support COP error per foot is zero
    (it is not before: the synthetic's COP course is not the rolling curve).
    """
    b = build_biped(make_subject(65.0, 1.78))
    pattern = normal_gait(5.0, 1.78)
    t = np.arange(0.0, 2.4, 0.01)
    smp = sample_trial(b, treadmill_kinematics(b, pattern), t)
    q, qd, qdd = (np.array([getattr(x, f) for x in smp]) for f in ("q", "qd", "qdd"))
    events = []
    for foot in ("foot_r", "foot_l"):
        on = np.array([foot in x.loads and x.loads[foot].force[2] > 1.0 for x in smp])
        events += [(foot, "heel_strike" if on[k] else "toe_off", float(t[k]))
                   for k in np.flatnonzero(np.diff(on.astype(int))) + 1]
    iv = gr.intervals_from_events(events)
    res = gr.estimate(b, t, q, qd, qdd, iv, cop="rolling")

    def mean_error(r: gr.GroundReactionResult) -> dict[str, float]:
        out = {}
        for foot in ("foot_r", "foot_l"):
            d = [ld[foot].cop[0] - x.loads[foot].cop[0] for ld, sup, x in
                 zip(r.loads, r.support, smp, strict=True)
                 if sup.s_single is not None and foot in ld and len(x.loads) == 1]
            out[foot] = float(np.mean(d))
        return out

    before = mean_error(res)
    offsets = gr.foot_cop_offsets(res)
    after = mean_error(gr.estimate(b, t, q, qd, qdd, iv, cop="rolling", cop_offset=offsets))
    # before: 10 cm (a discrimination threshold of 1 cm); after: zero to round-off where the
    # plan's single-support frames are the truth's (foot_r, 2e-17 m), 0.37 mm for foot_l,
    # whose plan has edge frames the truth has not; 2 mm is not derived (regression guard)
    assert max(abs(v) for v in before.values()) > 0.01
    print(f"\nmean single-support COP error per foot: before {before}, after {after}")
    assert max(abs(v) for v in after.values()) < 0.002
