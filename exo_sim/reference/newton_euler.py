r"""Bottom-up Newton-Euler inverse dynamics of one leg with the ground reaction (seed 002).

Sagittal plane, no Pinocchio. For each segment, from the foot up, with ``F_d``/``M_d`` the
force and moment the segment receives at its distal joint (on the foot: the ground reaction
``F_plate`` at the COP ``p_plate`` plus a free moment ``M_plate`` about -y), the proximal joint
force and moment follow from Newton and Euler about the COM (seed 002 eqs. 8, 9 and 14, the
cross products written ``arm x force``):

    F_p = m a_cg - m g_vec - F_d                                             (eq. 8)
    M_p = I alpha - M_d - (p_d - p_cg) x F_d - (p_p - p_cg) x F_p            (eqs. 9, 14)

where ``g_vec = (0, -g)`` and, in the plane, ``dL/dt = I alpha`` (eqs. 10-13 with
w = (0, omega, 0): the gyroscopic terms vanish). The next segment up receives ``-F_p, -M_p``
at its distal joint. Joint torques (DESIGN.md signs): the ankle moment acts on the foot,
``ankle = M_p(foot)``; the knee moment on the shank is ``-knee``; the hip moment on the thigh
is ``hip``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from exo_dynamics.anthropometry import Subject
from exo_sim.reference.chain import Body, G, Vec, cross2, leg_bodies, n, rot, u

SEGMENTS = ("foot", "shank", "thigh")  # bottom-up order


@dataclass(frozen=True)
class SegmentState:
    """Planar kinematics of one segment in ``world`` (x, z)."""

    angle: float  # absolute angle about -y (rad)
    omega: float  # rad/s
    alpha: float  # rad/s^2
    com: Vec  # COM position (m)
    com_acc: Vec  # COM acceleration (m/s^2)
    proximal: Vec  # proximal joint centre (hip for the thigh, knee, ankle)
    distal: Vec  # distal joint centre (knee, ankle); the ankle again for the foot


@dataclass(frozen=True)
class JointLoads:
    """Result of the bottom-up pass: torques (DESIGN.md signs) and joint reaction forces."""

    hip: float
    knee: float
    ankle: float
    forces: dict[str, Vec]  # joint name -> force (x, z) on the segment below it, from above

    @property
    def torques(self) -> Vec:
        """(hip, knee, ankle) in N m."""
        return np.array([self.hip, self.knee, self.ankle])


def leg_kinematics(bodies: dict[str, Body], q: ArrayLike, v: ArrayLike, a: ArrayLike,
                   ) -> dict[str, SegmentState]:
    """Segment states of one leg from the floating model's coordinates.

    ``q``, ``v``, ``a``: (pelvis_x, pelvis_z, pelvis_tilt, hip, knee, ankle) and derivatives;
    the hip joint centre is (pelvis_x, pelvis_z). Own planar kinematics: a point ``r u(b)``
    on a segment moving with angle b has acceleration ``r (n(b) b'' - u(b) b'^2)``.
    """
    q, v, a = (np.asarray(x, dtype=float) for x in (q, v, a))
    ang = np.array([q[2] + q[3], q[2] + q[3] - q[4], q[2] + q[3] - q[4] + q[5]])
    om = np.array([v[2] + v[3], v[2] + v[3] - v[4], v[2] + v[3] - v[4] + v[5]])
    al = np.array([a[2] + a[3], a[2] + a[3] - a[4], a[2] + a[3] - a[4] + a[5]])
    joint_pos, joint_acc = q[:2].copy(), a[:2].copy()
    out: dict[str, SegmentState] = {}
    for i, name in enumerate(("thigh", "shank", "foot")):
        body = bodies[name]
        b, w, dw = ang[i], om[i], al[i]

        def point(r: float, off: float, b: float = b, w: float = w, dw: float = dw,
                  ) -> tuple[Vec, Vec]:
            return r * u(b + off), r * (n(b + off) * dw - u(b + off) * w**2)

        cp, ca = point(body.com, body.com_angle)
        dp, da = point(body.length, 0.0)
        out[name] = SegmentState(b, w, dw, joint_pos + cp, joint_acc + ca, joint_pos.copy(),
                                 joint_pos + dp)
        joint_pos, joint_acc = joint_pos + dp, joint_acc + da
    return out


def bottom_up(bodies: dict[str, Body], states: dict[str, SegmentState], grf: ArrayLike,
              cop: ArrayLike, free_moment: float = 0.0, g: float = G) -> JointLoads:
    """Ankle, knee, hip moments walking up from the ground reaction (module equations).

    ``grf``: (Fx, Fz) force of the ground on the foot (N); ``cop``: its point of application
    (x, z) in ``world``; ``free_moment``: extra couple about -y (N m; 0 for a COP-defined load).
    """
    F_d = np.asarray(grf, dtype=float)
    p_d = np.asarray(cop, dtype=float)
    M_d = float(free_moment)
    gvec = np.array([0.0, -g])
    moments: dict[str, float] = {}
    forces: dict[str, Vec] = {}
    for seg, joint in zip(SEGMENTS, ("ankle", "knee", "hip"), strict=True):
        body, st = bodies[seg], states[seg]
        F_p = body.mass * st.com_acc - body.mass * gvec - F_d  # eq. 8
        M_p = (body.inertia * st.alpha - M_d - cross2(p_d - st.com, F_d)
               - cross2(st.proximal - st.com, F_p))  # eq. 14
        moments[joint], forces[joint] = M_p, F_p
        F_d, M_d, p_d = -F_p, -M_p, st.proximal  # reaction on the segment above
    return JointLoads(hip=moments["hip"], knee=-moments["knee"], ankle=moments["ankle"],
                      forces=forces)


def leg_torques(subject: Subject | dict[str, Body], q: ArrayLike, v: ArrayLike, a: ArrayLike,
                grf: ArrayLike = (0.0, 0.0), cop: ArrayLike | None = None,
                free_moment: float = 0.0, g: float = G) -> Vec:
    """Hip, knee, ankle torques of one leg: :func:`leg_kinematics` then :func:`bottom_up`.

    ``q``, ``v``, ``a`` as in :func:`leg_kinematics`; ``cop`` defaults to the ankle.
    """
    bodies = leg_bodies(subject) if isinstance(subject, Subject) else subject
    states = leg_kinematics(bodies, q, v, a)
    if cop is None:
        cop = states["foot"].proximal
    return bottom_up(bodies, states, grf, cop, free_moment, g).torques


def foot_point(subject: Subject, q: ArrayLike, local: ArrayLike) -> Vec:
    """World (x, z) of a point given in the foot frame (e.g. heel, toe) for one leg's ``q``."""
    q = np.asarray(q, dtype=float)
    bodies = leg_bodies(subject)
    thigh, shank = q[2] + q[3], q[2] + q[3] - q[4]
    ankle = q[:2] + bodies["thigh"].length * u(thigh) + bodies["shank"].length * u(shank)
    return ankle + rot(shank + q[5]) @ np.asarray(local, dtype=float)
