"""Cycle fraction, stance/swing sub-phases, stride time and cadence on 60 s synthetic walks.

Events come from the shank gyro (3 deg/s bias, 1 deg/s noise, 200 Hz, bias offsets fitted
on the 5 km/h walk against its true contacts) replayed live: each event enters the estimator
at its detection time, and the phase is sampled at 200 Hz. The truth is the synthetic walk's
cycle fraction and its true heel strikes / toe offs.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from exo_dynamics.anthropometry import make_subject
from exo_dynamics.model import build_biped
from exo_sensors import gait_events as ge
from exo_sensors import gait_phase as gp
from exo_sim.gait_reference import normal_gait
from exo_sim.walk import treadmill_kinematics

RATE = 200.0
DURATION = 60.0


@cache
def walk(speed: float) -> dict:
    """Coordinates, noisy shank rates and truth of a 60 s walk."""
    pattern = normal_gait(speed, 1.78)
    kin = treadmill_kinematics(build_biped(make_subject(65.0, 1.78)), pattern)
    t = np.arange(0.0, DURATION, 1.0 / RATE)
    q, qd = kin.coordinates(t), kin.coordinates(t, 1)
    rng = np.random.default_rng(3)
    omega = {
        leg: ge.shank_rate(q, qd, leg) + np.deg2rad(3.0) + rng.normal(0, np.deg2rad(1.0), t.size)
        for leg in ge.LEGS
    }
    return {"t": t, "omega": omega, "pattern": pattern}


def truth_events(pattern: object, leg: str, kind: str) -> np.ndarray:
    """True heel strikes or toe offs of ``leg`` within the record."""
    off = (0.0 if leg == "right" else 0.5) + (pattern.stance_fraction if kind == ge.TOE_OFF else 0)
    k = np.arange(-1, DURATION / pattern.stride_time + 1)
    x = (k + off) * pattern.stride_time
    return x[(x > 0) & (x < DURATION)]


@cache
def offsets() -> tuple[tuple[str, float], ...]:
    """Gyro bias corrections from the 5 km/h walk (right leg, true contacts)."""
    w = walk(5.0)
    evs = ge.detect_gyro_events(w["t"], w["omega"]["right"], "right")
    ref = [
        ge.GaitEvent("right", k, float(x), float(x), "truth")
        for k in (ge.HEEL_STRIKE, ge.TOE_OFF)
        for x in truth_events(w["pattern"], "right", k)
    ]
    return tuple(ge.calibrate_offsets(evs, ref, w["pattern"].stride_time).items())


def events(speed: float) -> list[ge.GaitEvent]:
    """Calibrated gyro events of both legs."""
    w = walk(speed)
    off = dict(offsets())
    return [
        e for leg in ge.LEGS for e in ge.detect_gyro_events(w["t"], w["omega"][leg], leg, **off)
    ]


def true_sub_phase(pattern: object, t: np.ndarray, leg: str) -> np.ndarray:
    """Seed 002's sub-phase of ``leg`` at ``t`` from the true cycle fraction."""
    f = pattern.cycle_fraction(t, leg)
    ds = pattern.stance_fraction - 0.5
    swing = (f - pattern.stance_fraction) / (1.0 - pattern.stance_fraction)
    return np.select(
        [f < ds, f < 0.5, f < pattern.stance_fraction, swing < 1 / 3, swing < 2 / 3],
        ["I", "II", "III", "initial_swing", "mid_swing"],
        "terminal_swing",
    )


def hs_errors(evs: list[ge.GaitEvent], pattern: object, leg: str) -> tuple[float, float]:
    """(largest |heel-strike time error|, largest |detected - time|) of ``leg``'s events, s."""
    hs = [e for e in evs if e.leg == leg and e.event == ge.HEEL_STRIKE]
    times = np.array([e.time for e in hs])
    err = [np.min(np.abs(times - x)) for x in truth_events(pattern, leg, ge.HEEL_STRIKE)]
    return float(np.max(err)), float(max(abs(e.detected - e.time) for e in hs))


