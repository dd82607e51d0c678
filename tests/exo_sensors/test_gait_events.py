"""Gait-event timing on 60 s synthetic treadmill walks at 3, 5 and 7 km/h.

Truth: in the synthetic walk a leg's heel strikes when its cycle fraction crosses 0 and toes
off at the stance fraction (``exo_sim.walk``). Plates: the trial's exact per-foot
vertical force plus 2 N white noise at 200 Hz. Gyro: the exact shank rate
d(pelvis_tilt + hip - knee)/dt plus a 3 deg/s bias and 1 deg/s white noise at 200 Hz (a
MEMS gyro's noise is about 0.1 deg/s at this bandwidth; the bias is an uncalibrated one).
Kinematics: coordinates with 0.5 deg / 1 mm noise at 100 Hz, 6 Hz zero-lag Butterworth
(the offline pipeline's option), then the model's foot points. The printed table is the
report (``pytest -s``).
"""

from __future__ import annotations

import itertools
from functools import cache

import numpy as np
import pytest

from exo_dynamics.anthropometry import make_subject
from exo_dynamics.model import build_biped
from exo_pipeline import gait_outputs
from exo_sensors import gait_events as ge
from exo_sensors.joint_filter import butterworth_states
from exo_sim.gait_reference import normal_gait
from exo_sim.walk import sample_trial, treadmill_kinematics

SPEEDS = (3.0, 5.0, 7.0)
DURATION = 60.0
RATE = 200.0
WINDOW = 0.15  # s: a detection farther than this from every true event is "extra"
PLATE_NOISE = 2.0  # N, white noise on the plates' Fz
ON, OFF = 20.0, 10.0  # N, the plate detector's default thresholds
GYRO_BIAS, GYRO_NOISE = 3.0, 1.0  # deg/s, the gyro's constant bias and white-noise sd
FLOOR = 4.0 * PLATE_NOISE  # N, refine_plate_events' floor: 4 sd of the unloaded noise


@cache
def biped() -> object:
    """The 65 kg, 1.78 m model of the synthetic trials."""
    return build_biped(make_subject(65.0, 1.78))


@cache
def walk(speed: float) -> dict:
    """A 60 s walk: times, coordinates, rates, plate Fz per leg and true event times."""
    b = biped()
    pattern = normal_gait(speed, 1.78)
    kin = treadmill_kinematics(b, pattern)
    t = np.arange(0.0, DURATION, 1.0 / RATE)
    samples = sample_trial(b, kin, t)
    fz = {
        leg: np.array([s.loads[f].force[2] if f in s.loads else 0.0 for s in samples])
        for leg, f in (("right", "foot_r"), ("left", "foot_l"))
    }
    T, sf = pattern.stride_time, pattern.stance_fraction
    truth = {}
    for leg, off in (("right", 0.0), ("left", 0.5)):
        k = np.arange(-1, DURATION / T + 1)
        hs, to = (k + off) * T, (k + off + sf) * T
        keep = lambda x: x[(x > 0.5) & (x < DURATION - 0.5)]  # noqa: E731
        truth[leg] = {ge.HEEL_STRIKE: keep(hs), ge.TOE_OFF: keep(to)}
    return {
        "t": t,
        "q": kin.coordinates(t),
        "qd": kin.coordinates(t, 1),
        "fz": fz,
        "truth": truth,
        "pattern": pattern,
        "kin": kin,
    }


def noisy_gyro(w: dict, leg: str, seed: int = 0) -> np.ndarray:
    """Shank rate with 3 deg/s bias and 1 deg/s white noise."""
    rng = np.random.default_rng(seed)
    omega = ge.shank_rate(w["q"], w["qd"], leg)
    return omega + np.deg2rad(GYRO_BIAS) + rng.normal(0.0, np.deg2rad(GYRO_NOISE), omega.size)


