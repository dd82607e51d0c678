"""exo_dynamics.ground_reaction: base-row wrench, STA functions, split, linearised std."""

from __future__ import annotations

from functools import cache

import numpy as np
import pinocchio as pin
import pytest

from exo_dynamics import ground_reaction as gr
from exo_dynamics.anthropometry import make_subject
from exo_dynamics.model import Biped, build_biped
from exo_sim.gait_reference import normal_gait
from exo_sim.walk import sample_trial, treadmill_kinematics


@cache
def biped() -> Biped:
    """The 65 kg, 1.78 m model."""
    return build_biped(make_subject(65.0, 1.78))


@cache
def samples() -> tuple:
    """A 1.2 s synthetic walk at 5 km/h (100 Hz) and its pattern."""
    b = biped()
    pattern = normal_gait(5.0, 1.78)
    kin = treadmill_kinematics(b, pattern)
    return sample_trial(b, kin, np.arange(120) / 100.0), pattern


def test_sta_boundary_values() -> None:
    """Ren et al. (2008) transition functions: 1 at heel strike, ~0 at toe off."""
    assert gr.sta_vertical(0.0) == 1.0
    # Ren's exp(-(2 tau)^3) at tau = 1 (was < 5e-4)
    assert gr.sta_vertical(1.0) == pytest.approx(np.exp(-8.0), rel=1e-12)
    assert abs(float(gr.sta_anterior(0.0)) - 1.0) < 1e-12  # round-off
    assert abs(float(gr.sta_anterior(1.0))) < 1e-12
    assert np.all(np.diff(gr.sta_vertical(np.linspace(0, 1, 50))) <= 0)


@pytest.mark.slow
def test_base_wrench_equals_true_total_load() -> None:
    """The base rows give the synthetic's total ground force and moment exactly."""
    b = biped()
    for s in samples()[0][::7]:
        qp, vp, ap = b.to_pin(s.q), b.to_pin(s.qd), b.to_pin(s.qdd)
        kin = gr.frame_kinematics(b, qp)
        w = gr.base_wrench(b, kin, pin.rnea(b.model, b.data, qp, vp, ap).copy())
        total = sum(ld.wrench for ld in s.loads.values())
        np.testing.assert_allclose(w, total[[0, 2, 4]], atol=1e-8)  # round-off on ~1e3 N


def test_split_conserves_total_and_is_continuous() -> None:
    """Double-support loads sum to the total wrench; at tau = 0 the trailing foot has it all."""
    b = biped()
    s = samples()[0][55]  # left heel strike is at about 0.52 s
    kin = gr.frame_kinematics(b, b.to_pin(s.q))
    w = np.array([30.0, 700.0, -60.0])
    sup = gr.Support(("foot_r", "foot_l"), 0.4, (40.0, 300.0), 0.7, 0.1)
    loads = gr.split(w, sup, kin)
    tot = sum(ld.wrench for ld in loads.values())
    np.testing.assert_allclose(tot[[0, 2, 4]], w, atol=1e-9)  # round-off
    cop_r = -w[2] / w[1]
    x_r = (cop_r - kin.heel_x["foot_r"]) / (kin.toe_x["foot_r"] - kin.heel_x["foot_r"])
    start = gr.Support(("foot_r", "foot_l"), 0.0, (30.0, 700.0), x_r, 0.0)
    first = gr.split(w, start, kin)
    assert abs(first["foot_l"].force[2]) < 1e-9
    assert abs(first["foot_r"].cop[0] - cop_r) < 1e-9


def test_intervals_from_events() -> None:
    """Stance intervals from events, open at the trial's ends."""
    ev = [("foot_r", "toe_off", 0.3), ("foot_r", "heel_strike", 0.9), ("foot_l", "heel_strike",
          0.4), ("foot_l", "toe_off", 1.1)]
    iv = gr.intervals_from_events(ev)
    assert gr.ContactInterval("foot_r", -np.inf, 0.3) in iv
    assert gr.ContactInterval("foot_r", 0.9, np.inf) in iv
    assert gr.ContactInterval("foot_l", 0.4, 1.1) in iv


