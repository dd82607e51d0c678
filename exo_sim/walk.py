"""Synthetic treadmill walking whose joint torques are known exactly.

Joint angles come from :mod:`exo_sim.gait_reference`. The pelvis height puts the lowest
point of the feet on the ground, and its fore-aft motion keeps the stance foot moving back at
belt speed, both as periodic Fourier series (so q, qd, qdd are analytic). The total ground
wrench is then whatever the floating-base rows of the equations of motion require; in single
support it acts on the stance foot, in double support its force is split by a smooth ramp
(smoothstep from the leading heel strike to the trailing toe-off) and both centres of pressure
are shifted together so that the moment balances. The balancing wrench and the joint torques
come from the whole-body Newton-Euler of :mod:`exo_sim.reference.whole_body`, not from
the RNEA the estimator runs, so a bug in the estimator's dynamics cannot also be in the
truth; the base residuals are zero to round-off and the truth is exact for this model.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from exo_core import names
from exo_core.names import BASE, FEET, JOINTS
from exo_dynamics.contact import FootLoad
from exo_dynamics.model import Biped
from exo_sim.gait_reference import GaitPattern, fourier_eval, fourier_fit
from exo_sim.reference.chain import Body, body_from_vec
from exo_sim.reference.whole_body import (
    PlanarLoad,
    WholeBody,
    balancing_wrench,
    generalized_forces,
)

_LEG_OF = {"foot_r": "r", "foot_l": "l"}


@dataclass(frozen=True)
class TrialKinematics:
    """Analytic coordinates of a synthetic walk: evaluate at any times."""

    pattern: GaitPattern
    x_coeffs: np.ndarray  # pelvis_x Fourier coefficients over the cycle fraction
    z_coeffs: np.ndarray  # pelvis_z
    hip_offset: float = 0.0  # rad added to both hip angles

    def coordinates(self, t: np.ndarray, deriv: int = 0) -> np.ndarray:
        """(n, 9) coordinates in ``COORDINATES`` order (or their time derivatives)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        p = self.pattern
        frac = np.mod(t / p.stride_time, 1.0)
        scale = p.stride_time**-deriv
        out = np.empty((t.size, len(BASE) + len(JOINTS)))
        out[:, 0] = fourier_eval(self.x_coeffs, frac, deriv) * scale
        out[:, 1] = fourier_eval(self.z_coeffs, frac, deriv) * scale
        out[:, 2] = p.pelvis_tilt(t, deriv)
        out[:, 3:6] = p.joint_angles(t, "r", deriv)
        out[:, 6:9] = p.joint_angles(t, "l", deriv)
        if deriv == 0:
            out[:, [3, 6]] += self.hip_offset
        return out


def _roll(progress: np.ndarray) -> np.ndarray:
    """Centre of pressure along the foot (0 heel, 1 toe tip) over stance: from just in front
    of the heel to under the metatarsal heads, as in normal gait.
    """
    return 0.05 + 0.75 * progress


def _smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def stance_share(pattern: GaitPattern, t: np.ndarray, leg: str) -> np.ndarray:
    """Share of the body's support on ``leg``: 1 in its single support, 0 in its swing, a
    smoothstep ramp over double support (rising after its heel strike, falling to toe-off).
    """
    frac = pattern.cycle_fraction(t, leg)
    ds = pattern.stance_fraction - 0.5
    rise = _smoothstep(frac / ds)
    fall = 1.0 - _smoothstep((frac - 0.5) / ds)
    return np.where(frac < ds, rise, np.where(frac < pattern.stance_fraction, fall, 0.0))


