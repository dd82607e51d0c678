"""Closed-form Lagrange (swing leg, seed 000 plant) against Pinocchio RNEA.

Tolerances are round-off: two formulations in double precision agree to about 1e-13
relative; 1e-14-1e-12 for angles, positions and unit-size matrices, 1e-9 for
accelerations, torques and forces of 1e1-1e3 (TOL, conftest.py).
"""

from collections.abc import Callable

import numpy as np
import pinocchio as pin
import pytest

from exo_dynamics.anthropometry import Subject
from exo_sim.gait_reference import normal_gait
from exo_sim.reference.chain import Body, cross2, n, u
from exo_sim.reference.lagrange import (
    SEED000_DH_LENGTHS,
    PlantModel,
    SwingLeg,
    dh_to_plant,
    plant_angles,
    plant_dynamics,
    plant_points,
    plant_to_dh,
    plant_torques,
    plant_torques_seed_eq9,
    swing_leg_dynamics,
    swing_leg_torques,
)
from exo_sim.reference.lagrange_euler import dh_transform

N = 50
LEGS = {"r": [0, 1, 2, 3, 4, 5], "l": [0, 1, 2, 6, 7, 8]}


def test_swing_leg_with_foot_link_matches_rnea(
    subject: Subject, rnea: Callable, random_state: Callable, report: Callable,
) -> None:
    leg = SwingLeg.from_subject(subject, foot="link")
    rng = np.random.default_rng(10)
    err = 0.0
    for _ in range(N):
        q, v, a = random_state(rng)
        tau = rnea(q, v, a)
        for sel in LEGS.values():
            err = max(err, np.abs(swing_leg_torques(leg, q[sel], v[sel], a[sel])
                                  - tau[sel[3:]]).max())
    report("Lagrange swing leg (thigh, shank, foot) vs RNEA", err)


def test_swing_leg_with_lumped_foot_matches_rnea(
    subject: Subject, rnea: Callable, random_state: Callable, report: Callable,
) -> None:
    rng = np.random.default_rng(11)
    err = 0.0
    for _ in range(N):
        q, v, a = random_state(rng)
        v[[5, 8]] = a[[5, 8]] = 0.0  # ankles locked: the foot moves with the shank
        tau = rnea(q, v, a)
        for sel in LEGS.values():
            leg = SwingLeg.from_subject(subject, foot="lumped", ankle=q[sel[5]])
            err = max(err, np.abs(swing_leg_torques(leg, q[sel], v[sel], a[sel])
                                  - tau[sel[3:5]]).max())
    report("Lagrange two-link swing leg (foot lumped) vs RNEA", err)


def test_swing_leg_without_foot_is_the_massless_foot_case(subject: Subject) -> None:
    rng = np.random.default_rng(12)
    two = SwingLeg.from_subject(subject, foot="none")
    massless = SwingLeg(two.thigh, two.shank, Body(0.0, 0.1, 0.0))
    for _ in range(10):
        phi, phid, phidd, acc = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3), \
            rng.normal(size=2)
        q2 = swing_leg_dynamics(two, phi[:2], phid[:2], phidd[:2], acc)
        q3 = swing_leg_dynamics(massless, phi, phid, phidd, acc)
        np.testing.assert_allclose(q2, q3[:2], atol=1e-12)
        assert abs(q3[2]) < 1e-12


