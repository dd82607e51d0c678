"""Closed-form Lagrange equations of the swing leg and of seed 000's three-link plant model.

Method and sources: ``docs/methods.md`` (Closed-form Lagrange equations (reference formulation)).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from exo_dynamics.anthropometry import Subject
from exo_sim.reference.chain import (
    Body,
    G,
    ReferenceModelError,
    Vec,
    joint_torques_from_segment_forces,
    leg_bodies,
    lump,
    segment_angles,
    u,
)

SEED000_DH_LENGTHS = (0.885, 0.505, 0.38)  # m: stance rod, swing thigh, swing shank (Table 1)
FootMode = Literal["link", "lumped", "none"]


@dataclass(frozen=True)
class SwingLeg:
    """Thigh, shank (possibly carrying the lumped foot) and optionally the foot as a link."""

    thigh: Body
    shank: Body
    foot: Body | None = None

    @classmethod
    def from_subject(cls, subject: Subject, foot: FootMode = "link", ankle: float = 0.0,
                     ) -> SwingLeg:
        """Swing leg of ``subject``; ``foot``: third link, lumped at ``ankle`` (rad), or none."""
        b = leg_bodies(subject)
        if foot == "link":
            return cls(b["thigh"], b["shank"], b["foot"])
        if foot == "lumped":
            return cls(b["thigh"], lump(b["shank"], b["foot"], ankle))
        if foot == "none":
            return cls(b["thigh"], b["shank"])
        raise ReferenceModelError(f"foot must be 'link', 'lumped' or 'none', got {foot!r}")


def swing_leg_dynamics(
    leg: SwingLeg, phi: ArrayLike, phid: ArrayLike, phidd: ArrayLike,
    hip_acc: ArrayLike = (0.0, 0.0), g: float = G,
) -> Vec:
    """Generalized forces on the absolute segment angles (module formulas M, h, G).

    ``phi``, ``phid``, ``phidd``: thigh, shank[, foot] angles and derivatives (2 or 3 values,
    3 exactly when ``leg.foot`` is a link); ``hip_acc``: (x, z) hip acceleration (m/s^2).
    """
    nlinks = 3 if leg.foot is not None else 2
    p, pd, pdd = (np.asarray(x, dtype=float) for x in (phi, phid, phidd))
    if p.shape != (nlinks,) or pd.shape != (nlinks,) or pdd.shape != (nlinks,):
        raise ReferenceModelError(f"this swing leg needs {nlinks} segment angles")
    th, sh = leg.thigh, leg.shank
    ft = leg.foot if leg.foot is not None else Body(0.0, 0.0, 0.0)
    m1, c1, I1, L1 = th.mass, th.com, th.inertia, th.length
    m2, c2, I2, L2 = sh.mass, sh.com, sh.inertia, sh.length
    m3, c3, I3 = ft.mass, ft.com, ft.inertia
    f1, f2 = p[0], p[1]
    f3 = p[2] if nlinks == 3 else 0.0
    A1, A2, A3 = f1 + th.com_angle, f2 + sh.com_angle, f3 + ft.com_angle
    w1d, w2d = pd[0], pd[1]
    w3d = pd[2] if nlinks == 3 else 0.0
    acc = np.asarray(hip_acc, dtype=float)
    gx, gz = float(acc[0]), float(acc[1]) + g  # gamma = H'' + (0, g)

    def w(a: float) -> float:
        return gx * np.cos(a) + gz * np.sin(a)

    M11 = I1 + m1 * c1**2 + (m2 + m3) * L1**2
    M22 = I2 + m2 * c2**2 + m3 * L2**2
    M33 = I3 + m3 * c3**2
    M12 = m2 * L1 * c2 * np.cos(f1 - A2) + m3 * L1 * L2 * np.cos(f1 - f2)
    M13 = m3 * L1 * c3 * np.cos(f1 - A3)
    M23 = m3 * L2 * c3 * np.cos(f2 - A3)
    h1 = ((m2 * L1 * c2 * np.sin(f1 - A2) + m3 * L1 * L2 * np.sin(f1 - f2)) * w2d**2
          + m3 * L1 * c3 * np.sin(f1 - A3) * w3d**2)
    h2 = ((m2 * L1 * c2 * np.sin(A2 - f1) + m3 * L1 * L2 * np.sin(f2 - f1)) * w1d**2
          + m3 * L2 * c3 * np.sin(f2 - A3) * w3d**2)
    h3 = m3 * c3 * (L1 * np.sin(A3 - f1) * w1d**2 + L2 * np.sin(A3 - f2) * w2d**2)
    G1 = m1 * c1 * w(A1) + (m2 + m3) * L1 * w(f1)
    G2 = m2 * c2 * w(A2) + m3 * L2 * w(f2)
    G3 = m3 * c3 * w(A3)
    M = np.array([[M11, M12, M13], [M12, M22, M23], [M13, M23, M33]])
    Q = M[:nlinks, :nlinks] @ pdd + np.array([h1, h2, h3])[:nlinks] + np.array(
        [G1, G2, G3])[:nlinks]
    return Q


def swing_leg_torques(leg: SwingLeg, q: ArrayLike, v: ArrayLike, a: ArrayLike, g: float = G,
                      ) -> Vec:
    """Hip, knee[, ankle] torques (DESIGN.md signs) of a leg with no ground contact.

    ``q``, ``v``, ``a``: (pelvis_x, pelvis_z, pelvis_tilt, hip, knee, ankle) and derivatives,
    as in the floating model (the hip joint centre is the pelvis origin). With the foot lumped
    or dropped the ankle entries are ignored and two torques are returned.
    """
    q, v, a = (np.asarray(x, dtype=float) for x in (q, v, a))
    nlinks = 3 if leg.foot is not None else 2
    phi = segment_angles(*q[2:6])[:nlinks]
    phid = segment_angles(*v[2:6])[:nlinks]
    phidd = segment_angles(*a[2:6])[:nlinks]
    Q = swing_leg_dynamics(leg, phi, phid, phidd, a[:2], g)
    if nlinks == 2:
        return joint_torques_from_segment_forces(Q[0], Q[1], 0.0)[:2]
    return joint_torques_from_segment_forces(Q[0], Q[1], Q[2])


def _scaled(body: Body, factor: float) -> Body:
    return replace(body, length=body.length * factor, com=body.com * factor,
                   inertia=body.inertia * factor**2)


@dataclass(frozen=True)
class PlantModel:
    """Seed 000's plant: stance rod (ankle -> hip), swing thigh, swing shank.

    ``stance.com`` is p1 measured from the ankle toward the hip (``com_angle`` d1 offsets it
    from that line, same sense as the angles); ``stance.length`` is l1. Thigh and shank as in
    :class:`~exo_sim.reference.chain.Body` (p2, l2 and p3, l3).
    """

    stance: Body
    thigh: Body
    shank: Body

    @classmethod
    def from_subject(cls, subject: Subject, lengths: tuple[float, float, float] | None = None,
                     lump_foot: bool = True, ankle: float = 0.0) -> PlantModel:
        """Plant of ``subject``: rod = stance thigh + shank locked straight (its foot is fixed).

        ``lengths`` (l1, l2, l3), e.g. :data:`SEED000_DH_LENGTHS`, rescale the segments (COM
        with the length, inertia with its square, masses kept); the rod's thigh and shank are
        scaled by ``l1 / (l2 + l3)``. ``lump_foot`` lumps the swing foot into the swing shank
        at ``ankle`` (rad).
        """
        b = leg_bodies(subject)
        th, sh = b["thigh"], b["shank"]
        if lengths is not None:
            l1, l2, l3 = lengths
            k = l1 / (l2 + l3)
            rod_th, rod_sh = _scaled(th, l2 / th.length * k), _scaled(sh, l3 / sh.length * k)
            th, sh = _scaled(th, l2 / th.length), _scaled(sh, l3 / sh.length)
        else:
            rod_th, rod_sh = th, sh
        straight = lump(rod_th, rod_sh, 0.0)  # frame at the hip, pointing down
        l1 = rod_th.length + rod_sh.length
        cx, cz = straight.com_vec + np.array([0.0, l1])  # COM from the ankle, leg upright
        stance = Body(straight.mass, float(np.hypot(cx, cz)), straight.inertia, l1,
                      float(np.arctan2(-cx, cz)))
        swing_shank = lump(sh, b["foot"], ankle) if lump_foot else sh
        return cls(stance, th, swing_shank)


def plant_dynamics(plant: PlantModel, theta: ArrayLike, thetad: ArrayLike, thetadd: ArrayLike,
                   g: float = G) -> Vec:
    """Generalized forces Q1..Q3 on the plant's absolute angles (module formulas)."""
    t1, t2, t3 = np.asarray(theta, dtype=float)
    w1, w2, w3 = np.asarray(thetad, dtype=float)
    st, th, sh = plant.stance, plant.thigh, plant.shank
    m1, p1, I1, l1 = st.mass, st.com, st.inertia, st.length
    m2, p2, I2, l2 = th.mass, th.com, th.inertia, th.length
    m3, p3, I3 = sh.mass, sh.com, sh.inertia
    A1, A2, A3 = t1 + st.com_angle, t2 + th.com_angle, t3 + sh.com_angle
    M11 = I1 + m1 * p1**2 + (m2 + m3) * l1**2
    M12 = -(m2 * l1 * p2 * np.cos(t1 - A2) + m3 * l1 * l2 * np.cos(t1 - t2))
    M13 = -m3 * l1 * p3 * np.cos(t1 - A3)
    M22 = I2 + m2 * p2**2 + m3 * l2**2
    M23 = m3 * l2 * p3 * np.cos(t2 - A3)
    M33 = I3 + m3 * p3**2
    h1 = (-(m2 * l1 * p2 * np.sin(t1 - A2) + m3 * l1 * l2 * np.sin(t1 - t2)) * w2**2
          - m3 * l1 * p3 * np.sin(t1 - A3) * w3**2)
    h2 = (-(m2 * l1 * p2 * np.sin(A2 - t1) + m3 * l1 * l2 * np.sin(t2 - t1)) * w1**2
          + m3 * l2 * p3 * np.sin(t2 - A3) * w3**2)
    h3 = -m3 * l1 * p3 * np.sin(A3 - t1) * w1**2 + m3 * l2 * p3 * np.sin(A3 - t2) * w2**2
    G1 = -g * (m1 * p1 * np.sin(A1) + (m2 + m3) * l1 * np.sin(t1))
    G2 = g * (m2 * p2 * np.sin(A2) + m3 * l2 * np.sin(t2))
    G3 = g * m3 * p3 * np.sin(A3)
    M = np.array([[M11, M12, M13], [M12, M22, M23], [M13, M23, M33]])
    return M @ np.asarray(thetadd, dtype=float) + np.array([h1, h2, h3]) + np.array([G1, G2, G3])