def kinematic_events(w: dict, leg: str, noise: bool = True, seed: int = 0) -> list:
    """Foot-kinematics events from (optionally noisy, then filtered) coordinates at 100 Hz."""
    t = w["t"][::2]
    q = w["q"][::2]
    if noise:
        rng = np.random.default_rng(seed)
        scale = np.array([1e-3] * 2 + [np.deg2rad(0.5)] * 7)
        q, _, _ = butterworth_states(t, q + rng.normal(0.0, 1.0, q.shape) * scale, 6.0, 4)
    return [e for e in gait_outputs.kinematic_events(biped(), t, q) if e.leg == leg]


def stats(events: list, w: dict, leg: str, kind: str) -> dict[str, float]:
    """Timing error (ms) of ``kind`` events against the truth, misses and extras."""
    err, missed, extra = ge.match_events(events, w["truth"][leg][kind], kind, leg, WINDOW)
    lat = [e.latency for e in events if e.event == kind]
    return {
        "mean": 1e3 * float(err.mean()),
        "max": 1e3 * float(np.abs(err).max()),
        "missed": missed,
        "extra": extra,
        "latency": 1e3 * float(np.mean(lat)),
        "latency_max": 1e3 * float(np.max(lat)),
    }


def gyro_offsets() -> dict[str, float]:
    """Bias corrections fitted on the 5 km/h trial (against its true contacts)."""
    w = walk(5.0)
    evs = ge.detect_gyro_events(w["t"], noisy_gyro(w, "right", 7), "right")
    ref = [
        ge.GaitEvent("right", k, float(x), float(x), "truth")
        for k in (ge.HEEL_STRIKE, ge.TOE_OFF)
        for x in w["truth"]["right"][k]
    ]
    return ge.calibrate_offsets(evs, ref, w["pattern"].stride_time)


def all_sources(speed: float) -> dict[str, dict[str, list]]:
    """Events per source and leg for one speed."""
    w = walk(speed)
    rng = np.random.default_rng(1)
    off = gyro_offsets()
    out: dict[str, dict[str, list]] = {}
    for leg in ge.LEGS:
        fz = w["fz"][leg] + rng.normal(0.0, PLATE_NOISE, w["t"].size)
        plate = ge.detect_plate_events(w["t"], fz, leg)
        gyro = noisy_gyro(w, leg, 2)
        out.setdefault("plate 20/10 N", {})[leg] = plate
        out.setdefault("plate refined", {})[leg] = ge.refine_plate_events(w["t"], fz, plate)
        out.setdefault("gyro raw", {})[leg] = ge.detect_gyro_events(w["t"], gyro, leg)
        out.setdefault("gyro calibrated", {})[leg] = ge.detect_gyro_events(w["t"], gyro, leg, **off)
        out.setdefault("kinematics", {})[leg] = kinematic_events(w, leg)
    return out


def load_delay(w: dict, force: float, kind: str) -> float:
    """Time (ms) from a true heel strike until the true Fz reaches ``force`` (or, for toe off,
    from its last crossing of ``force`` until toe off, negative), the worst over the right leg's
    strides: the generator's load ramp, read from the truth.
    """
    t, fz = w["t"], w["fz"]["right"]
    out = []
    for x in w["truth"]["right"][kind]:
        # from the last unloaded sample before the strike (first after the toe off) on
        if kind == ge.HEEL_STRIKE:
            sel = (t > x - 1.0 / RATE) & (t < x + 0.2)
            tt, ff = t[sel], fz[sel]
        else:
            sel = (t > x - 0.2) & (t < x + 1.0 / RATE)
            tt, ff = t[sel][::-1], fz[sel][::-1]
        k = int(np.argmax(ff >= force))
        assert k > 0
        out.append(np.interp(force, ff[k - 1 : k + 1], tt[k - 1 : k + 1]) - x)
    arr = 1e3 * np.array(out)
    return float(arr.max() if kind == ge.HEEL_STRIKE else arr.min())


