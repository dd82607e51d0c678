"""Bottom-up Newton-Euler with a ground reaction against the floating Biped's RNEA.

Tolerances are round-off: two formulations in double precision agree to about 1e-13
relative; 1e-14-1e-12 for angles, positions and unit-size matrices, 1e-9 for
accelerations, torques and forces of 1e1-1e3 (TOL, conftest.py).
"""

from collections.abc import Callable

import numpy as np
import pinocchio as pin

from exo_dynamics.anthropometry import Subject
from exo_dynamics.model import Biped
from exo_sim.reference.chain import leg_bodies
from exo_sim.reference.lagrange import SwingLeg, swing_leg_torques
from exo_sim.reference.newton_euler import foot_point, leg_kinematics, leg_torques

N = 50
LEGS = {"foot_r": [0, 1, 2, 3, 4, 5], "foot_l": [0, 1, 2, 6, 7, 8]}


def test_bottom_up_with_grf_matches_rnea(
    subject: Subject, rnea: Callable, random_state: Callable, report: Callable,
) -> None:
    rng = np.random.default_rng(30)
    geo = subject.foot
    err = 0.0
    for _ in range(N):
        q, v, a = random_state(rng)
        for foot, sel in LEGS.items():
            cop = foot_point(subject, q[sel], (rng.uniform(geo.heel_x, geo.toe_x), geo.sole_z))
            force = np.array([rng.normal(0.0, 150.0), rng.uniform(0.0, 1000.0)])
            f3 = np.array([force[0], 0.0, force[1]])
            wrench = np.concatenate([f3, np.cross([cop[0], 0.0, cop[1]], f3)])
            tau = rnea(q, v, a, {foot: wrench})
            got = leg_torques(subject, q[sel], v[sel], a[sel], force, cop)
            err = max(err, np.abs(got - tau[sel[3:]]).max())
    report("Newton-Euler bottom-up with GRF + COP vs RNEA", err)


def test_free_moment_adds_to_every_joint(
    subject: Subject, rnea: Callable, random_state: Callable, report: Callable,
) -> None:
    rng = np.random.default_rng(31)
    err = 0.0
    for _ in range(10):
        q, v, a = random_state(rng)
        sel = LEGS["foot_r"]
        moment_y = rng.normal(0.0, 20.0)  # world +y; the planar sign convention is about -y
        tau = rnea(q, v, a, {"foot_r": np.array([0, 0, 0, 0, moment_y, 0.0])})
        got = leg_torques(subject, q[sel], v[sel], a[sel], free_moment=-moment_y)
        err = max(err, np.abs(got - tau[3:6]).max())
    report("Newton-Euler free moment vs RNEA", err)


def test_without_contact_equals_lagrange_swing_leg(
    subject: Subject, random_state: Callable, report: Callable,
) -> None:
    leg = SwingLeg.from_subject(subject)
    rng = np.random.default_rng(32)
    err = 0.0
    for _ in range(N):
        q, v, a = random_state(rng)
        sel = LEGS["foot_l"]
        err = max(err, np.abs(leg_torques(subject, q[sel], v[sel], a[sel])
                              - swing_leg_torques(leg, q[sel], v[sel], a[sel])).max())
    report("Newton-Euler vs closed-form Lagrange (no contact)", err)


def test_own_kinematics_match_pinocchio(subject: Subject, biped: Biped,
                                        random_state: Callable) -> None:
    """Joint centres, COM positions and COM accelerations against Pinocchio's."""
    model, data = biped.model, biped.data
    bodies = leg_bodies(subject)
    rng = np.random.default_rng(33)
    for _ in range(10):
        q, v, a = random_state(rng)
        qp, vp, ap = biped.to_pin(q), biped.to_pin(v), biped.to_pin(a)
        pin.forwardKinematics(model, data, qp, vp, ap)
        states = leg_kinematics(bodies, q[LEGS["foot_r"]], v[LEGS["foot_r"]],
                                a[LEGS["foot_r"]])
        for seg, joint in (("thigh", "hip_r"), ("shank", "knee_r"), ("foot", "ankle_r")):
            jid = model.getJointId(joint)
            M = data.oMi[jid]
            np.testing.assert_allclose(states[seg].proximal, M.translation[[0, 2]], atol=1e-12)
            com_local = model.inertias[jid].lever
            com = M.act(com_local)
            acc = pin.getClassicalAcceleration(model, data, jid, pin.LOCAL)
            acc_com = M.rotation @ (acc.linear + np.cross(acc.angular, com_local)
                                    + np.cross(data.v[jid].angular,
                                               np.cross(data.v[jid].angular, com_local)))
            np.testing.assert_allclose(states[seg].com, com[[0, 2]], atol=1e-12)
            np.testing.assert_allclose(states[seg].com_acc, acc_com[[0, 2]], atol=1e-9)
