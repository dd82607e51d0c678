"""The seed papers' scenarios with their published figures beside ours (pure numerics).

Each ``seedNNN()`` returns a :class:`SeedReport`: rows of (quantity, paper, ours), notes that
explain every discrepancy, and the largest error of the cross-checks between our independent
formulations (closed-form Lagrange, D-H Lagrange-Euler, bottom-up Newton-Euler) and
Pinocchio's RNEA. Paper values are transcribed below with their table numbers; where a paper
prints no number (a figure only) the row says so. Nothing is tuned to match a paper.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from exo_dynamics.anthropometry import Subject, make_subject
from exo_dynamics.inverse_dynamics import rnea_with_loads
from exo_dynamics.model import Biped, build_biped
from exo_sim.gait_reference import normal_gait
from exo_sim.reference.chain import G, cross2, leg_bodies, n, u
from exo_sim.reference.lagrange import (
    SEED000_DH_LENGTHS,
    PlantModel,
    plant_angles,
    plant_torques,
    plant_torques_seed_eq9,
)
from exo_sim.reference.lagrange_euler import (
    DHChain,
    dh_from_joints,
    inverse_dynamics,
    joint_torques_from_dh,
    rates_dh_from_joints,
    standing_chain,
)
from exo_sim.reference.newton_euler import bottom_up, leg_kinematics, leg_torques

Arr = NDArray[np.float64]


@dataclass(frozen=True)
class Row:
    """One figure: the paper's value (None: not printed) beside ours."""

    quantity: str
    paper: float | None
    ours: float
    unit: str = ""
    note: str = ""


@dataclass
class SeedReport:
    """A seed scenario: side-by-side rows, explanatory notes, cross-check errors (N m)."""

    seed: str
    title: str
    rows: list[Row] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    checks: dict[str, float] = field(default_factory=dict)

    def format(self) -> str:
        """Plain-text table for the terminal."""
        lines = [f"seed {self.seed}: {self.title}", ""]
        w = max([len(r.quantity) for r in self.rows] + [8])
        lines.append(f"  {'quantity':<{w}}  {'paper':>11}  {'ours':>11}  unit    note")
        for r in self.rows:
            paper = "-" if r.paper is None else _num(r.paper)
            lines.append(f"  {r.quantity:<{w}}  {paper:>11}  {_num(r.ours):>11}  "
                         f"{r.unit:<6}  {r.note}".rstrip())
        if self.checks:
            lines += ["", "  cross-checks (max |difference|):"]
            lines += [f"    {k}: {v:.1e}" for k, v in self.checks.items()]
        if self.notes:
            lines += ["", "  notes:"]
            lines += [f"    - {x}" for x in self.notes]
        return "\n".join(lines)


def _num(x: float) -> str:
    if x != 0 and (abs(x) < 1e-3 or abs(x) >= 1e5):
        return f"{x:.3e}"
    return f"{x:.4g}" if abs(x) < 1 else f"{x:.2f}"


def _rnea(biped: Biped, q: Arr, v: Arr, a: Arr, wrenches: dict[int, Arr]) -> Arr:
    """RNEA (COORDINATES order) with world-origin wrenches (force, moment) on joint ids."""
    b = biped
    qp, vp, ap = b.to_pin(q), b.to_pin(v), b.to_pin(a)
    pin.forwardKinematics(b.model, b.data, qp)
    fext = pin.StdVec_Force()
    for _ in range(b.model.njoints):
        fext.append(pin.Force.Zero())
    for jid, w in wrenches.items():
        fext[jid] = fext[jid] + b.data.oMi[jid].actInv(pin.Force(w[:3], w[3:]))
    return b.from_pin(pin.rnea(b.model, b.data, qp, vp, ap, fext).copy())


def fixed_feet_torques(biped: Biped, q: Arr, v: Arr, a: Arr, ankle: Arr,
                       extra: dict[int, Arr] | None = None) -> Arr:
    """Floating-base RNEA of a symmetric stance on fixed feet (COORDINATES order).

    Both feet receive the same ground wrench (force x, force z at ``ankle`` = world (x, z),
    couple about y), solved so the pelvis residual vanishes: the Biped then is the fixed-foot
    chain of seeds 001/004. ``extra``: further world-origin wrenches by joint id (a load).
    """
    extra = dict(extra or {})
    ax, az = ankle
    basis = (np.array([1.0, 0, 0, 0, az, 0]), np.array([0, 0, 1.0, 0, -ax, 0]),
             np.array([0, 0, 0, 0, 1.0, 0]))
    feet = [biped.foot_joint["foot_r"], biped.foot_joint["foot_l"]]

    def tau(w: Arr) -> Arr:
        loads = dict(extra)
        for jid in feet:
            loads[jid] = loads.get(jid, np.zeros(6)) + w
        return _rnea(biped, q, v, a, loads)

    t0 = tau(np.zeros(6))
    scale = 1e3
    A = np.column_stack([(tau(scale * e) - t0)[:3] / scale for e in basis])
    x = np.linalg.solve(A, -t0[:3])
    w = sum(xi * e for xi, e in zip(x, basis, strict=True))
    return tau(w)