@pytest.mark.slow
@pytest.mark.parametrize("speed", [3.0, 5.0, 7.0])
def test_cycle_fraction_live_and_offline(speed: float) -> None:
    """The phase's largest error is what its heel strikes' errors imply (the detector itself is
    bounded in test_gait_events; here its input is checked against issue 4's 10 ms). With every
    heel strike within e of the truth and the stride predicted from the last three (|dT| <=
    2e/3): live, after an event |error| <= (e + 2e/3) / T; an event detected |L| before its
    time sets the fraction to 0 up to |L| early, |error| <= (|L| + e) / T. Offline
    (interpolation between heel strikes) |error| <= e / (T - 2e). Last stride within 2e,
    cadence within (2e/3) / (T - 2e/3) relative.
    """
    w, p = walk(speed), walk(speed)["pattern"]
    evs = events(speed)
    phases = gp.run_phases(evs, w["t"])
    T = p.stride_time
    print(f"\n{speed:.0f} km/h")
    worst = 0.0
    for leg in ge.LEGS:
        e, lat = hs_errors(evs, p, leg)
        worst = max(worst, e)
        assert e <= 0.010  # issue 4's heel-strike goal, the input this bound is built on
        live = np.array([ph.cycle_fraction for ph in phases[leg]])
        truth = p.cycle_fraction(w["t"], leg)
        ok = np.isfinite(live) & (w["t"] > 5.0)
        err = np.abs(gp.phase_error(live[ok], truth[ok]))
        hs = [e.time for e in evs if e.leg == leg and e.event == ge.HEEL_STRIKE]
        off = gp.offline_cycle_fraction(hs, w["t"])
        ok2 = np.isfinite(off)
        err_off = np.abs(gp.phase_error(off[ok2], truth[ok2]))
        bound, bound_off = max(lat + e, 5 * e / 3) / T, e / (T - 2 * e)
        stride = phases[leg][-1].stride_time
        print(f"  {leg:<6} phase error live RMS {100 * np.sqrt(np.mean(err**2)):.2f} % max "
              f"{100 * err.max():.2f} % (<= {100 * bound:.2f}), offline RMS "
              f"{100 * np.sqrt(np.mean(err_off**2)):.2f} % max {100 * err_off.max():.2f} % "
              f"(<= {100 * bound_off:.2f}); heel strikes within {1e3 * e:.1f} ms, detected "
              f"up to {1e3 * lat:.1f} ms off; stride {stride:.4f} s (true {T:.4f})")
        # + 1e-9: round-off; the offline bound is reached where f -> 1 next to the worst event
        assert err.max() <= bound + 1e-9
        assert err_off.max() <= bound_off + 1e-9
        assert stride == pytest.approx(T, abs=2 * e + 1e-9)
    est = gp.GaitPhaseEstimator()
    for ev in sorted(evs, key=lambda ev: ev.time):
        est.add(ev)
    assert est.cadence() == pytest.approx(p.cadence, rel=(2 * worst / 3) / (T - 2 * worst / 3))


@pytest.mark.slow
@pytest.mark.parametrize("speed", [3.0, 5.0, 7.0])
@pytest.mark.parametrize("live", [True, False])
def test_sub_phase_boundaries(speed: float, live: bool) -> None:
    """Every true sub-phase boundary is matched by a transition into the same sub-phase within
    25 ms live (heel strike predicted about 12 ms early, toe off predicted from the last
    stance share, swing thirds) and 15 ms offline; labels agree on > 95 % of samples.
    """
    w, p = walk(speed), walk(speed)["pattern"]
    phases = gp.run_phases(events(speed), w["t"], live=live)
    mode = "live" if live else "offline"
    print(f"\n{speed:.0f} km/h sub-phase boundary error ({mode} - true), ms: mean / max")
    for leg in ge.LEGS:
        truth = true_sub_phase(p, w["t"], leg)
        labels = np.array([ph.sub_phase for ph in phases[leg]])
        keep = w["t"] > 5.0
        agree = float(np.mean(labels[keep] == truth[keep]))
        est = gp.transitions(list(phases[leg]), w["t"])
        tru = [(t, s) for t, s in gp.transitions(_as_phases(truth, leg), w["t"]) if t > 5.0]
        dt, lost = float(w["t"][1] - w["t"][0]), 0.0  # s a boundary's offset can mislabel
        for sub in (*gp.STANCE_SUB, *gp.SWING_SUB):
            tt = np.array([t for t, s in tru if s == sub])
            ee = np.array([t for t, s in est if s == sub])
            assert ee.size > 0, (leg, sub)
            err = np.array([ee[np.argmin(np.abs(ee - x))] - x for x in tt])
            print(f"  {leg:<6}{sub:<16}{1e3 * err.mean():8.1f} / {1e3 * np.abs(err).max():6.1f}")
            assert np.abs(err).max() < (0.025 if live else 0.015), (leg, sub)
            lost += float(np.abs(err).sum()) + err.size * dt
        # labels differ only between a true boundary and its matched transition (+1 sample)
        floor = 1.0 - lost / (keep.sum() * dt)
        print(f"  {leg:<6}labels agree on {100 * agree:.1f} % of samples (>= {100 * floor:.1f})")
        assert agree >= floor
        assert agree > 0.95  # kept (not derived): the floor above is 92-97 %


def _as_phases(labels: np.ndarray, leg: str) -> list[gp.LegPhase]:
    return [gp.LegPhase(leg, "", str(s), 0.0, 0.0) for s in labels]


def test_sub_phase_logic_from_events() -> None:
    """Hand-made event sequence: I until the other toe off, II, III after the other heel
    strike, then swing thirds.
    """
    E = ge.GaitEvent
    est = gp.GaitPhaseEstimator()
    seq = [
        E("right", ge.HEEL_STRIKE, 0.0, 0.0, "t"),
        E("left", ge.TOE_OFF, 0.1, 0.1, "t"),
        E("left", ge.HEEL_STRIKE, 0.5, 0.5, "t"),
        E("right", ge.TOE_OFF, 0.6, 0.6, "t"),
        E("right", ge.HEEL_STRIKE, 1.0, 1.0, "t"),
    ]
    got = []
    for ev, probe in zip(seq, (0.05, 0.3, 0.55, 0.65, 1.05), strict=True):
        est.add(ev)
        got.append(est.at(probe, "right").sub_phase)
    assert got == ["unknown", "II", "III", "initial_swing", "I"]  # left unknown at first
    assert est.at(1.5, "right").cycle_fraction == pytest.approx(0.5)
    assert est.at(3.0, "right").cycle_fraction < 1.0
