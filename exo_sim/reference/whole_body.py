r"""Whole-body planar Newton-Euler of the floating biped (HAT and two legs), no Pinocchio.

The independent oracle of the synthetic trials: their ground loads and joint torques come
from here, not from the RNEA the estimator runs. Notation of
:mod:`exo_sim.reference.chain` (world x, z; moments about -y). The HAT hangs on the
pelvis frame, its COM ``com`` above the hip midpoint ``P = (pelvis_x, pelvis_z)`` along the
pelvis axis (``u(tilt + pi)``); each leg is :mod:`exo_sim.reference.newton_euler`'s
thigh-shank-foot chain from ``P``.

* Ground wrench that balances the whole body (sum over every segment i, ``g_vec = (0, -g)``):
  ``F = sum m_i (a_i - g_vec)``, ``M = sum cross2(c_i, m_i (a_i - g_vec)) + I_i alpha_i``
  about the world origin.
* Generalized forces: each leg bottom-up from its foot load gives the hip force ``F_h`` and
  moment ``M_h`` the thigh receives from the pelvis; the pelvis' residual force and moment
  (at ``P``, what the pelvis_x, pelvis_z and pelvis_tilt coordinates would have to supply)
  follow from the HAT's Newton and Euler equations:
  ``R = m (a_c - g_vec) + sum F_h - F_e`` and
  ``M_R = I alpha + sum [M_h + cross2(P - c, F_h)] - M_e - cross2(p_e - c, F_e)
  - cross2(P - c, R)`` with ``F_e`` at ``p_e`` (couple ``M_e``) an external load on the pelvis
  (a seat).
* Optional trunk (:class:`~exo_dynamics.anthropometry.Trunk`): the HAT above is then the
  pelvis alone, and a torso hangs on it at the lumbar joint ``L = P + R(tilt) l`` at angle
  ``tilt + lumbar`` (``q`` has a tenth entry, ``lumbar``). The torso's own Newton-Euler gives
  the force ``F_L = m_t (a_t - g_vec)`` and the lumbar torque
  ``tau_L = I_t alpha_t + cross2(c_t - L, F_L)`` the pelvis applies to it; the pelvis receives
  their opposite, entered in its equations like a hip's.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from exo_dynamics.anthropometry import Subject
from exo_sim.reference.chain import Body, G, Vec, body_from_vec, cross2, leg_bodies, n, u
from exo_sim.reference.newton_euler import bottom_up, leg_kinematics

LEG_COORDINATES = {"foot_r": [0, 1, 2, 3, 4, 5], "foot_l": [0, 1, 2, 6, 7, 8]}
"""Foot -> indices in ``COORDINATES`` of (pelvis_x, pelvis_z, pelvis_tilt, hip, knee, ankle)."""


@dataclass(frozen=True)
class PlanarLoad:
    """A sagittal load: ``force`` (Fx, Fz) at ``point`` (x, z), plus a couple about -y."""

    force: Vec
    point: Vec
    couple: float = 0.0


@dataclass(frozen=True)
class WholeBody:
    """Segment parameters of the floating biped (HAT, and each leg's thigh, shank, foot).

    With ``torso`` (and ``lumbar``, the joint's (x, z) in the pelvis frame) ``hat`` is the
    pelvis alone.
    """

    hat: Body
    leg: dict[str, Body]
    torso: Body | None = None
    lumbar: Vec | None = None

    @classmethod
    def from_subject(cls, subject: Subject) -> WholeBody:
        """The bodies exactly as :mod:`exo_dynamics.urdf` places them."""
        tr = subject.trunk
        if tr is not None:
            p, t = tr.pelvis, tr.torso
            return cls(body_from_vec(p.mass, p.com, p.inertia), leg_bodies(subject),
                       body_from_vec(t.mass, t.com, t.inertia), np.asarray(tr.lumbar, float))
        h = subject.segments["hat"]
        return cls(Body(h.mass, h.com, h.inertia, 0.0, np.pi), leg_bodies(subject))


def _hat_state(body: Body, q: Vec, v: Vec, a: Vec) -> tuple[Vec, Vec, float]:
    """HAT COM position and acceleration, angular acceleration (``q``: all 9 coordinates)."""
    b, w, dw = q[2], v[2], a[2]
    off = b + body.com_angle
    com = q[:2] + body.com * u(off)
    acc = a[:2] + body.com * (n(off) * dw - u(off) * w**2)
    return com, acc, float(dw)


def _point(d: float, angle: float, w: float, dw: float) -> tuple[Vec, Vec]:
    """Offset ``d u(angle)`` on a frame turning at ``w``, ``dw``: position and acceleration."""
    return d * u(angle), d * (n(angle) * dw - u(angle) * w**2)


def _torso_state(wb: WholeBody, q: Vec, v: Vec, a: Vec) -> tuple[Vec, Vec, Vec, float]:
    """Lumbar joint position, torso COM position and acceleration, angular acceleration."""
    if wb.torso is None or wb.lumbar is None:
        raise ValueError("the body has no torso")
    if q.size != 10:
        raise ValueError("a model with a torso takes 10 coordinates (COORDINATES + lumbar)")
    b, w, dw = q[2], v[2], a[2]
    d_l = float(np.hypot(*wb.lumbar))
    ang_l = float(np.arctan2(wb.lumbar[0], -wb.lumbar[1]))
    pl, al = _point(d_l, b + ang_l, w, dw)
    phi, wt, dwt = b + q[9], w + v[9], dw + a[9]
    pc, ac = _point(wb.torso.com, phi + wb.torso.com_angle, wt, dwt)
    lumbar = q[:2] + pl
    return lumbar, lumbar + pc, a[:2] + al + ac, float(dwt)


def balancing_wrench(wb: WholeBody, q: ArrayLike, v: ArrayLike, a: ArrayLike,
                     external: PlanarLoad | None = None, g: float = G) -> Vec:
    """Ground (Fx, Fz, M about -y at the world origin) that, with ``external`` on the
    pelvis, makes the whole body's Newton and Euler equations hold (``COORDINATES`` order).
    """
    q, v, a = (np.asarray(x, dtype=float) for x in (q, v, a))
    gvec = np.array([0.0, -g])
    com, acc, alpha = _hat_state(wb.hat, q, v, a)
    f = wb.hat.mass * (acc - gvec)
    force, moment = f.copy(), cross2(com, f) + wb.hat.inertia * alpha
    if wb.torso is not None:
        _, ct, at, alt = _torso_state(wb, q, v, a)
        f = wb.torso.mass * (at - gvec)
        force += f
        moment += cross2(ct, f) + wb.torso.inertia * alt
    for sel in LEG_COORDINATES.values():
        states = leg_kinematics(wb.leg, q[sel], v[sel], a[sel])
        for seg, st in states.items():
            body = wb.leg[seg]
            f = body.mass * (st.com_acc - gvec)
            force += f
            moment += cross2(st.com, f) + body.inertia * st.alpha
    if external is not None:
        force -= external.force
        moment -= cross2(external.point, external.force) + external.couple
    return np.array([force[0], force[1], moment])


def generalized_forces(wb: WholeBody, q: ArrayLike, v: ArrayLike, a: ArrayLike,
                       feet: Mapping[str, PlanarLoad], pelvis: PlanarLoad | None = None,
                       g: float = G) -> Vec:
    """Generalized forces in ``COORDINATES`` order (pelvis residuals first, then joint
    torques with DESIGN.md signs; then the lumbar torque with a torso) for loads ``feet``
    (foot name -> load) and ``pelvis``.
    """
    q, v, a = (np.asarray(x, dtype=float) for x in (q, v, a))
    gvec = np.array([0.0, -g])
    tau = np.zeros(9 if wb.torso is None else 10)
    hip_force, hip_moment = np.zeros(2), 0.0
    P = q[:2]
    com, acc, alpha = _hat_state(wb.hat, q, v, a)
    for foot, sel in LEG_COORDINATES.items():
        states = leg_kinematics(wb.leg, q[sel], v[sel], a[sel])
        load = feet.get(foot)
        if load is None:
            res = bottom_up(wb.leg, states, (0.0, 0.0), states["foot"].proximal, 0.0, g)
        else:
            res = bottom_up(wb.leg, states, load.force, load.point, load.couple, g)
        tau[sel[3:]] = res.torques
        hip_force += res.forces["hip"]
        hip_moment += res.hip + cross2(P - com, res.forces["hip"])
    if wb.torso is not None:
        lum, ct, at, alt = _torso_state(wb, q, v, a)
        f_l = wb.torso.mass * (at - gvec)
        tau[9] = wb.torso.inertia * alt + cross2(ct - lum, f_l)
        hip_force += f_l
        hip_moment += tau[9] + cross2(lum - com, f_l)
    R = wb.hat.mass * (acc - gvec) + hip_force
    M = wb.hat.inertia * alpha + hip_moment
    if pelvis is not None:
        R -= pelvis.force
        M -= pelvis.couple + cross2(np.asarray(pelvis.point) - com, pelvis.force)
    M -= cross2(P - com, R)
    tau[:2], tau[2] = R, M
    return tau