def _fixed_foot_pose(subject: Subject, joints: Arr, rates: Arr, accs: Arr,
                     ) -> tuple[Arr, Arr, Arr, Arr]:
    """Floating coordinates of a symmetric stance with flat feet fixed, ankle at (0, h).

    ``joints``/``rates``/``accs``: (ankle, knee, hip). Returns q, v, a (COORDINATES order)
    and the ankle point (x, z).
    """
    ls, lt = subject.segments["shank"].length, subject.segments["thigh"].length
    ank, kn, hp = joints
    sh, th = -ank, -ank + kn
    tilt = th - hp
    w_sh, w_th = -rates[0], -rates[0] + rates[1]
    a_sh, a_th = -accs[0], -accs[0] + accs[1]
    ankle = np.array([0.0, -subject.foot.sole_z])
    hip = ankle - ls * u(sh) - lt * u(th)
    hip_v = -ls * n(sh) * w_sh - lt * n(th) * w_th
    hip_a = (-ls * (n(sh) * a_sh - u(sh) * w_sh**2) - lt * (n(th) * a_th - u(th) * w_th**2))
    leg = (hp, kn, ank)
    q = np.array([*hip, tilt, *leg, *leg])
    v = np.array([*hip_v, w_th - rates[2], *rates[::-1], *rates[::-1]])
    a = np.array([*hip_a, a_th - accs[2], *accs[::-1], *accs[::-1]])
    return q, v, a, ankle


# ----------------------------------------------------------------------------- seed 000

SEED000_SUBJECT = (65.0, 1.78)  # kg, m (section 4)
SEED000_SPEED_KMH = 5.0


def seed000_subject() -> Subject:
    """65 kg / 1.78 m, Winter table, thigh and shank at the D-H lengths 0.505 / 0.38 m."""
    _, l2, l3 = SEED000_DH_LENGTHS
    return make_subject(*SEED000_SUBJECT, overrides={"thigh": {"length": l2},
                                                     "shank": {"length": l3}})


def swing_5kmh(speed_kmh: float = SEED000_SPEED_KMH) -> dict[str, Arr]:
    """Seed 000 swing-leg hip and knee torques (N m, DESIGN signs) over right single swing.

    Keys: ``t``; ``lagrange`` (full plant, :func:`plant_torques`), ``eq9_printed`` and
    ``eq9_fixed`` (the paper's eq. 9 literally and with its gravity sign corrected),
    ``rnea`` (Pinocchio on the Biped, hip moved as the plant's stance rod moves it) and
    ``newton_euler``; each (n, 2) = (hip, knee). The stance leg is the plant's straight rod
    (length 0.885 m) at the left thigh's angle of the reference 5 km/h gait.
    """
    subject = seed000_subject()
    plant = PlantModel.from_subject(subject, lump_foot=True)
    biped = build_biped(subject)
    gait = normal_gait(speed_kmh, SEED000_SUBJECT[1])
    t = np.linspace(0.0, gait.stride_time, 2001)[:-1]
    t = t[~gait.in_stance(t, "r") & gait.in_stance(t, "l")]
    qr = [gait.joint_angles(t, "r", d) for d in range(3)]
    ql = [gait.joint_angles(t, "l", d) for d in range(3)]
    tl = [gait.pelvis_tilt(t, d) for d in range(3)]
    l1 = plant.stance.length
    out: dict[str, list[Arr]] = {k: [] for k in ("lagrange", "eq9_printed", "eq9_fixed",
                                                 "rnea", "newton_euler")}
    lt, ls = plant.thigh.length, plant.shank.length
    for k in range(len(t)):
        th = [plant_angles(tl[d][k], ql[d][k, 0], qr[d][k, 0], qr[d][k, 1]) for d in range(3)]
        rod = _rod_angle([tl[d][k] + ql[d][k, 0] for d in range(3)],
                         np.array([ql[d][k, 1] for d in range(3)]), lt, ls)
        for d in range(3):
            th[d][0] = rod[d]
        out["lagrange"].append(plant_torques(plant, *th)[1:])
        for key, printed in (("eq9_printed", True), ("eq9_fixed", False)):
            m_h, m_k = plant_torques_seed_eq9(plant, th[0], th[2], as_printed=printed)
            out[key].append(np.array([m_h, -m_k]))  # hip = M_h as the paper has it
        t1, w1, a1 = th[0][0], th[1][0], th[2][0]
        hip = l1 * np.array([-np.sin(t1), np.cos(t1)])
        hip_v = l1 * np.array([-np.cos(t1), -np.sin(t1)]) * w1
        hip_a = l1 * (np.array([-np.cos(t1), -np.sin(t1)]) * a1
                      + np.array([np.sin(t1), -np.cos(t1)]) * w1**2)
        q6 = np.array([*hip, 0.0, th[0][1], th[0][1] - th[0][2], 0.0])
        v6 = np.array([*hip_v, 0.0, th[1][1], th[1][1] - th[1][2], 0.0])
        a6 = np.array([*hip_a, 0.0, th[2][1], th[2][1] - th[2][2], 0.0])
        pad = np.zeros(3)
        tau = rnea_with_loads(biped, biped.to_pin(np.r_[q6, pad]), biped.to_pin(np.r_[v6, pad]),
                              biped.to_pin(np.r_[a6, pad]), {})
        out["rnea"].append(biped.from_pin(tau)[3:5])
        out["newton_euler"].append(leg_torques(subject, q6, v6, a6)[:2])
    return {"t": t, **{key: np.array(val) for key, val in out.items()}}