def test_linearised_std_matches_monte_carlo() -> None:
    """Single-support torque std from the joint-state variances agrees with sampling."""
    b = biped()
    s = samples()[0][30]
    sup = gr.Support(("foot_r",))
    var = (np.full(9, 1e-6), np.full(9, 1e-4), np.full(9, 0.25))
    res = gr.frame_torques(b, s.q, s.qd, s.qdd, sup, var)
    rng = np.random.default_rng(1)
    draws = []
    for _ in range(300):
        dq, dv, da = (rng.normal(size=9) * np.sqrt(v) for v in var)
        draws.append(gr.frame_torques(b, s.q + dq, s.qd + dv, s.qdd + da, sup).tau)
    mc = np.std(draws, axis=0)
    # a std from 300 draws has a relative sd of 1 / sqrt(2 * 299): 4 sd (were rtol 0.2, atol 0.05)
    np.testing.assert_allclose(res.tau_std[3:], mc[3:], rtol=4 / np.sqrt(2 * 299), atol=0)


@pytest.mark.slow
def test_causal_plan_equals_offline_once_a_double_support_is_seen() -> None:
    """Live plan (events fed as they happen) against the hindsight plan on a 3 s walk with
    the exact contact times: every frame has the same feet; from the second double support
    on (the duration is then predicted by the previous one, equal in this periodic walk) the
    same progress, trailing force and trailing COP to 1e-9. The leading COP at toe off is
    predicted by the other foot's last one, read at the first frame after its toe off: the
    toe offs fall 1-10 ms before that frame and the COP moves fast there, so the fractions at
    toe off differ by up to 0.031 of the foot at 100 Hz (0.004 at 1 kHz): agreement to 0.04.
    """
    b = biped()
    pattern = normal_gait(5.0, 1.78)
    t = np.arange(300) / 100.0
    smp = sample_trial(b, treadmill_kinematics(b, pattern), t)
    period, sf = pattern.stride_time, pattern.stance_fraction
    events = sorted(  # the exact times: right heel strike at 0, left half a stride later
        (start + n * period + dt, foot, kind)
        for foot, start in (("foot_r", 0.0), ("foot_l", period / 2))
        for n in range(-1, 4)
        for dt, kind in ((0.0, "heel_strike"), (sf * period, "toe_off"))
        if 0.0 < start + n * period + dt < t[-1]
    )
    kins, ws = [], []
    for s in smp:
        kin, w, _ = gr.frame_wrench(b, s.q, s.qd, s.qdd)
        kins.append(kin)
        ws.append(w)
    ws = np.array(ws)
    intervals = gr.intervals_from_events((f, k, x) for x, f, k in events)
    offline = gr.plan_support(t, ws, kins, intervals)
    live, pending, seen = gr.CausalSupport(), list(events), 0
    for k, tk in enumerate(t):
        while pending and pending[0][0] <= tk:
            when, foot, kind = pending.pop(0)
            live.event(foot, kind, when)
            seen += kind == "toe_off" and live.t_ds != gr.DS_DEFAULT
        sup, ref = live.frame(tk, ws[k], np.zeros(3), kins[k]), offline[k]
        if k < 60 and not sup.double:  # before the first events the stance is unknown
            continue
        assert set(sup.feet) == set(ref.feet), tk
        if sup.double and seen >= 1:
            assert abs(sup.tau - ref.tau) < 1e-9  # the same times: round-off
            np.testing.assert_allclose(sup.trail_force, ref.trail_force, atol=1e-9)
            assert abs(sup.s_trail - ref.s_trail) < 1e-9
            assert abs(sup.s_lead - ref.s_lead) <= 0.04 * sup.tau