def _plant_state(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    theta = np.array([rng.uniform(-0.4, 0.4), rng.uniform(-0.4, 0.8), rng.uniform(-1.0, 0.6)])
    return theta, rng.normal(0.0, 3.0, 3), rng.normal(0.0, 30.0, 3)


def test_plant_swing_hip_knee_match_floating_rnea(
    subject: Subject, rnea: Callable, report: Callable,
) -> None:
    """Stance leg = left, knee straight, ankle at the origin; swing = right, ankle locked."""
    rng = np.random.default_rng(13)
    err = 0.0
    for _ in range(N):
        theta, thetad, thetadd = _plant_state(rng)
        ankle_r = rng.uniform(-0.4, 0.3)
        plant = PlantModel.from_subject(subject, lump_foot=True, ankle=ankle_r)
        l1, b1 = plant.stance.length, theta[0] + np.pi
        hip = l1 * u(b1)
        hip_acc = l1 * (n(b1) * thetadd[0] - u(b1) * thetad[0] ** 2)
        hip_vel = l1 * n(b1) * thetad[0]
        tilt, tiltd, tiltdd = rng.uniform(-0.2, 0.2), rng.normal(0, 2), rng.normal(0, 20)

        def coords(th: np.ndarray, t: float, ank: float, p: np.ndarray) -> np.ndarray:
            # inverse of plant_angles: hip_l = th1 - tilt, hip_r = th2 - tilt, knee_r = th2 - th3
            return np.array([p[0], p[1], t, th[1] - t, th[1] - th[2], ank,
                             th[0] - t, 0.0, 0.1])

        q = coords(theta, tilt, ankle_r, hip)
        v = coords(thetad, tiltd, 0.0, hip_vel)
        a = coords(thetadd, tiltdd, 0.0, hip_acc)
        v[8] = a[8] = 0.0
        np.testing.assert_allclose(plant_angles(q[2], q[6], q[3], q[4]), theta, atol=1e-14)
        tau = rnea(q, v, a)
        err = max(err, np.abs(plant_torques(plant, theta, thetad, thetadd)[1:]
                              - tau[[3, 4]]).max())
    report("Lagrange plant (seed 000) swing hip/knee vs floating RNEA", err)


def _pin_plant(plant: PlantModel) -> tuple[pin.Model, pin.Data]:
    """Fixed-base Pinocchio chain of the plant (test only): relative angles, axes -y."""
    model = pin.Model()
    axis = np.array([0.0, -1.0, 0.0])
    st, th, sh = plant.stance, plant.thigh, plant.shank

    def down(body: Body) -> np.ndarray:
        return body.com * np.array([np.sin(body.com_angle), 0.0, -np.cos(body.com_angle)])

    parent = 0
    for name, body, z, com in (
        ("ankle", st, 0.0, -down(st)),  # the rod points up from the ankle
        ("hip", th, st.length, down(th)),
        ("knee", sh, -th.length, down(sh)),
    ):
        jid = model.addJoint(parent, pin.JointModelRevoluteUnaligned(axis),
                             pin.SE3(np.eye(3), np.array([0.0, 0.0, z])), name)
        model.appendBodyToJoint(jid, pin.Inertia(body.mass, com, np.eye(3) * body.inertia),
                                pin.SE3.Identity())
        parent = jid
    return model, model.createData()


@pytest.mark.parametrize("lengths", [None, SEED000_DH_LENGTHS])
def test_plant_matches_fixed_base_pinocchio(
    subject: Subject, report: Callable, lengths: tuple[float, float, float] | None,
) -> None:
    plant = PlantModel.from_subject(subject, lengths=lengths, ankle=0.2)
    model, data = _pin_plant(plant)
    rel = np.array([[1.0, 0.0, 0.0], [-1.0, 1.0, 0.0], [0.0, -1.0, 1.0]])  # absolute -> relative
    rng = np.random.default_rng(14)
    err = 0.0
    for _ in range(N):
        theta, thetad, thetadd = _plant_state(rng)
        tp = pin.rnea(model, data, rel @ theta, rel @ thetad, rel @ thetadd).copy()
        expected = np.array([-tp[0], tp[1], -tp[2]])  # ankle dorsiflexor, hip, knee flexor
        err = max(err, np.abs(plant_torques(plant, theta, thetad, thetadd) - expected).max())
    report(f"Lagrange plant (seed 000, lengths {lengths}) vs fixed-base RNEA", err)


def test_plant_is_the_swing_leg_on_an_inverted_rod(subject: Subject) -> None:
    """The plant's explicit formulas equal the swing leg's with phi1 = theta1 + pi."""
    plant = PlantModel.from_subject(subject)
    leg = SwingLeg(plant.stance, plant.thigh, plant.shank)  # rod angle theta1 + pi hangs "down"
    rng = np.random.default_rng(15)
    for _ in range(10):
        theta, thetad, thetadd = _plant_state(rng)
        phi = theta + np.array([np.pi, 0.0, 0.0])
        np.testing.assert_allclose(plant_dynamics(plant, theta, thetad, thetadd),
                                   swing_leg_dynamics(leg, phi, thetad, thetadd), atol=1e-10)


def test_plant_dh_mapping_reproduces_positions(subject: Subject) -> None:
    plant = PlantModel.from_subject(subject, lengths=SEED000_DH_LENGTHS)
    rng = np.random.default_rng(16)
    for _ in range(20):
        theta, _, _ = _plant_state(rng)
        q_dh = plant_to_dh(theta)
        np.testing.assert_allclose(dh_to_plant(q_dh), theta, atol=1e-14)
        T = np.eye(4)
        points = []
        for a_i, q_i in zip(SEED000_DH_LENGTHS, q_dh, strict=True):
            T = T @ dh_transform(a_i, 0.0, 0.0, q_i)
            points.append(T[:2, 3])  # (x0 forward, y0 up) = world (x, z)
        p = plant_points(plant, theta)
        for got, name in zip(points, ("hip", "knee", "ankle"), strict=True):
            np.testing.assert_allclose(got, p[name], atol=1e-12)
    assert plant.thigh.length == pytest.approx(0.505)
    assert plant.shank.length == pytest.approx(0.38)
    assert plant.stance.length == pytest.approx(0.885)


def _stance_rod_angle(r: np.ndarray, rd: np.ndarray, rdd: np.ndarray) -> tuple[float, ...]:
    """theta1 and derivatives of the ankle->hip line, from r = hip->ankle = l u(theta1)."""
    r2 = r @ r
    c1, c2 = cross2(r, rd), cross2(r, rdd)
    return (float(np.arctan2(r[0], -r[1])), c1 / r2, (c2 * r2 - 2 * c1 * (r @ rd)) / r2**2)


def test_seed000_eq9_effect_on_a_5kmh_swing(subject: Subject) -> None:
    """Print how far seed 000's eq. 9 is from the full plant equations over a 5 km/h swing."""
    gait = normal_gait(5.0, 1.78)
    plant = PlantModel.from_subject(subject, lengths=SEED000_DH_LENGTHS, lump_foot=True)
    t = np.linspace(0.0, gait.stride_time, 2001)[:-1]
    swing = ~gait.in_stance(t, "r") & gait.in_stance(t, "l")  # right single swing
    t = t[swing]
    qr = [gait.joint_angles(t, "r", d) for d in range(3)]
    ql = [gait.joint_angles(t, "l", d) for d in range(3)]
    tl = [gait.pelvis_tilt(t, d) for d in range(3)]
    lt, ls = plant.thigh.length, plant.shank.length  # the rod: stance thigh + shank
    full, printed, fixed, summed, no_rod = [], [], [], [], []
    for k in range(len(t)):
        th2 = [tl[d][k] + qr[d][k, 0] for d in range(3)]
        th3 = [th2[d] - qr[d][k, 1] for d in range(3)]
        ft = [tl[d][k] + ql[d][k, 0] for d in range(3)]  # stance thigh, shank absolute
        fs = [ft[d] - ql[d][k, 1] for d in range(3)]
        r = lt * u(ft[0]) + ls * u(fs[0])
        rd = lt * n(ft[0]) * ft[1] + ls * n(fs[0]) * fs[1]
        rdd = (lt * (n(ft[0]) * ft[2] - u(ft[0]) * ft[1] ** 2)
               + ls * (n(fs[0]) * fs[2] - u(fs[0]) * fs[1] ** 2))
        th1 = _stance_rod_angle(r, rd, rdd)
        theta = np.array([th1[0], th2[0], th3[0]])
        thetad = np.array([th1[1], th2[1], th3[1]])
        thetadd = np.array([th1[2], th2[2], th3[2]])
        full.append(plant_torques(plant, theta, thetad, thetadd)[1:])
        no_rod.append(plant_torques(plant, theta, thetad * [0, 1, 1], thetadd * [0, 1, 1])[1:])
        for out, as_printed in ((printed, True), (fixed, False)):
            m_h, m_k = plant_torques_seed_eq9(plant, theta, thetadd, as_printed=as_printed)
            out.append([m_h, -m_k])  # hip = M_h as the paper claims; knee flexor = -M_k
        summed.append([fixed[-1][0] - fixed[-1][1], fixed[-1][1]])  # hip = Q2 + Q3 instead
    full, printed, fixed, summed, no_rod = map(np.array, (full, printed, fixed, summed, no_rod))

    def rms(x: np.ndarray) -> np.ndarray:
        return np.sqrt(np.mean(x**2, axis=0))

    lines = [f"seed 000 plant, 65 kg / 1.78 m, a = {SEED000_DH_LENGTHS} m, 5 km/h, "
             f"{len(t)} samples of right single-leg swing ({t[-1] - t[0]:.3f} s)",
             "                          hip (N m)          knee (N m)",
             f"full: peak |tau|       {np.abs(full).max(0)[0]:8.2f}          "
             f"{np.abs(full).max(0)[1]:8.2f}",
             f"full: rms              {rms(full)[0]:8.2f}          {rms(full)[1]:8.2f}"]
    for name, x in (("eq.9 as printed", printed), ("eq.9 gravity sign fixed", fixed),
                    ("eq.9 fixed, hip=Mh+Mk", summed),
                    ("full, stance rod frozen", no_rod)):
        d = x - full
        lines.append(f"{name:24s} rms err {rms(d)[0]:6.2f}  peak {np.abs(d).max(0)[0]:6.2f} | "
                     f"rms err {rms(d)[1]:6.2f}  peak {np.abs(d).max(0)[1]:6.2f}")
    print("\n" + "\n".join(lines))
    # The printed sign error dominates: the sign-consistent form is far closer.
    assert rms(fixed - full)[0] < rms(printed - full)[0]
    # a discrimination threshold (1 N m against agreement to round-off), not a bound
    assert rms(printed - full).max() > 1.0