def _rod_angle(thigh: list[float], knee: Arr, lt: float, ls: float) -> tuple[float, ...]:
    """theta1 and its derivatives of the stance hip-ankle line (thigh angle, knee angle and
    their derivatives): the plant's rod keeps that direction at its fixed length.
    """
    sh = [thigh[d] - knee[d] for d in range(3)]
    r = lt * u(thigh[0]) + ls * u(sh[0])
    rd = lt * n(thigh[0]) * thigh[1] + ls * n(sh[0]) * sh[1]
    rdd = (lt * (n(thigh[0]) * thigh[2] - u(thigh[0]) * thigh[1] ** 2)
           + ls * (n(sh[0]) * sh[2] - u(sh[0]) * sh[1] ** 2))
    r2 = r @ r
    c1, c2 = cross2(r, rd), cross2(r, rdd)
    return float(np.arctan2(r[0], -r[1])), c1 / r2, (c2 * r2 - 2 * c1 * (r @ rd)) / r2**2


def seed000() -> SeedReport:
    """Seed 000: swing-leg Lagrange torques at 5 km/h, 65 kg / 1.78 m, a = 0.885/0.505/0.38."""
    r = swing_5kmh()
    full = r["lagrange"]

    def rms(x: Arr) -> Arr:
        return np.sqrt(np.mean(x**2, axis=0))

    rep = SeedReport("000", "walking 5 km/h, swing leg of the three-link plant (Lagrange)")
    for j, name in enumerate(("hip", "knee")):
        rep.rows += [
            Row(f"{name} peak |tau|, full Lagrange", None, float(np.abs(full[:, j]).max()),
                "N m", "paper: Fig. 3 only"),
            Row(f"{name} rms tau, full Lagrange", None, float(rms(full)[j]), "N m"),
            Row(f"{name} peak |tau|, eq. 9 as printed", None,
                float(np.abs(r["eq9_printed"][:, j]).max()), "N m"),
            Row(f"{name} rms(eq. 9 printed - full)", None,
                float(rms(r["eq9_printed"] - full)[j]), "N m"),
            Row(f"{name} rms(eq. 9 sign-fixed - full)", None,
                float(rms(r["eq9_fixed"] - full)[j]), "N m"),
        ]
    rep.rows.append(Row("swing duration", None, float(r["t"][-1] - r["t"][0]), "s",
                        "right single swing of the 1.04 s stride"))
    rep.checks = {
        "Lagrange plant vs Pinocchio RNEA": float(np.abs(full - r["rnea"]).max()),
        "Lagrange plant vs Newton-Euler": float(np.abs(full - r["newton_euler"]).max()),
    }
    rep.notes = [
        "The paper prints no torque values: Fig. 3 plots hip and knee torque curves without "
        "a table, so only our figures can be given; its inputs (65 kg, 1.78 m, 5 km/h, D-H "
        "a = 0.885, 0.505, 0.38 m) are used as printed.",
        "Joint kinematics are the project's reference 5 km/h gait (exo_dynamics."
        "gait_reference), not the paper's accelerometer data, which is not published.",
        "Eq. 9 keeps only each swing segment's point-mass inertia and own gravity: it drops "
        "I2, I3, all couplings (M23, velocity terms, the stance rod's motion), puts m2 l2^2 "
        "where m3 l2^2 belongs and takes M_h = Q2 though the hip carries Q2 + Q3; its gravity "
        "terms have the wrong sign for its own eqs. 7-8. Hence its large errors.",
        "Segment masses and inertias: Winter's table scaled to the D-H lengths; the swing "
        "foot is lumped into the shank at a neutral ankle (the paper ignores the ankle).",
    ]
    return rep


# ----------------------------------------------------------------------------- seed 001

SEED001_SUBJECT = (62.0, 1.63, 10.0)  # body mass kg, height m, load kg (Table 1)
SEED001_UBW = 0.65  # upper-body weight / body weight (assumptions, section II)
SEED001_FEMUR, SEED001_TIBIA = 0.27, 0.23  # segment length / height (assumptions)
# Table 2 (Ergomaster): case, load distance (m), trunk, thigh, leg angles (deg from horizontal)
SEED001_TABLE2 = (
    ("a", 0.205, 87.0, 85.0, 88.0),
    ("b", 0.234, 86.0, 80.0, 80.0),
    ("c", 0.258, 85.0, 74.0, 73.0),
    ("d", 0.293, 89.0, 58.0, 66.0),
    ("e", 0.336, 80.0, 55.0, 61.0),
)
# Tables 3-7 (cases 1-5 = a-e): per joint (torque N m, centrifugal+Coriolis "N", gravity "N")
# for Tibia (ankle), Femur (knee), Hip-sled (hip), as printed.
SEED001_TABLES3_7 = {
    "a": {"ankle": (10.613, -4.83, 287.40), "knee": (5.39, -6.49e-15, 250.04),
          "hip": (0.0179, 0.0, 178.15)},
    "b": {"ankle": (10.381, -9.56, 284.48), "knee": (5.29, -3.6167e-13, 246.53),
          "hip": (0.0174, 0.0, 172.64)},
    "c": {"ankle": (9.992, -149.57, 278.57), "knee": (5.11, -9.34e-13, 228.48),
          "hip": (0.0163, 0.0, 165.14)},
    "d": {"ankle": (9.127, -249.56, 270.97), "knee": (4.75, -1.69e-12, 211.35),
          "hip": (0.0146, 0.0, 155.12)},
    "e": {"ankle": (8.419, -298.22, 264.33), "knee": (4.47, 0.0, 197.15),
          "hip": (0.0132, 0.0, 128.65)},
}
SEED001_LIFT_TIME = 1.0  # s, illustrative: postures e -> a at constant joint rates