def treadmill_kinematics(
    biped: Biped,
    pattern: GaitPattern,
    n_harmonics: int = 5,
    hip_offset: float = np.deg2rad(-8.0),
    x_harmonics: int = 8,
    refine: int = 8,
) -> TrialKinematics:
    """Fit pelvis_x and pelvis_z so the feet meet a treadmill belt moving at ``pattern.speed``.

    The supporting feet (weighted by :func:`stance_share`) keep their lowest point on the
    belt; the centre of mass moves fore-aft as an inverted pendulum over a rolling centre
    of pressure (Kajita's linear inverted pendulum, solved for its periodic orbit), then
    ``refine`` corrections with the whole model's centre of pressure (the pendulum ignores
    the swinging limbs' angular momentum).
    ``hip_offset`` is added to both hip angles: clinical hip angles are measured from a
    pelvis tilted anteriorly by about 8-10 deg while this model's pelvis carries an upright
    HAT, so the thigh's absolute angle is hip + offset.
    """
    n = 400
    frac = np.arange(n) / n
    t = frac * pattern.stride_time
    q = np.zeros((n, 9))
    q[:, 2] = pattern.pelvis_tilt(t)
    q[:, 3:6] = pattern.joint_angles(t, "r")
    q[:, 6:9] = pattern.joint_angles(t, "l")
    q[:, [3, 6]] += hip_offset
    pts = {k: np.empty((n, 3)) for k in biped.frame}
    model, data = biped.model, biped.data
    for i in range(n):
        pin.framesForwardKinematics(model, data, biped.to_pin(q[i]))
        for k, fid in biped.frame.items():
            pts[k][i] = data.oMf[fid].translation
    share = {s: stance_share(pattern, t, s) for s in ("r", "l")}
    low = {s: np.minimum(pts[f"heel_{s}"][:, 2], pts[f"toe_{s}"][:, 2]) for s in ("r", "l")}
    height = -(share["r"] * low["r"] + share["l"] * low["l"])
    # Fore-aft: a rolling centre of pressure (heel to toe over each foot's stance, shared in
    # double support) and the periodic inverted-pendulum solution x'' = g/z0 (x - cop) for the
    # centre of mass, iterated because the feet move with the pelvis.
    com_rel = np.empty(n)
    for i in range(n):
        com_rel[i] = pin.centerOfMass(model, data, biped.to_pin(q[i]))[0]
    progress = {
        s: np.clip(pattern.cycle_fraction(t, s) / pattern.stance_fraction, 0, 1) for s in ("r", "l")
    }
    z0 = float(np.mean(height)) + float(
        np.mean([pin.centerOfMass(model, data, biped.to_pin(q[0]))[2]])
    )
    omega2 = names.GRAVITY / z0
    harmonic = np.arange(n // 2 + 1)
    pendulum = omega2 / (omega2 + (2 * np.pi * harmonic / pattern.stride_time) ** 2)
    x = np.zeros(n)
    for _ in range(8):
        cop = _rolling_cop(pts, share, progress, x)
        x = np.fft.irfft(np.fft.rfft(cop) * pendulum, n) - com_rel
    # The pendulum ignores the legs' and trunk's angular momentum: correct x with the whole
    # model's centre of pressure until it follows the rolling one.
    z_coeffs = fourier_fit(frac, height, n_harmonics)
    x_coeffs = fourier_fit(frac, x, x_harmonics)
    for _ in range(refine):
        kin = TrialKinematics(pattern, x_coeffs, z_coeffs, hip_offset)
        x = fourier_eval(x_coeffs, frac)
        err = _rolling_cop(pts, share, progress, x) - _model_cop(biped, kin, t)
        x += np.fft.irfft(np.fft.rfft(err) * pendulum, n)
        x_coeffs = fourier_fit(frac, x, x_harmonics)
    x_coeffs[0] -= fourier_eval(x_coeffs, frac).mean()
    return TrialKinematics(pattern, x_coeffs, z_coeffs, hip_offset)


def _rolling_cop(
    pts: dict[str, np.ndarray],
    share: dict[str, np.ndarray],
    progress: dict[str, np.ndarray],
    x: np.ndarray,
) -> np.ndarray:
    """Support-weighted rolling centre of pressure with the pelvis at ``x``."""
    cop = np.zeros(x.size)
    for s in ("r", "l"):
        heel, toe = pts[f"heel_{s}"][:, 0] + x, pts[f"toe_{s}"][:, 0] + x
        cop += share[s] * (heel + (toe - heel) * _roll(progress[s]))
    return cop


def _model_cop(biped: Biped, kin: TrialKinematics, t: np.ndarray) -> np.ndarray:
    qs, vs, accs = (kin.coordinates(t, d) for d in (0, 1, 2))
    cop = np.empty(t.size)
    wb = whole_body(biped)
    for i in range(t.size):
        _, fz, m = balancing_wrench(wb, qs[i], vs[i], accs[i])
        cop[i] = m / fz
    return cop


def whole_body(biped: Biped) -> WholeBody:
    """The reference formulation's bodies, read from the model's inertias and joint
    placements (the parameters, not the algorithms; see :mod:`exo_sim.reference`).
    """
    m = biped.model

    def body(joint: str, length_from: str | None = None) -> Body:
        inertia = m.inertias[m.getJointId(joint)]
        lever = inertia.lever
        length = 0.0
        if length_from is not None:
            length = -float(m.jointPlacements[m.getJointId(length_from)].translation[2])
        return body_from_vec(inertia.mass, (lever[0], lever[2]), float(inertia.inertia[1, 1]),
                             length)

    leg = {"thigh": body("hip_r", "knee_r"), "shank": body("knee_r", "ankle_r"),
           "foot": body("ankle_r")}
    return WholeBody(body("pelvis_tilt"), leg)


def _base_wrench(biped: Biped, q: np.ndarray, v: np.ndarray, a: np.ndarray,
                 wb: WholeBody | None = None) -> np.ndarray:
    """Planar ground wrench (Fx, Fz, My about the world origin and world +y) that balances
    the base rows; ``q, v, a`` in Pinocchio order.
    """
    wb = wb or whole_body(biped)
    fx, fz, m = balancing_wrench(wb, biped.from_pin(q), biped.from_pin(v), biped.from_pin(a))
    return np.array([fx, fz, -m])  # the reference's moments are about -y


def ground_loads(
    biped: Biped,
    pattern: GaitPattern,
    t: float,
    q: np.ndarray,
    v: np.ndarray,
    a: np.ndarray,
    feet_x: dict[str, tuple[float, float]],
    wb: WholeBody | None = None,
) -> dict[str, FootLoad]:
    """Split the balancing ground wrench between the feet in contact at time ``t``.

    ``q, v, a`` are in Pinocchio order; ``feet_x`` maps a foot to its (heel x, toe x).
    """
    fx, fz, my = _base_wrench(biped, q, v, a, wb)
    tt = np.array([t])
    share = {f: float(stance_share(pattern, tt, _LEG_OF[f])[0]) for f in FEET}
    in_contact = [f for f in FEET if share[f] > 0.0]
    force = np.array([fx, 0.0, fz])
    if len(in_contact) == 1:
        (foot,) = in_contact
        return {foot: FootLoad(force, np.array([-my / fz, 0.0, 0.0]))}
    # Double support: vertical force split by the shares, each foot's force pointing from its
    # rolling centre of pressure towards the centre of mass (the leading foot brakes, the
    # trailing one pushes), the fore-aft remainder shared alike; both centres of pressure
    # then shift together so that the moment balances.
    nominal = {}
    for f in FEET:
        heel, toe = feet_x[f]
        prog = pattern.cycle_fraction(tt, _LEG_OF[f])[0] / pattern.stance_fraction
        nominal[f] = heel + (toe - heel) * float(_roll(np.clip(prog, 0.0, 1.0)))
    com = pin.centerOfMass(biped.model, biped.data, q)
    fz_f = {f: share[f] * fz for f in FEET}
    fx_f = {f: fz_f[f] * (com[0] - nominal[f]) / com[2] for f in FEET}
    rest = fx - sum(fx_f.values())
    fx_f = {f: fx_f[f] + share[f] * rest for f in FEET}
    shift = (-my - sum(nominal[f] * fz_f[f] for f in FEET)) / fz
    return {
        f: FootLoad(np.array([fx_f[f], 0.0, fz_f[f]]), np.array([nominal[f] + shift, 0.0, 0.0]))
        for f in FEET
    }


@dataclass(frozen=True)
class TrialSample:
    """Truth at one instant (``COORDINATES`` order for q, qd, qdd, tau)."""

    t: float
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tau: np.ndarray
    loads: dict[str, FootLoad]


def sample_trial(biped: Biped, kin: TrialKinematics, times: np.ndarray) -> list[TrialSample]:
    """Exact coordinates, ground loads and joint torques at ``times``."""
    qs, vs, accs = (kin.coordinates(times, d) for d in (0, 1, 2))
    out = []
    model, data = biped.model, biped.data
    wb = whole_body(biped)
    for i, t in enumerate(times):
        q, v, a = biped.to_pin(qs[i]), biped.to_pin(vs[i]), biped.to_pin(accs[i])
        pin.framesForwardKinematics(model, data, q)
        feet_x = {
            f: (
                float(data.oMf[biped.frame[f"heel_{_LEG_OF[f]}"]].translation[0]),
                float(data.oMf[biped.frame[f"toe_{_LEG_OF[f]}"]].translation[0]),
            )
            for f in FEET
        }
        loads = ground_loads(biped, kin.pattern, float(t), q, v, a, feet_x, wb)
        for f, ld in list(loads.items()):
            y = float(data.oMf[biped.frame[f"sole_{_LEG_OF[f]}"]].translation[1])
            loads[f] = FootLoad(ld.force, np.array([ld.cop[0], y, 0.0]))
        planar = {f: PlanarLoad(ld.force[[0, 2]], ld.cop[[0, 2]]) for f, ld in loads.items()}
        tau = generalized_forces(wb, qs[i], vs[i], accs[i], planar)
        out.append(TrialSample(float(t), qs[i], vs[i], accs[i], tau, loads))
    return out