def plate_bounds(w: dict, level: float, kind: str) -> tuple[float, float, float]:
    """(mean low, mean high, max |error|) in ms for a plate detector whose event is the
    interpolated crossing of ``level`` N by the noisy Fz. The crossing happens where the true
    force plus the noise reaches ``level``: the mean (over about 50 strides, noise
    symmetric) lies between the true force's crossings of ``level`` -/+ 2 noise sd, and no
    event farther than its crossing of ``level`` + 4 sd (a 1-in-30,000 excursion).
    """
    lo = load_delay(w, max(level - 2 * PLATE_NOISE, 1.0), kind)
    hi = load_delay(w, level + 2 * PLATE_NOISE, kind)
    worst = abs(load_delay(w, level + 4 * PLATE_NOISE, kind))
    return (lo, hi, worst) if kind == ge.HEEL_STRIKE else (hi, lo, worst)


def gyro_latency(w: dict, kind: str) -> float:
    """Design bound (s) on the raw gyro detector's latency: the worst, over the right leg's
    strides, time the biased true rate takes from its last sample 4 sd on the far side of
    zero (no noisy crossing before it) to its first sample 4 sd past the confirming level
    (-band for heel strike, swing_peak for toe off: every noisy sample there confirms).
    """
    det = ge.ShankGyroDetector("right")
    sign, level, lo, hi = (
        (-1.0, det.band, -0.15, 0.10) if kind == ge.HEEL_STRIKE
        else (1.0, det.swing_peak, -0.10, 0.25)
    )  # fmt: skip
    t, sd = w["t"], np.deg2rad(GYRO_NOISE)
    y = sign * (ge.shank_rate(w["q"], w["qd"], "right") + np.deg2rad(GYRO_BIAS))
    out = []
    for x in w["truth"]["right"][kind]:
        sel = (t > x + lo) & (t < x + hi)
        tt, yy = t[sel], y[sel]
        k2 = int(np.argmax(yy >= level + 4 * sd))
        k1 = int(np.flatnonzero(yy[:k2] <= -4 * sd)[-1])
        out.append(tt[k2] - tt[k1])
    return max(out)


# (mean low, mean high, max) in ms per source and event; see the module docstring of
# exo_sensors.gait_events and docs/gait_sizing_seeds.md for why each bias exists. The plate
# rows come from the generator's load ramp and the noise level (plate_bounds, per speed).
BOUNDS = {
    # published zero-crossing rules: IC early (Catalfamo 2010: about -25 ms), FO late (<75)
    ("gyro raw", ge.HEEL_STRIKE): (-30.0, -10.0, 30.0),
    ("gyro raw", ge.TOE_OFF): (40.0, 90.0, 95.0),
    # the goal of issue 4: <= 10 ms heel strike, <= 20 ms toe off
    ("gyro calibrated", ge.HEEL_STRIKE): (-5.0, 5.0, 10.0),
    ("gyro calibrated", ge.TOE_OFF): (-12.0, 12.0, 20.0),
    # Zeni et al. (2008): heel strike early (the heel is most forward just before contact)
    ("kinematics", ge.HEEL_STRIKE): (-35.0, -15.0, 45.0),
    ("kinematics", ge.TOE_OFF): (-10.0, 0.0, 20.0),
}
PLATE_LEVELS = {  # source -> the force level its events cross (heel strike, toe off)
    "plate 20/10 N": {ge.HEEL_STRIKE: ON, ge.TOE_OFF: OFF},
    "plate refined": {ge.HEEL_STRIKE: FLOOR, ge.TOE_OFF: FLOOR},
}