def seed001_subject() -> Subject:
    """62 kg / 1.63 m: femur 27 %, tibia 23 % of height, uniform rods with the COM at the
    middle; HAT 65 % of body mass; leg masses from Winter's table (not given by the paper).
    """
    m, h, _ = SEED001_SUBJECT
    base = make_subject(m, h)
    over: dict[str, dict[str, float]] = {"hat": {"mass": SEED001_UBW * m}}
    for seg, frac in (("thigh", SEED001_FEMUR), ("shank", SEED001_TIBIA)):
        L, mass = frac * h, base.segments[seg].mass
        over[seg] = {"length": L, "com": 0.5, "inertia": mass * L**2 / 12}
    return make_subject(m, h, overrides=over)


def lifting_joints(case: str) -> Arr:
    """(ankle, knee, hip) in rad of a Table 2 posture.

    Reading of the angles (the paper gives no sketch in the text): each is the acute angle of
    the segment with the horizontal, shank leaning forward, thigh back, trunk forward, so
    ankle = 90 - leg, knee = 180 - thigh - leg, hip = 180 - thigh - trunk (deg).
    """
    _, _, trunk, thigh, leg = next(r for r in SEED001_TABLE2 if r[0] == case)
    return np.deg2rad([90.0 - leg, 180.0 - thigh - leg, 180.0 - thigh - trunk])


def _chain_with_load(chain: DHChain, q_dh: Arr, point: Arr, mass: float) -> DHChain:
    """The chain with a point ``mass`` at base-frame ``point`` (x0, y0) fixed to link 3."""
    T = chain.frames(q_dh)[3]
    r = (np.linalg.inv(T) @ np.array([point[0], point[1], 0.0, 1.0]))[:3]
    lk = chain.links[2]
    m = lk.mass + mass
    c = (lk.mass * lk.com + mass * r) / m

    def shift(mm: float, d: Arr) -> Arr:
        return mm * (d @ d * np.eye(3) - np.outer(d, d))

    inertia = lk.inertia + shift(lk.mass, lk.com - c) + shift(mass, r - c)
    links = (*chain.links[:2], replace(lk, mass=m, com=c, inertia=inertia))
    return DHChain(links, chain.gravity)


def lifting() -> dict[str, dict[str, Arr]]:
    """Seed 001 postures: per case ``joints``, per-leg static torque ``c`` (= tau at rest)
    and ``h`` at the illustrative lift rates (both (ankle, knee, hip), N m), ``rnea`` (static,
    Pinocchio, per leg) and the load's horizontal arm about the ankle.
    """
    subject = seed001_subject()
    biped = build_biped(subject)
    chain = standing_chain(subject, legs=2)
    pelvis = biped.model.getJointId("pelvis_tilt")
    m_load = SEED001_SUBJECT[2]
    rates = (lifting_joints("a") - lifting_joints("e")) / SEED001_LIFT_TIME
    out = {}
    for case, dist, *_ in SEED001_TABLE2:
        joints = lifting_joints(case)
        q, _, _, ankle = _fixed_foot_pose(subject, joints, np.zeros(3), np.zeros(3))
        hip_z = q[1]
        load_w = np.array([ankle[0] + dist, 0.0, hip_z])  # hands at hip height (assumption)
        f = np.array([0.0, 0.0, -m_load * G])
        q_dh = dh_from_joints(*joints)
        loaded = _chain_with_load(chain, q_dh, np.array([dist, hip_z - ankle[1]]), m_load)
        rest = inverse_dynamics(loaded, q_dh, np.zeros(3), np.zeros(3))
        moving = inverse_dynamics(loaded, q_dh, rates_dh_from_joints(*rates), np.zeros(3))
        tau = fixed_feet_torques(biped, q, np.zeros(9), np.zeros(9), ankle,
                                 {pelvis: np.r_[f, np.cross(load_w, f)]})
        out[case] = {
            "joints": joints,
            "c": joint_torques_from_dh(rest.c) / 2,
            "h": joint_torques_from_dh(moving.h) / 2,
            "rnea": np.array([tau[5], tau[4], tau[3]]),
            "residual": tau[:3],
        }
    return out


