"""Planar segment parameters and kinematics shared by the reference formulations (no Pinocchio).

Conventions (DESIGN.md): the sagittal plane is world (x, z), x forward, z up. A segment's
absolute angle ``phi`` is a rotation about the right-pointing axis (-y), counter-clockwise
when seen from the right with x to the right. With every angle zero thigh and shank hang
straight down, so a point at distance ``r`` down a segment lies at ``r * u(phi)`` from its
proximal joint, ``u(phi) = (sin phi, -cos phi)``. Segment angles from the coordinates:
``thigh = pelvis_tilt + hip``, ``shank = thigh - knee``, ``foot = shank + ankle``.
Moments in the plane are scalars about -y: ``cross2(r, f) = r_x f_z - r_z f_x``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from exo_core import names
from exo_core.errors import ExoError
from exo_dynamics.anthropometry import Subject

G = names.GRAVITY  # m/s^2, Pinocchio's default gravity magnitude
Vec = NDArray[np.float64]


class ReferenceModelError(ExoError, ValueError):
    """Raised for inconsistent inputs to the reference formulations."""


def u(phi: float) -> Vec:
    """Unit vector down a segment at absolute angle ``phi``: (sin phi, -cos phi)."""
    return np.array([math.sin(phi), -math.cos(phi)])


def n(phi: float) -> Vec:
    """Derivative of :func:`u` with respect to ``phi``: (cos phi, sin phi)."""
    return np.array([math.cos(phi), math.sin(phi)])


def rot(phi: float) -> NDArray[np.float64]:
    """2x2 rotation of (x, z) vectors by ``phi`` about -y."""
    c, s = np.cos(phi), np.sin(phi)
    return np.array([[c, -s], [s, c]])


def cross2(r: ArrayLike, f: ArrayLike) -> float:
    """Planar moment about -y of force ``f`` applied at arm ``r`` (both (x, z))."""
    ra, fa = np.asarray(r, dtype=float), np.asarray(f, dtype=float)
    return float(ra[0] * fa[1] - ra[1] * fa[0])


@dataclass(frozen=True)
class Body:
    """A planar rigid segment in its own frame (the world frame when its angle is zero).

    The COM lies ``com`` metres from the proximal joint in direction ``u(com_angle)`` of the
    segment frame (``com_angle`` 0: on the segment's downward axis); the distal joint lies
    ``length`` metres down the axis. ``inertia`` is about the COM (kg m^2, sagittal axis).
    """

    mass: float
    com: float
    inertia: float
    length: float = 0.0
    com_angle: float = 0.0

    @property
    def com_vec(self) -> Vec:
        """COM position in the segment frame, (x, z) from the proximal joint."""
        return self.com * u(self.com_angle)


def body_from_vec(mass: float, com_vec: ArrayLike, inertia: float, length: float = 0.0) -> Body:
    """A :class:`Body` whose COM is at ``com_vec`` = (x, z) in the segment frame."""
    x, z = np.asarray(com_vec, dtype=float)
    return Body(mass, float(np.hypot(x, z)), inertia, length, float(np.arctan2(x, -z)))


def leg_bodies(subject: Subject) -> dict[str, Body]:
    """Thigh, shank and foot of ``subject`` exactly as :mod:`exo_dynamics.urdf` places them.

    Thigh and shank: COM on the axis, ``com`` below the proximal joint. Foot: frame at the
    ankle, COM at ``com / length`` of the way from the ankle to the toe point
    (``toe_x``, ``sole_z``), as in the generated URDF.
    """
    s = subject.segments
    th, sh, ft = s["thigh"], s["shank"], s["foot"]
    toe = np.array([subject.foot.toe_x, subject.foot.sole_z])
    return {
        "thigh": Body(th.mass, th.com, th.inertia, th.length),
        "shank": Body(sh.mass, sh.com, sh.inertia, sh.length),
        "foot": body_from_vec(ft.mass, ft.com * toe / np.linalg.norm(toe), ft.inertia),
    }


def lump(proximal: Body, distal: Body, angle: float) -> Body:
    """Rigidly join ``distal`` to the end of ``proximal`` at relative angle ``angle``.

    ``angle`` is the distal segment's angle minus the proximal one's (for shank + foot: the
    ankle angle). The result keeps the proximal frame and length.
    """
    m = proximal.mass + distal.mass
    c1 = proximal.com_vec
    c2 = np.array([0.0, -proximal.length]) + rot(angle) @ distal.com_vec
    c = (proximal.mass * c1 + distal.mass * c2) / m
    inertia = (proximal.inertia + distal.inertia + proximal.mass * np.sum((c1 - c) ** 2)
               + distal.mass * np.sum((c2 - c) ** 2))
    return body_from_vec(m, c, float(inertia), proximal.length)


def segment_angles(tilt: float, hip: float, knee: float, ankle: float) -> Vec:
    """Absolute thigh, shank, foot angles from pelvis tilt and joint angles.

    Linear, so the same map turns joint rates/accelerations into segment ones.
    """
    thigh = tilt + hip
    shank = thigh - knee
    return np.array([thigh, shank, shank + ankle])


def joint_torques_from_segment_forces(q_thigh: float, q_shank: float, q_foot: float) -> Vec:
    """Hip, knee, ankle torques from generalized forces on the absolute angles.

    Virtual work: ``tau_h d(hip) + tau_k d(knee) + tau_a d(ankle)`` with
    ``hip = thigh - tilt``, ``knee = thigh - shank``, ``ankle = foot - shank`` gives
    ``Q_thigh = tau_h + tau_k``, ``Q_shank = -tau_k - tau_a``, ``Q_foot = tau_a``.
    """
    ankle = q_foot
    knee = -q_shank - q_foot
    return np.array([q_thigh + q_shank + q_foot, knee, ankle])
