"""Actuator sizing: closed-form statistics, cycles, selection edge cases, seed 004 check."""

import numpy as np
import pytest

from exo_pipeline.sizing_outputs import DEFAULT_ACTUATORS
from exo_sim import sit_to_stand as sim_sts
from exo_sizing import catalogue, selection, statistics

F = 1.0  # Hz
W = 2 * np.pi * F


def _motor(name="m", rated=1.0, peak=3.0, speed=300.0, mass=0.5, inertia=0.0, **kw):
    return catalogue.Motor(name, rated, peak, 0.8 * speed, speed, 0.1, inertia, mass, **kw)


def _settings(*motors, ratios=(10.0,), **kw):
    return catalogue.SizingSettings(motors=motors, ratios=ratios, **kw)


def _sine(periods=3, rate=1000.0):
    return np.arange(round(periods * rate / F) + 1) / rate


def test_sine_torque_peak_and_rms():
    """Tau = A sin(w t) over whole periods: peak A, RMS A / sqrt(2); |tau| percentiles."""
    t = _sine()
    s = statistics.joint_stats(t, 40.0 * np.sin(W * t), np.zeros_like(t))
    assert s.peak_torque == pytest.approx(40.0, rel=1e-9)  # a sample on the peak: round-off
    # uniform samples of sin^2 over whole periods average 1/2 exactly: round-off (was 1e-6)
    assert s.rms_torque == pytest.approx(40.0 / np.sqrt(2), rel=1e-12)
    # |sin| exceeds sin(x95) for 5 % of the time: x95 = pi/2 - 0.05 pi / 2; a percentile is
    # within one sample of phase (W dt) times the slope sin(0.05 pi / 2): 5e-4 (was 1e-3)
    assert s.p95_torque == pytest.approx(40.0 * np.cos(0.05 * np.pi / 2), rel=5e-4)
    assert s.peak_speed == 0.0
    assert s.positive_work == 0.0
    assert s.negative_work == 0.0


def test_power_and_work_closed_forms():
    """Tau = T sin, qd = V cos: P = TV/2 sin(2wt), W+ = -W- = TV/w per period, peak TV/2.
    tau = T sin, qd = V sin: all positive, W+ = TV/2 per second.
    """
    T, V = 30.0, 2.0
    t = _sine(periods=1)
    s = statistics.joint_stats(t, T * np.sin(W * t), V * np.cos(W * t))
    # trapezoid over half-periods of sin(2 W t), crossings on samples: h^2 / 12 with h = 2 W dt
    # (1.3e-5); the peaks fall on samples (round-off). Were all 1e-4.
    trap = (2 * W * 1e-3) ** 2 / 12 * 1.01
    assert s.positive_work == pytest.approx(T * V / W, rel=trap)
    assert s.negative_work == pytest.approx(-T * V / W, rel=trap)
    assert s.peak_positive_power == pytest.approx(T * V / 2, rel=1e-12)
    assert s.peak_negative_power == pytest.approx(-T * V / 2, rel=1e-12)
    assert s.mean_positive_power == pytest.approx(T * V / W * F, rel=trap)
    s2 = statistics.joint_stats(t, T * np.sin(W * t), V * np.sin(W * t))
    # the trapezoid is exact for sin^2 over a whole period; peak on a sample (were 1e-6)
    assert s2.positive_work == pytest.approx(T * V / 2 / F, rel=1e-12)
    assert s2.negative_work == pytest.approx(0.0, abs=1e-12)  # round-off
    assert s2.peak_power == pytest.approx(T * V, rel=1e-12)


def test_zero_crossings_between_samples_integrate_exactly():
    """A power that changes sign inside an interval: the linear split is exact."""
    p = np.array([1.0, -1.0])
    pos, neg = statistics._clipped_work(np.array([0.0, 1.0]), p)
    assert pos == pytest.approx(0.25)
    assert neg == pytest.approx(-0.25)


