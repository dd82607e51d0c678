"""Synthetic sit-to-stand with exact torques: seed 004's ankle-knee-hip chain, feet fixed.

The planar biped (both legs moving together, so it is seed 004's three-DoF chain with the
legs' masses doubled) rises from a seat. Absolute segment angles (DESIGN.md signs: shank =
-ankle with the foot flat, thigh = shank + knee, trunk = pelvis_tilt) follow minimum-jerk
pieces; the pelvis position follows from the fixed ankles, so q, qd, qdd are analytic.

* Phase I (flexion momentum, Schenkman M et al., Phys Ther 70:638-648, 1990): the trunk
  leans forward while seated; the seat's vertical reaction, applied under the hip joints,
  falls from its seated value to zero at seat-off by a smoothstep.
* Seat-off; II (momentum transfer) and III (extension to standing): knees and hips extend,
  the shanks first rotate further forward then back to vertical.

Ground loads: whatever the floating-base rows of the equations of motion require after the
seat load, split equally between the feet. Loads and joint torques come from the whole-body
Newton-Euler of :mod:`exo_sim.reference.whole_body`, not from the RNEA the estimator
runs (base residuals vanish to round-off). True phase times follow seed 004's centre-of-mass
definitions (see :mod:`exo_sensors.sit_to_stand`): start of motion, peak forward COM
velocity, peak upward COM velocity, end of motion.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from exo_core import names
from exo_dynamics.model import Biped
from exo_sim.profiles import min_jerk
from exo_sim.reference.whole_body import PlanarLoad, balancing_wrench, generalized_forces
from exo_sim.walk import whole_body

G = names.GRAVITY
Arr = NDArray[np.float64]


@dataclass(frozen=True)
class StsProfile:
    """Timing (s) and postures (deg) of the synthetic rise.

    Seated: shank ``shank0`` (negative: knee ahead of the ankle), thigh ``thigh0`` from
    vertical (90 = horizontal), trunk ``trunk0``; the trunk leans to ``lean`` by
    ``start + lean_time``; seat-off at ``seat_off``; the shank reaches ``shank_max`` then
    vertical; everything is upright at ``stand``.
    """

    start: float = 1.0
    lean_time: float = 0.8
    seat_off: float = 1.7
    stand: float = 3.0
    duration: float = 4.5
    shank0: float = -25.0
    shank_max: float = -30.0
    thigh0: float = 80.0
    trunk0: float = -5.0
    lean: float = -50.0


def segment_angles(p: StsProfile, t: np.ndarray) -> dict[str, tuple[np.ndarray, ...]]:
    """Absolute shank, thigh and trunk angles (rad) and their first two derivatives."""
    t = np.atleast_1d(np.asarray(t, float))
    r = np.deg2rad
    t_mid = p.seat_off + 0.3
    s1 = min_jerk(t, p.seat_off, t_mid, r(p.shank0), r(p.shank_max))
    s2 = min_jerk(t, t_mid, p.stand - 0.1, 0.0, -r(p.shank_max))
    th = min_jerk(t, p.seat_off, p.stand - 0.2, r(p.thigh0), 0.0)
    k1 = min_jerk(t, p.start, p.start + p.lean_time, r(p.trunk0), r(p.lean))
    k2 = min_jerk(t, p.start + p.lean_time, p.stand, 0.0, -r(p.lean))
    return {
        "shank": tuple(a + b for a, b in zip(s1, s2, strict=True)),
        "thigh": th,
        "trunk": tuple(a + b for a, b in zip(k1, k2, strict=True)),
    }


def _lengths(biped: Biped) -> tuple[float, float, float]:
    """Thigh and shank lengths and ankle height (m) read from the model."""
    m = biped.model
    lt = -float(m.jointPlacements[m.getJointId("knee_r")].translation[2])
    ls = -float(m.jointPlacements[m.getJointId("ankle_r")].translation[2])
    sole = float(m.frames[biped.frame["sole_r"]].placement.translation[2])
    return lt, ls, -sole


def coordinates(biped: Biped, p: StsProfile, t: np.ndarray) -> tuple[np.ndarray, ...]:
    """(q, qd, qdd), each (n, 9) in COORDINATES order, ankles fixed at x = 0."""
    lt, ls, ha = _lengths(biped)
    a = segment_angles(p, t)
    (s, sd, sdd), (h, hd, hdd), (k, kd, kdd) = a["shank"], a["thigh"], a["trunk"]

    def u(x: np.ndarray) -> np.ndarray:
        return np.stack([np.sin(x), -np.cos(x)], axis=-1)

    def nn(x: np.ndarray) -> np.ndarray:
        return np.stack([np.cos(x), np.sin(x)], axis=-1)

    pos = np.array([0.0, ha]) - lt * u(h) - ls * u(s)
    vel = -lt * nn(h) * hd[:, None] - ls * nn(s) * sd[:, None]
    acc = -lt * (nn(h) * hdd[:, None] - u(h) * (hd**2)[:, None]) - ls * (
        nn(s) * sdd[:, None] - u(s) * (sd**2)[:, None]
    )
    out = []
    for P, (S, H, K) in ((pos, (s, h, k)), (vel, (sd, hd, kd)), (acc, (sdd, hdd, kdd))):
        q = np.empty((S.size, 9))
        q[:, 0], q[:, 1], q[:, 2] = P[:, 0], P[:, 1], K
        for j in (3, 6):
            q[:, j], q[:, j + 1], q[:, j + 2] = H - K, H - S, -S
        out.append(q)
    return tuple(out)


def seat_force(biped: Biped, p: StsProfile, t: np.ndarray) -> np.ndarray:
    """Vertical seat reaction (N): HAT plus the hip-side share of the thighs while seated,
    falling by a smoothstep from ``start`` to zero at ``seat_off``.
    """
    m = biped.model
    hat = m.inertias[m.getJointId("pelvis_tilt")].mass
    thigh = m.inertias[m.getJointId("hip_r")]
    lt = _lengths(biped)[0]
    share = 1.0 - (-float(thigh.lever[2])) / lt
    w0 = (hat + 2.0 * thigh.mass * share) * G
    x = np.clip((np.asarray(t, float) - p.start) / (p.seat_off - p.start), 0.0, 1.0)
    return w0 * (1.0 - x * x * (3.0 - 2.0 * x))


@dataclass(frozen=True)
class StsTrial:
    """Sampled synthetic rise: COORDINATES-order arrays, loads, COM and true phase times."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tau: np.ndarray  # (n, 9); base entries are residuals (~0)
    seat: np.ndarray  # (n,) vertical seat force, N
    foot_force: np.ndarray  # (n, 3) per foot, world, N
    foot_cop: np.ndarray  # (n, 3) per foot (both feet share it in x), world
    com: np.ndarray  # (n, 3)
    vcom: np.ndarray  # (n, 3)
    phases: dict[str, float]  # start, I_end (peak vx), II_end (peak vz), end, seat_off


