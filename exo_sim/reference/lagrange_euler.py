r"""Lagrange-Euler matrix form ``tau = D(q) q'' + h(q, q') + c(q)`` from D-H parameters.

Seeds 001 and 004: the leg as a manipulator on a fixed foot, joints ankle -> knee -> hip, links
shank, thigh, HAT. Standard D-H (seed 000 eq. 1): ``T_{i-1,i} = Rz(theta_i) Tz(d_i) Tx(a_i)
Rx(alpha_i)``, revolute ``theta_i = q_i + offset_i``; frame i sits at the distal end of link i
with x_i along it. No Pinocchio; everything follows from exact differentiation of the D-H
products (``dRz/dtheta = Q Rz`` with Q the generator of z rotations):

* ``p_ci = T_0i r_ci``; ``J_v,i[:, j] = dp_ci/dq_j = T_0,j-1 Q T_j-1,i r_ci`` (j <= i),
  ``J_w,i[:, j] = z_j-1``;
* ``D = sum_i m_i J_v,i^T J_v,i + J_w,i^T R_0i I_i R_0i^T J_w,i``;
* ``dD/dq_k`` from the second derivatives of the products (Q inserted twice), so the
  Christoffel symbols ``c_ijk = 1/2 (dD_kj/dq_i + dD_ki/dq_j - dD_ij/dq_k)`` are exact and
  ``h_k = sum_ij c_ijk q'_i q'_j``;
* ``c_k = dP/dq_k`` with ``P = -sum_i m_i g0 . p_ci``.

Base frame of the standing chain: origin at the ankle, x0 forward, y0 up, so z0 = x0 x y0
points to the right (-y of ``world``) and counter-clockwise D-H angles have the DESIGN.md
sense. Mapping (:func:`dh_from_joints`): ``q1 = pi/2 + foot - ankle`` (shank from x0),
``q2 = knee``, ``q3 = -hip``; torques ``ankle = -tau1, knee = tau2, hip = -tau3``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from exo_dynamics.anthropometry import Subject
from exo_sim.reference.chain import G, Vec

Mat = NDArray[np.float64]
_QZ = np.zeros((4, 4))
_QZ[0, 1], _QZ[1, 0] = -1.0, 1.0


def dh_transform(a: float, alpha: float, d: float, theta: float) -> Mat:
    """Homogeneous D-H transform ``T_{i-1,i}`` (seed 000 eq. 1)."""
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    return np.array([
        [ct, -st * ca, st * sa, a * ct],
        [st, ct * ca, -ct * sa, a * st],
        [0.0, sa, ca, d],
        [0.0, 0.0, 0.0, 1.0],
    ])


@dataclass(frozen=True)
class DHLink:
    """One revolute D-H link with its mass properties in its own (distal) frame."""

    a: float
    alpha: float
    d: float
    mass: float
    com: Vec  # (3,) COM in frame i
    inertia: Mat  # (3, 3) about the COM, axes of frame i
    offset: float = 0.0  # theta_i = q_i + offset


@dataclass(frozen=True)
class DHChain:
    """A serial chain of revolute D-H links on a fixed base; ``gravity`` in base axes."""

    links: Sequence[DHLink]
    gravity: Vec  # (3,), e.g. (0, -g, 0) with y0 up

    @property
    def n(self) -> int:
        """Number of joints."""
        return len(self.links)

    def transforms(self, q: ArrayLike) -> list[Mat]:
        """Link transforms ``T_{i-1,i}``, i = 1..n."""
        return [dh_transform(lk.a, lk.alpha, lk.d, qi + lk.offset)
                for lk, qi in zip(self.links, np.asarray(q, dtype=float), strict=True)]

    def frames(self, q: ArrayLike) -> list[Mat]:
        """``T_0i`` for i = 0..n (T_00 = identity)."""
        out = [np.eye(4)]
        for t in self.transforms(q):
            out.append(out[-1] @ t)
        return out


def _product(ts: list[Mat], upto: int, diff: Sequence[int]) -> Mat:
    """``d^k T_0,upto / dq_diff...``: the product with Q inserted before each differentiated
    factor (repeated indices insert Q repeatedly); zero if a joint beyond ``upto`` is hit.
    """
    out = np.eye(4)
    for i in range(upto):
        k = sum(1 for j in diff if j == i)
        factor = ts[i]
        for _ in range(k):
            factor = _QZ @ factor
        out = out @ factor
    if any(j >= upto for j in diff):
        return np.zeros((4, 4))
    return out


def _link_jacobians(chain: DHChain, ts: list[Mat], i: int, diff: Sequence[int] = (),
                    ) -> tuple[Mat, Mat]:
    """(d/dq_diff of) J_v and J_w (each 3 x n) of link i's COM (i is 0-based)."""
    lk = chain.links[i]
    rc = np.append(lk.com, 1.0)
    Jv = np.zeros((3, chain.n))
    Jw = np.zeros((3, chain.n))
    for j in range(i + 1):
        Jv[:, j] = (_product(ts, i + 1, (*diff, j)) @ rc)[:3]
        Jw[:, j] = _product(ts, j, diff)[:3, 2]
    return Jv, Jw


def _rotation(ts: list[Mat], i: int, diff: Sequence[int] = ()) -> Mat:
    return _product(ts, i + 1, diff)[:3, :3]


def mass_matrix(chain: DHChain, q: ArrayLike) -> Mat:
    """``D(q) = sum m J_v^T J_v + J_w^T R I R^T J_w``."""
    ts = chain.transforms(q)
    D = np.zeros((chain.n, chain.n))
    for i, lk in enumerate(chain.links):
        Jv, Jw = _link_jacobians(chain, ts, i)
        R = _rotation(ts, i)
        D += lk.mass * Jv.T @ Jv + Jw.T @ R @ lk.inertia @ R.T @ Jw
    return D


