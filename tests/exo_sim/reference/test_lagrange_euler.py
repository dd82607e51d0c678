"""D-H Lagrange-Euler standing chain (fixed feet) against the floating Biped's RNEA.

Tolerances are round-off: two formulations in double precision agree to about 1e-13
relative; 1e-14-1e-12 for angles, positions and unit-size matrices, 1e-9 for
accelerations, torques and forces of 1e1-1e3 (TOL, conftest.py).
"""

from collections.abc import Callable

import numpy as np
import pinocchio as pin

from exo_dynamics.anthropometry import Subject
from exo_dynamics.model import Biped
from exo_sim.reference.chain import n, u
from exo_sim.reference.lagrange_euler import (
    christoffel,
    dh_from_joints,
    gravity_terms,
    inverse_dynamics,
    joint_torques_from_dh,
    joints_from_dh,
    mass_matrix,
    mass_matrix_derivatives,
    rates_dh_from_joints,
    standing_chain,
    velocity_terms,
)

N = 50


def _standing_state(subject: Subject, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """Both legs alike, both feet fixed at a random flat-ish angle; pelvis from the chain."""
    ls, lt = subject.segments["shank"].length, subject.segments["thigh"].length
    foot = rng.uniform(-0.2, 0.2)
    ank, kn, hp = rng.uniform(-0.5, 0.4), rng.uniform(0.0, 1.6), rng.uniform(-0.3, 1.6)
    jd, jdd = rng.normal(0.0, 3.0, 3), rng.normal(0.0, 30.0, 3)  # (ankle, knee, hip)
    ang = np.array([foot - ank, foot - ank + kn, foot - ank + kn - hp])  # shank, thigh, HAT
    om = np.array([-jd[0], -jd[0] + jd[1], -jd[0] + jd[1] - jd[2]])
    al = np.array([-jdd[0], -jdd[0] + jdd[1], -jdd[0] + jdd[1] - jdd[2]])
    ankle_pos = rng.uniform(-1.0, 1.0, 2) * [1.0, 0.0] + [0.0, -subject.foot.sole_z]
    # knee = ankle - ls u(shank), hip = knee - lt u(thigh) (segments point down)
    hip = ankle_pos - ls * u(ang[0]) - lt * u(ang[1])
    hip_v = -ls * n(ang[0]) * om[0] - lt * n(ang[1]) * om[1]
    hip_a = (-ls * (n(ang[0]) * al[0] - u(ang[0]) * om[0] ** 2)
             - lt * (n(ang[1]) * al[1] - u(ang[1]) * om[1] ** 2))
    legs = np.array([hp, kn, ank])
    return {
        "q": np.array([*hip, ang[2], *legs, *legs]),
        "v": np.array([*hip_v, om[2], *jd[::-1], *jd[::-1]]),
        "a": np.array([*hip_a, al[2], *jdd[::-1], *jdd[::-1]]),
        "joints": np.array([ank, kn, hp]), "jd": jd, "jdd": jdd,
        "ankle": ankle_pos, "foot": np.array(foot),
    }


def test_standing_chain_matches_floating_rnea(
    subject: Subject, rnea: Callable, report: Callable,
) -> None:
    """Symmetric stance: the feet's wrench that zeroes the pelvis residual makes the Biped a
    fixed-foot chain; the two-leg D-H chain then carries twice each leg's torque.
    """
    chain = standing_chain(subject, legs=2)
    rng = np.random.default_rng(20)
    err = 0.0
    for _ in range(N):
        s = _standing_state(subject, rng)
        q, v, a = s["q"], s["v"], s["a"]
        ax, az = s["ankle"]
        # unit force x, force z at the ankle and a unit couple about y, as origin wrenches
        basis = [np.array([1.0, 0, 0, 0, az, 0]), np.array([0, 0, 1.0, 0, -ax, 0]),
                 np.array([0, 0, 0, 0, 1.0, 0])]

        def tau(w: np.ndarray, q: np.ndarray = q, v: np.ndarray = v, a: np.ndarray = a,
                ) -> np.ndarray:
            return rnea(q, v, a, {"foot_r": w, "foot_l": w})

        t0 = tau(np.zeros(6))
        scale = 1e3  # columns from large loads: no cancellation against t0
        A = np.column_stack([(tau(scale * e)[:3] - t0[:3]) / scale for e in basis])
        x = np.linalg.solve(A, -t0[:3])
        for _ in range(2):  # refine: tau is affine in the wrench
            x -= np.linalg.solve(A, tau(sum(xi * e for xi, e in zip(x, basis, strict=True)))[:3])
        t = tau(sum(xi * e for xi, e in zip(x, basis, strict=True)))
        assert np.abs(t[:3]).max() < 1e-8  # pelvis residual gone
        np.testing.assert_allclose(t[3:6], t[6:9], atol=1e-9)
        terms = inverse_dynamics(chain, dh_from_joints(*s["joints"], foot=float(s["foot"])),
                                 rates_dh_from_joints(*s["jd"]), rates_dh_from_joints(*s["jdd"]))
        err = max(err, np.abs(joint_torques_from_dh(terms.tau) - 2 * t[[5, 4, 3]]).max())
    report("Lagrange-Euler (D-H) standing chain vs floating RNEA", err)


def test_gravity_and_velocity_parts_separately(
    subject: Subject, rnea: Callable, report: Callable,
) -> None:
    """c(q) is the static torque, h the torque at zero acceleration minus c (seed 001)."""
    chain = standing_chain(subject, legs=2)
    rng = np.random.default_rng(21)
    err = 0.0
    for _ in range(10):
        s = _standing_state(subject, rng)
        qdh = dh_from_joints(*s["joints"], foot=float(s["foot"]))
        qd = rates_dh_from_joints(*s["jd"])
        full = inverse_dynamics(chain, qdh, qd, np.zeros(3))
        np.testing.assert_allclose(full.c, gravity_terms(chain, qdh))
        np.testing.assert_allclose(full.h, velocity_terms(chain, qdh, qd))
        static = inverse_dynamics(chain, qdh, np.zeros(3), np.zeros(3))
        err = max(err, np.abs(static.tau - full.c).max(), np.abs(static.h).max())
    report("Lagrange-Euler h(q, 0) = 0 and tau(q, 0, 0) = c(q)", err)


def test_mass_matrix_derivatives_are_exact(subject: Subject) -> None:
    chain = standing_chain(subject, legs=1)
    rng = np.random.default_rng(22)
    for _ in range(5):
        q = rng.normal(size=3)
        D = mass_matrix(chain, q)
        np.testing.assert_allclose(D, D.T, atol=1e-14)
        assert np.all(np.linalg.eigvalsh(D) > 0)
        dD = mass_matrix_derivatives(chain, q)
        for k in range(3):
            e = np.zeros(3)
            e[k] = 1e-6
            fd = (mass_matrix(chain, q + e) - mass_matrix(chain, q - e)) / 2e-6
            # central difference, h = 1e-6: truncation h^2/6 |D(3)|, about 1e-13 for O(1)
            # derivatives; round-off eps |D| / h, about 1e-10: 1e-8 covers both
            np.testing.assert_allclose(dD[k], fd, atol=1e-8)


def test_christoffel_gives_skew_symmetric_ddot_minus_2c(subject: Subject) -> None:
    """With C_kj = sum_i c_ijk q'_i, Ddot - 2C is skew-symmetric (passivity)."""
    chain = standing_chain(subject, legs=1)
    rng = np.random.default_rng(23)
    q, qd = rng.normal(size=3), rng.normal(size=3)
    c = christoffel(chain, q)
    C = np.einsum("ijk,i->kj", c, qd)
    Ddot = np.einsum("kij,k->ij", mass_matrix_derivatives(chain, q), qd)
    N_ = Ddot - 2 * C
    np.testing.assert_allclose(N_, -N_.T, atol=1e-12)
    np.testing.assert_allclose(C @ qd, velocity_terms(chain, q, qd), atol=1e-12)


def test_dh_mapping_matches_biped_kinematics(subject: Subject, biped: Biped) -> None:
    chain = standing_chain(subject)
    rng = np.random.default_rng(24)
    model, data = biped.model, biped.data
    for _ in range(10):
        s = _standing_state(subject, rng)
        qdh = dh_from_joints(*s["joints"], foot=float(s["foot"]))
        np.testing.assert_allclose(joints_from_dh(qdh, foot=float(s["foot"])), s["joints"])
        frames = chain.frames(qdh)
        pin.forwardKinematics(model, data, biped.to_pin(s["q"]))
        ankle = data.oMi[model.getJointId("ankle_r")].translation[[0, 2]]
        for i, joint in ((1, "knee_r"), (2, "hip_r")):
            got = ankle + frames[i][:2, 3]  # base at the ankle, (x0, y0) = world (x, z)
            want = data.oMi[model.getJointId(joint)].translation[[0, 2]]
            np.testing.assert_allclose(got, want, atol=1e-12)
        hat_dir = frames[3][:2, 3] - frames[2][:2, 3]  # along the HAT, up at zero tilt
        tilt = s["q"][2]
        np.testing.assert_allclose(hat_dir / np.linalg.norm(hat_dir),
                                   [-np.sin(tilt), np.cos(tilt)], atol=1e-12)


def test_chain_matches_fixed_base_pinocchio(subject: Subject, report: Callable) -> None:
    """One-leg chain against a small fixed-base Pinocchio model (upright at zero, axes -y)."""
    chain = standing_chain(subject, legs=1)
    model = pin.Model()
    parent, z = 0, 0.0
    for i, lk in enumerate(chain.links):
        jid = model.addJoint(parent, pin.JointModelRevoluteUnaligned(np.array([0.0, -1.0, 0.0])),
                             pin.SE3(np.eye(3), np.array([0.0, 0.0, z])), f"j{i}")
        model.appendBodyToJoint(jid, pin.Inertia(lk.mass, np.array([0.0, 0.0, lk.a + lk.com[0]]),
                                                 lk.inertia), pin.SE3.Identity())
        parent, z = jid, lk.a
    data = model.createData()
    rng = np.random.default_rng(25)
    err = 0.0
    for _ in range(N):
        q, qd, qdd = rng.normal(size=3), rng.normal(0.0, 3.0, 3), rng.normal(0.0, 30.0, 3)
        want = pin.rnea(model, data, q - [np.pi / 2, 0.0, 0.0], qd, qdd).copy()
        err = max(err, np.abs(inverse_dynamics(chain, q, qd, qdd).tau - want).max())
    report("Lagrange-Euler (D-H) one-leg chain vs fixed-base RNEA", err)