def sample(biped: Biped, p: StsProfile | None = None, rate: float = 200.0) -> StsTrial:
    """Sample the rise at ``rate`` Hz with exact loads, torques and true phase times."""
    p = p or StsProfile()
    t = np.arange(round(p.duration * rate)) / rate
    qs, vs, accs = coordinates(biped, p, t)
    seat = seat_force(biped, p, t)
    model, data = biped.model, biped.data
    wb = whole_body(biped)
    n = t.size
    tau = np.empty((n, 9))
    ff, cop, com, vcom = (np.empty((n, 3)) for _ in range(4))
    for i in range(n):
        q, v = biped.to_pin(qs[i]), biped.to_pin(vs[i])
        seat_load = PlanarLoad(np.array([0.0, seat[i]]), qs[i, :2])  # under the hips
        fx, fz, m_y = balancing_wrench(wb, qs[i], vs[i], accs[i], seat_load)
        # planar wrench at the world origin (moment about -y), half on each foot
        half = PlanarLoad(0.5 * np.array([fx, fz]), np.zeros(2), 0.5 * m_y)
        tau[i] = generalized_forces(wb, qs[i], vs[i], accs[i],
                                    {"foot_r": half, "foot_l": half}, seat_load)
        my = -m_y  # about world +y
        foot_w = 0.5 * np.array([fx, 0.0, fz, 0.0, my, 0.0])
        ff[i] = foot_w[:3]
        cop[i] = [-my / fz if fz else np.nan, 0.0, 0.0]
        pin.centerOfMass(model, data, q, v)
        com[i], vcom[i] = data.com[0], data.vcom[0]
    return StsTrial(t, qs, vs, accs, tau, seat, ff, cop, com, vcom, true_phases(biped, p))