def mass_matrix_derivatives(chain: DHChain, q: ArrayLike) -> NDArray[np.float64]:
    """``dD[k] = dD/dq_k`` (n x n x n), exact (no finite differences)."""
    ts = chain.transforms(q)
    n = chain.n
    dD = np.zeros((n, n, n))
    for i, lk in enumerate(chain.links):
        Jv, Jw = _link_jacobians(chain, ts, i)
        R = _rotation(ts, i)
        for k in range(n):
            dJv, dJw = _link_jacobians(chain, ts, i, (k,))
            dR = _rotation(ts, i, (k,))
            A = lk.mass * dJv.T @ Jv
            B = dJw.T @ R @ lk.inertia @ R.T @ Jw
            dS = dR @ lk.inertia @ R.T  # d(R I R^T) = dS + dS^T
            dD[k] += A + A.T + B + B.T + Jw.T @ (dS + dS.T) @ Jw
    return dD


def christoffel(chain: DHChain, q: ArrayLike) -> NDArray[np.float64]:
    """``c[i, j, k] = 1/2 (dD_kj/dq_i + dD_ki/dq_j - dD_ij/dq_k)``."""
    dD = mass_matrix_derivatives(chain, q)  # dD[k, i, j] = dD_ij / dq_k
    return 0.5 * (np.einsum("ikj->ijk", dD) + np.einsum("jki->ijk", dD)
                  - np.einsum("kij->ijk", dD))


def velocity_terms(chain: DHChain, q: ArrayLike, qd: ArrayLike) -> Vec:
    """Coriolis and centrifugal vector ``h_k = sum_ij c_ijk q'_i q'_j``."""
    qd = np.asarray(qd, dtype=float)
    return np.einsum("ijk,i,j->k", christoffel(chain, q), qd, qd)


def gravity_terms(chain: DHChain, q: ArrayLike) -> Vec:
    """Gravity vector ``c_k = dP/dq_k = -sum_i m_i g0 . J_v,i[:, k]``."""
    ts = chain.transforms(q)
    c = np.zeros(chain.n)
    for i, lk in enumerate(chain.links):
        Jv, _ = _link_jacobians(chain, ts, i)
        c -= lk.mass * chain.gravity @ Jv
    return c


@dataclass(frozen=True)
class LETerms:
    """The Lagrange-Euler terms at one state (seed 001 reports them separately)."""

    D: Mat
    h: Vec
    c: Vec
    tau: Vec  # D qdd + h + c


def inverse_dynamics(chain: DHChain, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike) -> LETerms:
    """D, h, c and ``tau = D q'' + h + c`` (generalized forces on the D-H angles)."""
    D = mass_matrix(chain, q)
    h = velocity_terms(chain, q, qd)
    c = gravity_terms(chain, q)
    return LETerms(D, h, c, D @ np.asarray(qdd, dtype=float) + h + c)


def _planar_link(length: float, mass: float, com_from_distal: float, inertia: float) -> DHLink:
    return DHLink(a=length, alpha=0.0, d=0.0, mass=mass,
                  com=np.array([-com_from_distal, 0.0, 0.0]), inertia=np.eye(3) * inertia)


def standing_chain(subject: Subject, legs: int = 2, hat: bool = True, g: float = G) -> DHChain:
    """Ankle -> knee -> hip chain of ``subject`` on fixed feet (seeds 001/004).

    Link 1 shank (ankle to knee), link 2 thigh (knee to hip), link 3 HAT (hip to shoulder,
    COM ``hat.com`` above the hip). ``legs=2`` doubles shank and thigh (both legs moving
    together, as in sit-to-stand); the feet are the fixed base and carry no mass. ``hat``
    False leaves the HAT massless.
    """
    s = subject.segments
    sh, th, ht = s["shank"], s["thigh"], s["hat"]
    return DHChain(
        links=(
            _planar_link(sh.length, legs * sh.mass, sh.com, legs * sh.inertia),
            _planar_link(th.length, legs * th.mass, th.com, legs * th.inertia),
            _planar_link(ht.length, ht.mass if hat else 0.0, ht.length - ht.com,
                         ht.inertia if hat else 0.0),
        ),
        gravity=np.array([0.0, -g, 0.0]),
    )


def dh_from_joints(ankle: float, knee: float, hip: float, foot: float = 0.0) -> Vec:
    """D-H angles of :func:`standing_chain` from joint angles (rad).

    ``foot`` is the fixed foot's absolute angle (0 flat). Rates and accelerations map with
    :func:`rates_dh_from_joints` (the same map without the constants).
    """
    return np.array([np.pi / 2 + foot - ankle, knee, -hip])


def joints_from_dh(q_dh: ArrayLike, foot: float = 0.0) -> Vec:
    """Inverse of :func:`dh_from_joints`: (ankle, knee, hip)."""
    q1, q2, q3 = np.asarray(q_dh, dtype=float)
    return np.array([np.pi / 2 + foot - q1, q2, -q3])


def joint_torques_from_dh(tau_dh: ArrayLike) -> Vec:
    """(ankle, knee, hip) torques, DESIGN.md signs, from generalized forces on the D-H angles."""
    t1, t2, t3 = np.asarray(tau_dh, dtype=float)
    return np.array([-t1, t2, -t3])


def rates_dh_from_joints(ankle: float, knee: float, hip: float) -> Vec:
    """D-H joint rates (or accelerations) from ankle, knee, hip rates (or accelerations)."""
    return np.array([-ankle, knee, -hip])