def seed001() -> SeedReport:
    """Seed 001: lifting 10 kg, five postures, gravity and Coriolis terms (Tables 2-7)."""
    res = lifting()
    rep = SeedReport("001", "lifting 10 kg (62 kg, 1.63 m): Lagrange-Euler, Tables 3-7")
    for case, r in res.items():
        ang = np.rad2deg(r["joints"])
        for j, joint in enumerate(("ankle", "knee", "hip")):
            tau_p, h_p, c_p = SEED001_TABLES3_7[case][joint]
            rep.rows += [
                Row(f"{case} {joint} torque (static)", tau_p, float(r["c"][j]), "N m",
                    f"{joint} {ang[j]:.0f} deg"),
                Row(f"{case} {joint} gravity c", c_p, float(r["c"][j]), "N m",
                    "paper: 'N'"),
                Row(f"{case} {joint} Coriolis h", h_p, float(r["h"][j]), "N m",
                    "ours at an assumed 1 s lift"),
            ]
    implied = [SEED001_TABLES3_7[c]["ankle"][0] - sum(SEED001_TABLES3_7[c]["ankle"][1:])
               for c in res]
    rep.checks = {
        "Lagrange-Euler c vs Pinocchio RNEA (static, load on the trunk)":
            float(max(np.abs(r["c"] - r["rnea"]).max() for r in res.values())),
        "pelvis residual of the solved foot wrench":
            float(max(np.abs(r["residual"]).max() for r in res.values())),
    }
    rep.notes = [
        "Sign: ours are DESIGN.md joint torques per leg (negative = plantarflexor/extensor), "
        "the paper's are unsigned; compare magnitudes.",
        "The paper's tables are not self-consistent with its own eq. 5 tau = D q'' + h + c: "
        f"torque - h - c at the ankle is {min(implied):.0f} to {max(implied):.0f} N m, an "
        "inertial term as large as gravity in a slow lift. Its 'gravity force' and "
        "'Coriolis force' are printed in N, its torques in N m.",
        "Its hip is a slider (slider-crank model, 'Hip-sled'): the hip 'torque' of ~0.017 "
        "and zero Coriolis are not a revolute hip moment; the paper says so itself (Fig. 6).",
        "Not reproducible: the tibia angular velocity w of its slider-crank eqs. 1-4 is not "
        "reported (so h cannot be), nor are segment masses, the trunk length or where the "
        "load sits; we assume Winter's leg masses, HAT = 65 % of body mass (its UBW), uniform "
        "rods of 27 %/23 % of height, the load at the Table 2 horizontal distance in front "
        "of the ankles at hip height, carried by the trunk, and for h a lift from posture e "
        "to a in 1 s at constant joint rates.",
        "Our static torques are 4-45 N m per leg and grow towards the deep postures at the "
        "knee and hip; the paper's gravity terms (130-290) exceed them several-fold and fall "
        "from a to e. Our h at a 1 s lift is under 1 N m: lifting is quasi-static, tau ~ c.",
    ]
    return rep


# ----------------------------------------------------------------------------- seed 003

# Table 2.1: anthropometric measurements (kg, m), as printed (it stops at row 13).
SEED003_TABLE2_1 = {
    "body_mass": 64.90, "asis_breadth": 0.240,
    "thigh_length": {"r": 0.460, "l": 0.465}, "calf_length": {"r": 0.430, "l": 0.430},
    "foot_length": {"r": 0.260, "l": 0.260}, "malleolus_height": {"r": 0.060, "l": 0.060},
    "malleolus_width": {"r": 0.074, "l": 0.073}, "foot_breadth": {"r": 0.098},
}
# Table 2.2 (first of two so numbered): mass kg, CG position, MOI flex/ext, abd/add, int/ext.
SEED003_TABLE2_2 = {
    "pelvis": (8.3780, 0.56, 0.01513, None, None),
    "thigh_r": (6.86, 0.39, 0.1238, 0.1188, 0.0229),
    "thigh_l": (6.82, 0.39, 0.1257, 0.1207, 0.0220),
    "calf_r": (3.28, 0.42, 0.0490, 0.0504, 0.0037),
    "calf_l": (3.28, 0.42, 0.0490, 0.0504, 0.0037),
    "foot_r": (0.77, 0.44, 0.0035, 0.0040, 0.0011),
    "foot_l": (0.76, 0.44, 0.0035, 0.0039, 0.0011),
}
# Section 2.9.1 regressions: mass = a * body mass + b * (length) (circumference)^2 + c,
# foot: a * body mass + b * malleolus width * malleolus height * foot length + c.
SEED003_MASS_REGRESSION = {"thigh": (0.1032, 12.76, -1.023), "calf": (0.0226, 31.33, 0.016),
                           "foot": (0.0083, 254.5, -0.065)}
# Appendix B transformer moduli (m): COM to each end of thigh (c/d-e/f, o/p-m/n), calf, foot.
SEED003_APPENDIX_B = {"thigh_z2": (0.18135, 0.28365), "thigh_z5": (0.1794, 0.2806),
                      "calf": (0.1806, 0.2494), "foot": (0.1144,)}


def foot_mass_003(side: str) -> float:
    """Foot mass (kg) by the section 2.9.1 regression on the Table 2.1 measurements."""
    t = SEED003_TABLE2_1
    a, b, c = SEED003_MASS_REGRESSION["foot"]
    return (a * t["body_mass"] + b * t["malleolus_width"][side] * t["malleolus_height"][side]
            * t["foot_length"][side] + c)


def implied_circumference_003(segment: str, side: str) -> float:
    """Circumference (m) the regression needs to give the Table 2.2 mass (not in Table 2.1)."""
    t = SEED003_TABLE2_1
    a, b, c = SEED003_MASS_REGRESSION[segment]
    mass = SEED003_TABLE2_2[f"{segment}_{side}"][0]
    length = t[f"{segment}_length"][side]
    return float(np.sqrt((mass - a * t["body_mass"] - c) / (b * length)))