def plant_torques(plant: PlantModel, theta: ArrayLike, thetad: ArrayLike, thetadd: ArrayLike,
                  g: float = G) -> Vec:
    """Stance ankle (dorsiflexor +), swing hip (flexor +), swing knee (flexor +) torques."""
    Q1, Q2, Q3 = plant_dynamics(plant, theta, thetad, thetadd, g)
    return np.array([-(Q1 + Q2 + Q3), Q2 + Q3, -Q3])


def plant_torques_seed_eq9(plant: PlantModel, theta: ArrayLike, thetadd: ArrayLike,
                           g: float = G, as_printed: bool = True) -> Vec:
    """Seed 000's eq. 9, literally: ``(M_h, M_k)`` on the paper's absolute angles.

        M_k = m3 p3^2 theta3'' - m3 g p3 sin theta3
        M_h = (m2 p2^2 + m2 l2^2) theta2'' - (m2 p2 + m3 l2) g sin theta2

    Compared with :func:`plant_dynamics` it drops: the inertias I2, I3 about the COMs; every
    coupling between segments (M12, M13, M23 and all velocity terms h, so the hip's motion on
    the stance rod has no effect); the knee torque's share of the hip equation (the paper
    takes M_h = Q2 although the hip carries Q2 + Q3); and it uses m2 l2^2 (from its eq. 7)
    where the shank's mass m3 l2^2 belongs. The gravity terms carry a minus sign that
    contradicts its own eqs. 7-8 (``E_p = m g p (1 - cos theta)`` gives ``+ m g p sin theta``);
    ``as_printed=False`` flips it, i.e. the exact Euler-Lagrange form of eq. 8. Only ``p``,
    ``l2``, masses of the plant are used; the shank's COM offset is ignored.
    """
    _, t2, t3 = np.asarray(theta, dtype=float)
    _, a2, a3 = np.asarray(thetadd, dtype=float)
    m2, p2, l2 = plant.thigh.mass, plant.thigh.com, plant.thigh.length
    m3, p3 = plant.shank.mass, plant.shank.com
    sign = -1.0 if as_printed else 1.0
    M_k = m3 * p3**2 * a3 + sign * m3 * g * p3 * np.sin(t3)
    M_h = (m2 * p2**2 + m2 * l2**2) * a2 + sign * (m2 * p2 + m3 * l2) * g * np.sin(t2)
    return np.array([M_h, M_k])