def test_cycles_mean_and_sd_across_cycles():
    """Cycles of growing amplitude A_k: per-cycle peaks' mean and SD equal numpy's."""
    rate = 500.0
    amps = np.array([10.0, 12.0, 14.0, 20.0])
    t = np.arange(round(len(amps) * rate) + 1) / rate
    k = np.minimum((t * F).astype(int), len(amps) - 1)
    tau = amps[k] * np.sin(W * t)
    events = {"right": np.arange(len(amps) + 1) / F}
    st = _settings(_motor(rated=100, peak=100))
    res = selection.size_actuators(t, tau[:, None], np.zeros((t.size, 1)), np.zeros((t.size, 1)),
                            ["knee_r"], st, events)
    js = res.joint("knee_r")
    assert res.cycles == 4
    assert "right heel strikes" in res.segmentation
    # each cycle's peak falls on a sample (125 of 500): round-off (were 1e-6)
    assert js.cycle_mean.peak_torque == pytest.approx(amps.mean(), rel=1e-12)
    assert js.cycle_sd.peak_torque == pytest.approx(amps.std(ddof=1), rel=1e-12)
    curves = statistics.cycle_curves(t, tau, js.cycles, 101)
    assert curves.shape == (4, 101)
    # 25 % of a cycle: sin = 1, on a sample: round-off (was 1e-3)
    assert curves[:, 25] == pytest.approx(amps, rel=1e-12)


def test_segmentation_fallbacks():
    """Left joints use left strikes, else the right's; no events: window, else whole trial."""
    t = np.linspace(0.0, 3.0, 301)
    z = np.zeros((t.size, 2))
    tau = np.column_stack([np.sin(W * t), np.sin(W * t)])
    st = _settings(_motor())
    r = selection.size_actuators(t, tau, z, z, ["hip_r", "hip_l"], st, {"right": [0.0, 1.0, 2.0]})
    assert "left leg: right heel strikes" in r.segmentation
    assert len(r.joint("hip_l").cycles) == 2
    r = selection.size_actuators(
        t, tau, z, z, ["hip_r", "hip_l"], catalogue.with_settings(st, window=0.7)
    )
    assert len(r.joint("hip_r").cycles) == 4
    assert "0.7 s window" in r.segmentation
    r = selection.size_actuators(t, tau, z, z, ["hip_r", "hip_l"], st)
    assert r.joint("hip_r").cycles == [(0.0, 3.0)]
    assert "whole recording" in r.segmentation


def test_heel_strikes_from_force_interpolates():
    t = np.array([0.0, 0.01, 0.02, 0.03, 0.04])
    f = np.array([0.0, 10.0, 30.0, 5.0, 40.0])
    strikes = statistics.heel_strikes_from_force(t, f, 20.0)
    # linear interpolation, exact: 0.03 + 0.01 * 15 / 35 (was 0.0343, abs=1e-4: its rounding)
    assert strikes == pytest.approx([0.015, 0.03 + 0.01 * 15 / 35], abs=1e-12)


def test_requirements_by_hand():
    """Constant 10 N m, zero speed, qdd 100 rad/s^2: tau_m = 1.5*10/(10*0.8) + J*10*100."""
    t = np.linspace(0.0, 1.0, 101)
    tau, qd, qdd = np.full(t.size, 10.0), np.zeros(t.size), np.full(t.size, 100.0)
    m = _motor(inertia=1e-4)
    c = selection.evaluate(t, tau, qd, qdd, m, 10.0, _settings(m))
    want = 1.5 * 10 / (10 * 0.8) + 1e-4 * 10 * 100
    assert c.required_peak_torque == pytest.approx(want)
    assert c.required_continuous_torque == pytest.approx(want)
    assert c.margins["continuous_torque"] == pytest.approx(1.0 / want)
    assert c.margins["peak_torque"] == pytest.approx(3.0 / want)
    assert c.margins["speed"] == np.inf