def cylinder_moi_003(mass: float, length: float, circumference: float, corrected: bool,
                     ) -> tuple[float, float]:
    """(flex/ext, int/ext) MOI of section 2.9.2's cylinder, as printed or corrected.

    Printed: ``m/12 (L^2 + C^2)`` and ``m C^2 / (8 pi^2)``; corrected (C is a circumference,
    r = C / 2 pi): ``m/12 (L^2 + 3 C^2 / (4 pi^2))``, the int/ext one is already ``m r^2 / 2``.
    """
    k = 3.0 / (4.0 * np.pi**2) if corrected else 1.0
    return mass / 12.0 * (length**2 + k * circumference**2), mass * circumference**2 / (
        8.0 * np.pi**2)


def seed003_subject() -> Subject:
    """The 7-segment model of Table 4.1 (right-side values, symmetric): pelvis 8.378 kg,
    thigh 0.46 m / 6.86 kg / 0.1238, calf 0.43 m / 3.28 kg / 0.0490, foot 0.77 kg / 0.0035
    (flex/ext, Table 2.2), CG positions of Table 2.2; 170 cm for the foot geometry.
    """
    tab = SEED003_TABLE2_2
    return make_subject(64.9, 1.70, overrides={
        "hat": {"mass": tab["pelvis"][0], "inertia": tab["pelvis"][2]},
        "thigh": {"length": 0.46, "mass": tab["thigh_r"][0], "com": tab["thigh_r"][1],
                  "inertia": tab["thigh_r"][2]},
        "shank": {"length": 0.43, "mass": tab["calf_r"][0], "com": tab["calf_r"][1],
                  "inertia": tab["calf_r"][2]},
        "foot": {"mass": tab["foot_r"][0], "com": tab["foot_r"][1],
                 "inertia": tab["foot_r"][2]},
    })


def direct_simulation_003(duration: float = 0.3, dt: float = 2e-4) -> dict[str, float]:
    """Direct dynamics of the seed 003 model standing under a PD hold on the compliant ground;
    returns the mean total vertical GRF over the model weight and the inverse-dynamics error.
    """
    from exo_sim.forward import ForwardDynamics, pd_hold, standing_start

    biped = build_biped(seed003_subject())
    fd = ForwardDynamics(biped)
    joints = np.array([0.1, 0.2, 0.1] * 2)
    q0 = standing_start(biped, fd.contact, joints)
    rec = fd.simulate(q0, np.zeros(9), pd_hold(q0, 400.0, 30.0), duration, dt)
    weight = sum(i.mass for i in biped.model.inertias) * G
    fz = sum(f[:, 2] for f in rec.forces.values())
    err = 0.0
    for k in range(0, len(rec.t), 10):
        tau = rnea_with_loads(biped, biped.to_pin(rec.q[k]), biped.to_pin(rec.v[k]),
                              biped.to_pin(rec.a[k]), {f: w[k] for f, w in rec.wrenches.items()})
        err = max(err, float(np.abs(biped.from_pin(tau) - rec.tau[k]).max()))
    half = len(rec.t) // 2
    return {"grf_over_weight": float(fz[half:].mean() / weight), "id_error": err,
            "weight": float(weight)}


