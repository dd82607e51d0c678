"""Sit-to-stand: the synthetic rise (exact torques, seat load) and the phase detector.

Live: coordinates with 0.5 deg / 1 mm noise at 200 Hz through the pipeline's Kalman bank,
COM velocity through the model, :class:`SitToStandDetector`. Offline: the same noisy
coordinates through a 6 Hz zero-lag Butterworth, :func:`sts_phases_offline`. Truth: the
synthetic rise's COM velocity (2 kHz) and its profile times.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pinocchio as pin
import pytest

from exo_core.names import COORDINATES
from exo_dynamics.anthropometry import make_subject
from exo_dynamics.model import build_biped
from exo_pipeline.steps import measurement_scales
from exo_sensors import sit_to_stand as ss
from exo_sensors.joint_filter import FilterSettings, KalmanBank, butterworth_states
from exo_sim import sit_to_stand as sts
from exo_sim.reference import lagrange_euler as le

RATE = 200.0


@cache
def trial() -> tuple:
    """The biped and its sampled synthetic rise."""
    b = build_biped(make_subject(65.0, 1.78))
    return b, sts.sample(b, rate=RATE)


def com_velocity(b: object, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """COM velocity (n, 3) of coordinates (COORDINATES order)."""
    out = np.empty((len(q), 3))
    for i in range(len(q)):
        pin.centerOfMass(b.model, b.data, b.to_pin(q[i]), b.to_pin(qd[i]))
        out[i] = b.data.vcom[0]
    return out


def noisy(tr: sts.StsTrial, seed: int = 0) -> np.ndarray:
    """Coordinates with lab-like noise."""
    rng = np.random.default_rng(seed)
    scale = np.array([1e-3] * 2 + [np.deg2rad(0.5)] * 7)
    return tr.q + rng.normal(0.0, 1.0, tr.q.shape) * scale


def test_synthetic_rise_is_consistent() -> None:
    """Feet fixed, base residuals zero, seat load gone at seat-off, joint torques equal the
    independent Lagrange-Euler chain (seed 004, no Pinocchio) once off the seat.
    """
    b, tr = trial()
    assert np.abs(tr.tau[:, :3]).max() < 1e-8
    assert tr.seat[tr.t >= tr.phases["seat_off"]].max() == 0.0
    assert tr.seat[tr.t < 1.0].min() > 300.0
    # ankles stay put: pelvis = ankle - thigh - shank vectors by construction; check via FK
    for i in (0, 300, 500, 800):
        pin.forwardKinematics(b.model, b.data, b.to_pin(tr.q[i]))
        ankle = b.data.oMi[b.model.getJointId("ankle_r")].translation
        assert abs(ankle[0]) < 1e-12
    chain = le.standing_chain(make_subject(65.0, 1.78), legs=2)
    off = np.flatnonzero(tr.t > tr.phases["seat_off"] + 0.01)[::20]
    for i in off:
        a, k, h = tr.q[i, 5], tr.q[i, 4], tr.q[i, 3]
        res = le.inverse_dynamics(
            chain,
            le.dh_from_joints(a, k, h),
            le.rates_dh_from_joints(*tr.qd[i, [5, 4, 3]]),
            le.rates_dh_from_joints(*tr.qdd[i, [5, 4, 3]]),
        )
        lumped = le.joint_torques_from_dh(res.tau)  # ankle, knee, hip of both legs
        assert np.allclose(2.0 * tr.tau[i, [5, 4, 3]], lumped, atol=1e-6), (tr.t[i], lumped)
    ph = tr.phases
    assert ph["start"] < ph["I_end"] < ph["seat_off"] < ph["II_end"] < ph["end"]


@pytest.mark.parametrize("mode", ["live", "offline"])
def test_phase_boundaries(mode: str) -> None:
    """Boundary errors: start within 200 ms (a minimum-jerk start is slow: the speed needs
    that long to reach 0.08 m/s live, 0.05 m/s offline), peaks within 60 ms live (noisy,
    broad forward peak) and 30 ms offline, end within 300 ms early (the speed falls under
    the stop threshold before the motion ends).
    """
    b, tr = trial()
    z = noisy(tr)
    if mode == "live":
        bank = KalmanBank(COORDINATES, FilterSettings(method="kalman"), measurement_scales())
        ests = [bank.step(float(t), z[k]) for k, t in enumerate(tr.t)]
        q = np.array([e.q for e in ests])
        qd = np.array([e.qd for e in ests])
        v = com_velocity(b, q, qd)
        det = ss.SitToStandDetector()
        states = []
        lat = {}
        for k, t in enumerate(tr.t):
            for name, when in det.step(float(t), v[k, 0], v[k, 2], float(q[k, 1])):
                lat[name] = float(t) - when
            states.append(det.phase())
        got = det.boundaries
        assert states[-1] == ss.STANDING
        print("\nlive latency (s):", {k: round(x, 3) for k, x in lat.items()})
    else:
        q, qd, _ = butterworth_states(tr.t, z, 6.0, 4)
        v = com_velocity(b, q, qd)
        got = ss.sts_phases_offline(tr.t, v[:, 0], v[:, 2])
    truth = tr.phases
    err = {k: got[k] - truth[k] for k in ("start", "I_end", "II_end", "end")}
    print(f"{mode} boundary error (ms):", {k: round(1e3 * x, 1) for k, x in err.items()})
    assert 0.0 <= err["start"] < 0.2
    peak = 0.06 if mode == "live" else 0.03
    assert abs(err["I_end"]) < peak
    assert abs(err["II_end"]) < peak
    assert -0.3 < err["end"] < 0.1
    assert ss.phase_at(got, truth["seat_off"]) == "II"


def test_false_start_returns_to_sitting() -> None:
    """A lean forward and back without rising is not a stand."""
    det = ss.SitToStandDetector()
    t = np.arange(0.0, 3.0, 0.005)
    vx = 0.3 * np.sin(np.pi * np.clip(t - 0.5, 0, 1)) * ((t > 0.5) & (t < 1.5))
    for k, ti in enumerate(t):
        det.step(float(ti), float(vx[k]), 0.0, 0.6)
    assert det.phase() == ss.SITTING