def test_nothing_feasible_names_the_failing_limit():
    t = np.linspace(0.0, 1.0, 101)
    z = np.zeros(t.size)
    st = _settings(_motor(rated=1.0, peak=1.2), ratios=(10.0,))
    # peak 10 N m but short: rms is fine, the peak is not
    tau = np.where(t < 0.02, 10.0, 0.5)
    sel = selection.select_motor(t, tau, z, z, st)
    assert sel.chosen is None
    assert sel.limiting_factor == "peak_torque"
    assert sel.closest is not None
    assert sel.closest.margins["peak_torque"] < 1
    # fast joint: the speed fails (10 rad/s * 10 * 1.2 > 300 * 0.8 ... > no-load 30 rad/s)
    fast = _settings(_motor(speed=30.0, rated=10, peak=10), ratios=(10.0,))
    sel = selection.select_motor(t, np.full(t.size, 1.0), np.full(t.size, 10.0), z, fast)
    assert sel.chosen is None
    assert sel.limiting_factor == "speed"
    # a steady load above the rated torque: continuous torque fails first
    steady = np.full(t.size, 12.0)
    sel = selection.select_motor(t, steady, z, z, _settings(_motor(rated=1.0, peak=9)))
    assert sel.chosen is None
    assert sel.limiting_factor == "continuous_torque"


def test_ties_lightest_then_smaller_ratio_then_catalogue_order():
    t = np.linspace(0.0, 1.0, 11)
    z = np.zeros(t.size)
    tau = np.full(t.size, 5.0)
    a, b = _motor("a", mass=0.5), _motor("b", mass=0.5)
    heavy = _motor("heavy", mass=2.0, rated=50, peak=50)
    sel = selection.select_motor(t, tau, z, z, _settings(heavy, b, a, ratios=(30.0, 10.0, 20.0)))
    assert sel.chosen.motor.name == "b"
    assert sel.chosen.ratio == 10.0
    light = _motor("light", mass=0.1)
    sel = selection.select_motor(t, tau, z, z, _settings(a, light, ratios=(10.0,)))
    assert sel.chosen.motor.name == "light"


def test_zero_torque_joint_needs_no_actuator():
    t = np.linspace(0.0, 1.0, 11)
    z = np.zeros((t.size, 2))
    tau = np.column_stack([np.full(t.size, 5.0), np.zeros(t.size)])
    r = selection.size_actuators(t, tau, z, z, ["knee_r", "ankle_r"], _settings(_motor()))
    zero = r.joint("ankle_r")
    assert zero.selection.chosen is None
    assert zero.selection.limiting_factor == selection.NONE_REQUIRED
    assert zero.whole.peak_torque == 0.0
    assert zero.whole.rms_torque == 0.0
    assert r.joint("knee_r").selection.chosen is not None


def test_envelope_limits_torque_at_speed():
    """Peak torque and no-load speed each fine, but high torque at high speed is not."""
    m = _motor(rated=1.0, peak=3.0, speed=100.0, stall_torque=3.0)
    assert m.peak_envelope([0.0, 50.0, 100.0, 150.0]) == pytest.approx([3.0, 1.5, 0.0, 0.0])
    assert m.continuous_envelope([0.0, 80.0]) == pytest.approx([1.0, 0.6])
    t = np.linspace(0.0, 1.0, 101)
    # 2.4 N m at the joint -> 2.4*1.5/(1*0.8) = 4.5?  use ratio 10: 0.45 N m at 84 rad/s motor
    st = _settings(m, ratios=(10.0,), safety_factor=1.0, efficiency=1.0, speed_factor=1.0)
    tau = np.where(t < 0.05, 25.0, 1.0)  # 2.5 N m at the motor, briefly
    qd = np.where(t < 0.05, 8.0, 0.0)  # 80 rad/s at the motor then: envelope 0.6 N m
    c = selection.evaluate(t, tau, qd, np.zeros(t.size), m, 10.0, st)
    assert c.margins["peak_torque"] > 1
    assert c.margins["speed"] > 1
    assert c.margins["envelope"] == pytest.approx(0.6 / 2.5)
    assert c.limiting_factor == "envelope"