def seed003(simulate: bool = True) -> SeedReport:
    """Seed 003: anthropometric regressions (Table 2.1 -> Table 2.2) and direct dynamics."""
    rep = SeedReport("003", "anthropometric regressions, Table 2.1 -> Table 2.2; direct "
                     "dynamics")
    tab = SEED003_TABLE2_2
    for side in ("r", "l"):
        rep.rows.append(Row(f"foot_{side} mass (regression)", tab[f"foot_{side}"][0],
                            foot_mass_003(side), "kg", "all inputs in Table 2.1"))
    for seg in ("thigh", "calf"):
        for side in ("r", "l"):
            c = implied_circumference_003(seg, side)
            rep.rows.append(Row(f"{seg}_{side} circumference implied", None, c, "m",
                                "missing from Table 2.1"))
    for seg in ("thigh", "calf"):
        for side in ("r", "l"):
            mass, _, flex, _, axial = tab[f"{seg}_{side}"]
            length = SEED003_TABLE2_1[f"{seg}_length"][side]
            circ = implied_circumference_003(seg, side)
            printed = cylinder_moi_003(mass, length, circ, corrected=False)
            fixed = cylinder_moi_003(mass, length, circ, corrected=True)
            rep.rows += [
                Row(f"{seg}_{side} MOI flex/ext, eq. as printed", flex, printed[0], "kg m2"),
                Row(f"{seg}_{side} MOI flex/ext, cylinder fixed", flex, fixed[0], "kg m2"),
                Row(f"{seg}_{side} MOI int/ext, cylinder", axial, printed[1], "kg m2"),
            ]
    lengths = {"thigh_z2": 0.465, "thigh_z5": 0.46, "calf": 0.43, "foot": 0.26}
    cg = {"thigh_z2": 0.39, "thigh_z5": 0.39, "calf": 0.42, "foot": 0.44}
    for key, moduli in SEED003_APPENDIX_B.items():
        rep.rows.append(Row(f"Appendix B modulus {key}", moduli[0], cg[key] * lengths[key],
                            "m", "CG position x length"))
    if simulate:
        sim = direct_simulation_003()
        rep.rows.append(Row("direct sim: mean GRF / weight", None, sim["grf_over_weight"], "",
                            f"model weight {sim['weight']:.0f} N"))
        rep.checks["direct sim -> inverse dynamics (exact accelerations)"] = sim["id_error"]
    rep.notes = [
        "Foot masses follow from Table 2.1 and reproduce Table 2.2 to its printed 0.01 kg.",
        "Thigh and calf masses cannot be recomputed: their regressions need the mid-thigh "
        "and calf circumferences, which the printed Table 2.1 lacks (it ends at row 13, "
        "right foot breadth). The circumferences that give Table 2.2's masses are shown; they "
        "are plausible for an adult (0.44-0.45 m thigh, 0.365 m calf).",
        "Moments of inertia cannot be recomputed either: the report gives the regression form "
        "'C1 (body mass)(length)^2 + C2' without C1, C2, and its cylinder formula adds the "
        "circumference squared to the length squared (dimensionally a radius is meant). "
        "With r = C/2pi the flex/ext cylinder is 4-9 % above Table 2.2, as printed ~2x; the "
        "int/ext cylinder is 25 % below (thigh) and 50 % above (calf).",
        "No regression is given for the pelvis (8.378 kg, 0.01513 kg m2); Table 4.1 repeats "
        "it as 0.01533 (apparent typo), lists the foot MOI as 0.0011 (Table 2.2's int/ext "
        "value, flex/ext is 0.0035), the right ankle as -6.3 deg (Table 2.2(b): -7.6) and the "
        "subject as 69 kg / 170 cm while Table 2.1 says 64.9 kg.",
        "Appendix B's moduli are the CG positions times segment lengths, but the right-thigh "
        "moduli (z2, RTHIGHMOI) use the left thigh's 0.465 m and the left-thigh ones (z5) "
        "the right's 0.46 m: the lengths are swapped between sides.",
        "Direct dynamics: our 7-segment Biped with Table 4.1 parameters, Hunt-Crossley heel "
        "and toe contacts with smooth Coulomb friction (exo_sim.forward) in place of "
        "the bond graph's C/R padding; the report publishes no simulated numbers to compare "
        "(its figures of segment forces are not tabulated).",
    ]
    return rep


# ----------------------------------------------------------------------------- seed 004

SEED004_SUBJECT = (65.0, 1.78)  # kg, m: the paper does not give its subject; seed 000's
# Seat-off posture (deg): ankle dorsiflexion, knee flexion, hip flexion (trunk 45 deg forward),
# typical values, chosen so the whole-body COM lies over the feet (between heel and ankle).
SEED004_SEAT_OFF = np.deg2rad([20.0, 95.0, 120.0])
SEED004_RISE_TIME = 1.5  # s, seat-off to upright (minimum jerk)
SEED004_RULE = 1.0  # N m per kg of user mass (conclusions)
SEED004_SITTING_HEIGHT = 0.52  # / height, Drillis-Contini (Winter Fig. 4.1), for Matsui's f1


def sit_to_stand(n_samples: int = 301) -> dict[str, Arr]:
    """Seed 004 rise by three formulations, per leg, (ankle, knee, hip) N m.

    Keys: ``t``, ``joints`` (rad), ``lagrange_euler`` (D-H chain, two legs halved),
    ``newton_euler`` (whole-body ground reaction, then bottom-up), ``rnea`` (floating Biped,
    feet wrench solved), ``matsui`` ((knee, hip) magnitudes of the paper's static formulas),
    ``com_x`` (whole-body COM ahead of the ankle, m).
    """
    subject = make_subject(*SEED004_SUBJECT, table="seed004")
    biped = build_biped(subject)
    chain = standing_chain(subject, legs=2)
    bodies = leg_bodies(subject)
    hat = subject.segments["hat"]
    T = SEED004_RISE_TIME
    t = np.linspace(0.0, T, n_samples)
    s = t / T
    shape = np.array([10 * s**3 - 15 * s**4 + 6 * s**5, (30 * s**2 - 60 * s**3 + 30 * s**4) / T,
                      (60 * s - 180 * s**2 + 120 * s**3) / T**2])
    delta = -SEED004_SEAT_OFF
    out: dict[str, list[Arr]] = {k: [] for k in ("joints", "lagrange_euler", "newton_euler",
                                                 "rnea", "matsui", "com_x")}
    mass, height = SEED004_SUBJECT
    for k in range(len(t)):
        jq = SEED004_SEAT_OFF + delta * shape[0, k]
        jv, ja = delta * shape[1, k], delta * shape[2, k]
        le = inverse_dynamics(chain, dh_from_joints(*jq), rates_dh_from_joints(*jv),
                              rates_dh_from_joints(*ja))
        q, v, a, ankle = _fixed_foot_pose(subject, jq, jv, ja)
        tau = fixed_feet_torques(biped, q, v, a, ankle)
        out["joints"].append(jq)
        out["lagrange_euler"].append(joint_torques_from_dh(le.tau) / 2)
        out["rnea"].append(np.array([tau[5], tau[4], tau[3]]))
        out["newton_euler"].append(_ne_fixed_feet(subject, bodies, q[:6], v[:6], a[:6], ankle))
        # whole-body COM ahead of the ankle
        states = leg_kinematics(bodies, q[:6], v[:6], a[:6])
        hat_c = q[:2] + hat.com * u(q[2] + np.pi)
        mc = hat.mass * hat_c + 2 * sum(bodies[n_].mass * states[n_].com for n_ in states)
        out["com_x"].append(np.array(mc[0] / subject.total_mass - ankle[0]))
        # the paper's static formulas (Matsui): angles from the horizontal
        th1, th2 = np.pi / 2 + q[2], np.pi / 2 - (q[2] + q[3])
        w1, w2 = 0.56 * mass * G, 0.10 * mass * G
        f1, f2 = 0.45 * SEED004_SITTING_HEIGHT * height, 0.58 * subject.segments["thigh"].length
        f0 = subject.segments["thigh"].length
        out["matsui"].append(np.array([
            w1 * (f0 * np.cos(th2) - f1 * np.cos(th1)) / 2 + w2 * f2 * np.cos(th2),
            w1 * f1 * np.cos(th1) / 2]))
    return {"t": t, **{key: np.array(val) for key, val in out.items()}}