def true_phases(biped: Biped, p: StsProfile, rate: float = 2000.0) -> dict[str, float]:
    """True phase boundaries (s) from the exact COM velocity sampled at ``rate``."""
    t = np.arange(round(p.duration * rate)) / rate
    q, v, _ = coordinates(biped, p, t)
    vc = np.empty((t.size, 3))
    for i in range(t.size):
        pin.centerOfMass(biped.model, biped.data, biped.to_pin(q[i]), biped.to_pin(v[i]))
        vc[i] = biped.data.vcom[0]
    moving = t[(t >= p.start) & (t <= p.stand)]
    sel = (t >= p.start) & (t <= p.stand)
    return {
        "start": p.start,
        "I_end": float(moving[np.argmax(vc[sel, 0])]),
        "II_end": float(moving[np.argmax(vc[sel, 2])]),
        "end": p.stand,
        "seat_off": p.seat_off,
    }


SEAT_OFF = (np.deg2rad(25.0), np.deg2rad(95.0), np.deg2rad(125.0))
"""Seat-off posture (ankle dorsiflexion, knee flexion, hip flexion), rad: shank 25 deg
forward of vertical, thigh 20 deg from horizontal (hip above knee), trunk 55 deg forward; the
whole-body COM then lies 27 mm in front of the ankle, inside the base of support (Winter
segments, 65 kg, 1.78 m)."""


def seed004_rise(mass: float = 65.0, height: float = 1.78, duration: float = 1.5,
                 rate: float = 200.0, table: str = "winter") -> dict[str, Arr]:
    """Seed 004's sit-to-stand on a 3-DoF ankle-knee-hip chain (feet fixed, both legs
    lumped), from seat-off (:data:`SEAT_OFF`) to upright by a minimum-jerk move.

    Torques from the Lagrange-Euler chain (``exo_sim.reference.lagrange_euler``) with
    both legs together, halved per leg (the HAT load shared equally by the hips). Returns
    ``t``, ``q``/``qd``/``qdd``/``tau`` (T, 6) in ``hip_r, knee_r, ankle_r, hip_l, knee_l,
    ankle_l`` order, ``tau_static`` (gravity only) and ``tau_lumped`` (T, 3) ankle, knee,
    hip for both legs. Phase I (trunk flexion while seated) carries no joint load of interest
    and is left out.
    """
    from exo_dynamics.anthropometry import make_subject
    from exo_sim.reference import lagrange_euler as le

    chain = le.standing_chain(make_subject(mass, height, table), legs=2)
    t = np.arange(round(duration * rate) + 1) / rate
    q, qd, qdd = min_jerk(t, 0.0, duration, SEAT_OFF, (0.0, 0.0, 0.0))
    lumped = np.empty((t.size, 3))
    static = np.empty((t.size, 3))
    for k in range(t.size):
        a, kn, h = q[k]
        qdh = le.dh_from_joints(a, kn, h)
        vdh = le.rates_dh_from_joints(*qd[k])
        adh = le.rates_dh_from_joints(*qdd[k])
        lumped[k] = le.joint_torques_from_dh(le.inverse_dynamics(chain, qdh, vdh, adh).tau)
        static[k] = le.joint_torques_from_dh(le.gravity_terms(chain, qdh))
    per_leg = lumped[:, [2, 1, 0]] / 2.0  # hip, knee, ankle
    order = np.hstack([per_leg, per_leg])
    qs = q[:, [2, 1, 0]]
    return {
        "t": t,
        "q": np.hstack([qs, qs]),
        "qd": np.hstack([qd[:, [2, 1, 0]]] * 2),
        "qdd": np.hstack([qdd[:, [2, 1, 0]]] * 2),
        "tau": order,
        "tau_static": np.hstack([static[:, [2, 1, 0]] / 2.0] * 2),
        "tau_lumped": lumped,
    }