@pytest.mark.slow
@pytest.mark.parametrize("speed", SPEEDS)
def test_timing_errors_and_counts(speed: float) -> None:
    """Every source: bounded bias and worst error, no missed or extra events over 60 s."""
    print(f"\n{speed:.0f} km/h  source            event        mean ms  max ms  miss extra"
          "  latency ms (mean/max)")  # fmt: skip
    for source, per_leg in all_sources(speed).items():
        for kind in (ge.HEEL_STRIKE, ge.TOE_OFF):
            for leg in ge.LEGS:
                s = stats(per_leg[leg], walk(speed), leg, kind)
                print(
                    f"   {leg:<6}{source:<17}{kind:<12}{s['mean']:8.1f}{s['max']:8.1f}"
                    f"{s['missed']:6d}{s['extra']:6d}  {s['latency']:6.1f} / {s['latency_max']:.1f}"
                )
                if source in PLATE_LEVELS:
                    lo, hi, mx = plate_bounds(walk(speed), PLATE_LEVELS[source][kind], kind)
                else:
                    lo, hi, mx = BOUNDS[(source, kind)]
                assert lo <= s["mean"] <= hi, (source, kind, leg, s)
                assert s["max"] <= mx, (source, kind, leg, s)
                assert s["missed"] == 0, (source, kind, leg, s)
                assert s["extra"] == 0, (source, kind, leg, s)


@pytest.mark.slow
def test_latencies() -> None:
    """Live latency per detector at 5 km/h: plates one sample, gyro TO < 40 ms, HS < 10 ms
    (negative once calibrated: a prediction), kinematic extrema < 40 ms.
    """
    src = all_sources(5.0)
    lat = lambda s, k: [e.latency for e in src[s]["right"] if e.event == k]  # noqa: E731
    w = walk(5.0)
    # the interpolated crossing is confirmed by the next sample (+1e-9: round-off)
    assert max(lat("plate 20/10 N", ge.HEEL_STRIKE)) <= 1.0 / RATE + 1e-9
    # issue 4's goal (10 ms), not derived: the design bound gyro_latency is 15 ms here
    assert max(lat("gyro raw", ge.HEEL_STRIKE)) < 0.010
    assert max(lat("gyro calibrated", ge.HEEL_STRIKE)) < 0.0  # hs_delay > the latency
    assert max(lat("gyro raw", ge.TOE_OFF)) <= gyro_latency(w, ge.TOE_OFF)  # was < 40 ms
    # noise-free design: 5 mm hysteresis needs <= 3 frames (30 ms at 100 Hz) past the
    # extremum, + <= 5 ms parabolic refinement = 35 ms; the filtered noise (about 4 mm sd)
    # has no tighter bound, so 40 ms stays (a margin, not derived)
    assert max(lat("kinematics", ge.HEEL_STRIKE)) < 0.040
    assert max(lat("kinematics", ge.TOE_OFF)) < 0.040


def test_eight_events_kinematics_order() -> None:
    """All eight seed-003 events appear once per cycle in gait order (5 km/h, noise-free)."""
    w = walk(5.0)
    evs = [e for e in kinematic_events(w, "right", noise=False) if 3.0 < e.time < 50.0]
    T = w["pattern"].stride_time
    order = [
        ge.HEEL_STRIKE, ge.FOOT_FLAT, ge.HEEL_OFF, ge.MID_STANCE, ge.TOE_OFF, ge.MID_SWING,
        ge.DECELERATION,
    ]  # fmt: skip
    mean_frac = {}
    for k in ge.EVENTS:
        f = np.mod(np.array([e.time for e in evs if e.event == k]) / T + 0.05, 1.0) - 0.05
        assert f.size >= 44, k
        assert np.ptp(f) < 0.02, k
        mean_frac[k] = float(f.mean())
    assert all(mean_frac[a] < mean_frac[b] for a, b in itertools.pairwise(order))
    assert mean_frac[ge.ACCELERATION] == pytest.approx(mean_frac[ge.TOE_OFF])
    # seed 003: mid stance of one leg is the other leg's mid swing (feet adjacent)
    left = kinematic_events(w, "left", noise=False)
    ms_left = np.array([e.time for e in left if e.event == ge.MID_SWING])
    for e in (e for e in evs if e.event == ge.MID_STANCE):
        assert np.min(np.abs(ms_left - e.time)) < 0.012