def test_bundled_catalogue_and_bad_entries():
    st = catalogue.load_actuators(DEFAULT_ACTUATORS)
    assert st.safety_factor == 1.5
    assert len(st.motors) >= 5
    assert all(m.source and m.mass > 0 and m.rotor_inertia > 0 for m in st.motors)
    good = {"name": "x", "rated_torque_nm": 1, "peak_torque_nm": 2, "rated_speed_rpm": 1000,
            "no_load_speed_rpm": 2000, "torque_constant_nm_per_a": 0.1,
            "rotor_inertia_gcm2": 100, "mass_g": 300}
    m = catalogue.parse_motor(good)
    assert m.rated_speed == pytest.approx(1000 * 2 * np.pi / 60)
    assert m.rotor_inertia == pytest.approx(1e-5)
    with pytest.raises(catalogue.SizingError, match="missing"):
        catalogue.parse_motor({"name": "x"})
    with pytest.raises(catalogue.SizingError, match="peak torque below"):
        catalogue.parse_motor({**good, "peak_torque_nm": 0.5})
    with pytest.raises(catalogue.SizingError, match="positive"):
        catalogue.parse_actuators({"safety_factor": -1, "motors": [good]})
    with pytest.raises(catalogue.SizingError, match="unknown keys"):
        catalogue.parse_actuators({"motors": [good], "saftey_factor": 2})


def test_sit_to_stand_seed004_rule():
    """Seed 004: about 1 N m per kg of user mass for sit-to-stand. The 3-DoF chain (both
    legs lumped, feet fixed, seat-off to upright in 1.5 s) gives per-leg peaks of the same
    order; at seat-off the torque is the gravity term alone (the move starts at rest).
    """
    d = sim_sts.seed004_rise(65.0)
    peak = np.abs(d["tau"][:, :3]).max(axis=0) / 65.0  # hip, knee, ankle per leg
    assert 0.6 < peak.max() < 1.5
    assert peak[1] > 0.5  # knee extensor demand at seat-off
    assert d["tau"][0] == pytest.approx(d["tau_static"][0], abs=1e-9)
    assert np.abs(d["tau"][-1]).max() < 1e-9  # upright, at rest: no torque
    assert d["tau"][0, 1] < 0
    assert d["tau"][0, 0] < 0
    # per leg is half the lumped chain
    assert d["tau_lumped"][:, 1] / 2 == pytest.approx(d["tau"][:, 1])


def test_vectorised_ratios_equal_the_single_evaluation():
    """``evaluate_ratios`` (one numpy pass per motor) gives what ``evaluate`` gives per pair."""
    settings = catalogue.load_actuators(DEFAULT_ACTUATORS)
    rng = np.random.default_rng(5)
    t = np.sort(rng.uniform(0, 3, 400))
    tau, qd, qdd = rng.normal(0, 40, 400), rng.normal(0, 3, 400), rng.normal(0, 30, 400)
    for motor in settings.motors:
        ratios = motor.ratios or settings.ratios
        many = selection.evaluate_ratios(t, tau, qd, qdd, motor, ratios, settings)
        for r, c in zip(ratios, many, strict=True):
            one = selection.evaluate(t, tau, qd, qdd, motor, r, settings)
            assert c.ratio == one.ratio
            for a, b in ((c.required_continuous_torque, one.required_continuous_torque),
                         (c.required_peak_torque, one.required_peak_torque),
                         (c.required_motor_speed, one.required_motor_speed)):
                assert a == pytest.approx(b, rel=1e-12)  # the same arithmetic: round-off
            for k, m in one.margins.items():
                assert c.margins[k] == pytest.approx(m, rel=1e-12)