def _ne_fixed_feet(subject: Subject, bodies: dict, q6: Arr, v6: Arr, a6: Arr, ankle: Arr,
                   ) -> Arr:
    """Newton-Euler per leg: ground reaction from the whole body's momentum, then bottom-up."""
    states = leg_kinematics(bodies, q6, v6, a6)
    hat = subject.segments["hat"]
    tilt, w, al = q6[2] + np.pi, v6[2], a6[2]
    hat_c = q6[:2] + hat.com * u(tilt)
    hat_a = a6[:2] + hat.com * (n(tilt) * al - u(tilt) * w**2)
    g = np.array([0.0, -G])
    force = hat.mass * (hat_a - g)
    moment = cross2(hat_c - ankle, hat.mass * (hat_a - g)) + hat.inertia * al
    for name, st in states.items():
        m = bodies[name].mass
        force = force + 2 * m * (st.com_acc - g)
        moment += 2 * (cross2(st.com - ankle, m * (st.com_acc - g))
                       + bodies[name].inertia * st.alpha)
    loads = bottom_up(bodies, states, force / 2, ankle, moment / 2)
    return np.array([loads.ankle, loads.knee, loads.hip])


def seed004() -> SeedReport:
    """Seed 004: sit-to-stand by Lagrange-Euler and Newton-Euler, and the 1 N m/kg rule."""
    r = sit_to_stand()
    mass = SEED004_SUBJECT[0]
    le = r["lagrange_euler"]
    peaks = np.abs(le).max(axis=0)
    rep = SeedReport("004", "sit-to-stand (3 DoF, Table 02 segments): LE vs NE, motor rule")
    for j, joint in enumerate(("ankle", "knee", "hip")):
        rep.rows.append(Row(f"{joint} peak |tau| per leg", None, float(peaks[j]), "N m",
                            "paper: Figs. 12, 14 only"))
    for j, joint in enumerate(("ankle", "knee", "hip")):
        rep.rows.append(Row(f"{joint} peak / body mass", SEED004_RULE,
                            float(peaks[j] / mass), "N m/kg", "rule: ~1 N m/kg"))
    matsui = np.abs(r["matsui"]).max(axis=0)
    rep.rows += [
        Row("knee peak, paper's static NE formula", None, float(matsui[0]), "N m", "Matsui"),
        Row("hip peak, paper's static NE formula", None, float(matsui[1]), "N m", "Matsui"),
        Row("COM ahead of ankle at seat-off", None, float(r["com_x"][0]), "m",
            f"heel at {make_subject(*SEED004_SUBJECT).foot.heel_x:.3f} m"),
    ]
    rep.checks = {
        "Lagrange-Euler vs Newton-Euler": float(np.abs(le - r["newton_euler"]).max()),
        "Lagrange-Euler vs Pinocchio RNEA": float(np.abs(le - r["rnea"]).max()),
    }
    rep.notes = [
        "The paper prints no torque values (Figs. 12 and 14 are plots) and no subject: we use "
        "65 kg / 1.78 m with its Table 02 (seed004 table of exo_dynamics.anthropometry) and "
        "a minimum-jerk rise from a typical seat-off posture (ankle 20 deg dorsiflexion, knee "
        "95 deg, hip 120 deg flexion, COM over the feet) to upright in 1.5 s; its "
        "motion-capture data are not published.",
        "Lagrange-Euler (D-H, exact Christoffel symbols), Newton-Euler (ground reaction from "
        "the whole body's momentum, then foot -> hip) and Pinocchio agree to round-off, as "
        "the paper reports for its LE and NE (Fig. 14).",
        "Its Newton-Euler torques (Matsui's formulas) are static, without the shanks, "
        "with W1 = 56 % and W2 = 10 % of body weight and f1 = 45 % of sitting height (not "
        "given: 0.52 of height assumed); they differ from the dynamic LE by the inertial "
        "terms and the different mass split.",
        "Motor rule: the knee's peak per leg is close to 1 N m per kg of body mass and the "
        "ankle and hip need less, so the rule sizes the largest joint; a safety factor (e.g. "
        "1.5) comes on top, as the paper says. Faster rises or deeper seats raise the peak.",
    ]
    return rep


SEEDS: dict[str, Callable[[], SeedReport]] = {
    "000": seed000, "001": seed001, "003": seed003, "004": seed004,
}