def test_plate_hysteresis_rejects_chatter() -> None:
    """Force wobbling between the thresholds gives one contact, not many."""
    t = np.arange(0.0, 1.0, 0.001)
    fz = np.where((t > 0.2) & (t < 0.8), 400.0, 0.0) + np.where(
        (t > 0.15) & (t < 0.25), 15.0 + 8.0 * np.sin(2 * np.pi * 60 * t), 0.0
    )
    evs = ge.detect_plate_events(t, fz, "right")
    assert [e.event for e in evs] == [ge.HEEL_STRIKE, ge.TOE_OFF, ge.ACCELERATION]


def test_gyro_ignores_noise_crossings_in_stance() -> None:
    """A stance rate hovering around zero must not produce a toe off (needs a swing peak)."""
    t = np.arange(0.0, 2.0, 0.005)
    rng = np.random.default_rng(0)
    omega = rng.normal(0.0, np.deg2rad(5.0), t.size)
    assert ge.detect_gyro_events(t, omega, "left") == []


@pytest.mark.slow
def test_process_bag_writes_gait_topics(tmp_path: object) -> None:
    """``exo process`` path: /exo/gait_events and /exo/gait_phase in the output bag, cycles
    in the summary (6 s synthetic bag: 5 strides per leg from the plates).
    """
    from collections import Counter

    from exo_io.bagio import read_bag
    from exo_io.config import parse_config
    from exo_pipeline.offline import process_bag, summary
    from exo_sim.walk_bag import SynthSettings, synth_config, write_synthetic

    s = SynthSettings(duration=6.0)
    write_synthetic(tmp_path / "in", s)  # type: ignore[operator]
    cfg = parse_config(synth_config(s))
    res = process_bag(tmp_path / "in", cfg, tmp_path / "out", show_progress=False)  # type: ignore[operator]
    line = summary(res, s.mass).splitlines()[-1]
    assert line.startswith("gait cycles found (forceplate): right 5, left 5"), line
    msgs = list(read_bag(tmp_path / "out", ["/exo/gait_events", "/exo/gait_phase"]))  # type: ignore[operator]
    n = Counter(m.topic for m in msgs)
    assert n["/exo/gait_phase"] == res.frames
    kinds = Counter((m.msg.source, m.msg.event) for m in msgs if m.topic == "/exo/gait_events")
    assert kinds[("forceplate", "heel_strike")] >= 11
    assert kinds[("kinematics", "mid_swing")] >= 9
    ph = [m.msg for m in msgs if m.topic == "/exo/gait_phase"][400]
    assert list(ph.leg) == ["right", "left"]
    assert ph.activity == "walking"
    assert min(ph.cycle_fraction) >= 0.0
    assert max(ph.cycle_fraction) < 1.0


def test_plate_events_interpolate_between_samples():
    """Oracle: a force that ramps linearly crosses a threshold at a time known in closed form,
    between samples; linear interpolation of the samples finds it exactly (the sample time
    would be up to one 1-ms sample late or early).
    """
    rate, t_on, t_off, slope = 1000.0, 0.10037, 0.80061, 2000.0  # N/s, crossings off-sample
    t = np.arange(0.0, 1.0, 1.0 / rate)
    fz = np.clip(np.minimum(slope * (t - t_on + 0.01), slope * (t_off + 0.005 - t)), 0.0, None)
    det = ge.PlateContactDetector("right", on=20.0, off=10.0)
    events = [e for ti, fi in zip(t, fz, strict=True) for e in det.step(float(ti), float(fi))]
    hs = [e.time for e in events if e.event == ge.HEEL_STRIKE]
    to = [e.time for e in events if e.event == ge.TOE_OFF]
    assert hs == pytest.approx([t_on - 0.01 + 20.0 / slope], abs=1e-9)
    assert to == pytest.approx([t_off + 0.005 - 10.0 / slope], abs=1e-9)