def plant_angles(tilt: float, hip_stance: float, hip_swing: float, knee_swing: float) -> Vec:
    """Plant angles theta1..3 from the floating model's coordinates (stance knee straight).

    theta1 = tilt + hip_stance (the straight stance leg's absolute angle), theta2 = tilt +
    hip_swing, theta3 = theta2 - knee_swing. Linear: apply to rates and accelerations too.
    """
    t1 = tilt + hip_stance
    t2 = tilt + hip_swing
    return np.array([t1, t2, t2 - knee_swing])


def plant_to_dh(theta: ArrayLike) -> Vec:
    """Seed 000 D-H joint angles (x0 forward, y0 up at the stance ankle; counter-clockwise).

    Link 1 points from the ankle to the hip at ``theta1 + pi/2`` from x0; link 2 (hip to knee)
    at ``theta2 - pi/2``; link 3 (knee to swing ankle) at ``theta3 - pi/2``; D-H angles are
    relative: ``(theta1 + pi/2, theta2 - theta1 - pi, theta3 - theta2)`` (not wrapped).
    """
    t1, t2, t3 = np.asarray(theta, dtype=float)
    return np.array([t1 + np.pi / 2, t2 - t1 - np.pi, t3 - t2])


def dh_to_plant(q_dh: ArrayLike) -> Vec:
    """Inverse of :func:`plant_to_dh`."""
    d1, d2, d3 = np.asarray(q_dh, dtype=float)
    t1 = d1 - np.pi / 2
    t2 = d2 + t1 + np.pi
    return np.array([t1, t2, d3 + t2])


def plant_points(plant: PlantModel, theta: ArrayLike) -> dict[str, Vec]:
    """World (x, z) of hip, knee and swing ankle, the stance ankle at the origin."""
    t1, t2, t3 = np.asarray(theta, dtype=float)
    hip = plant.stance.length * u(t1 + np.pi)
    knee = hip + plant.thigh.length * u(t2)
    return {"hip": hip, "knee": knee, "ankle": knee + plant.shank.length * u(t3)}
