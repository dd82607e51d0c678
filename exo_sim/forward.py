"""Forward (direct) simulation of the planar biped with a compliant ground (seed 003).

Seed 003 simulates its 7-segment model (pelvis, two thighs, shanks and feet: the segments of
:func:`~exo_dynamics.model.build_biped`) in direct dynamics, joint torques given, with spring
(C) and damper (R) elements between the feet and the ground. Here: Pinocchio's ABA under
joint torques from a :data:`TorqueLaw` and point contacts at the ``heel`` and ``toe`` frames
of each foot, integrated by fixed-step classical Runge-Kutta (RK4).

Contact at a point with penetration ``d = ground_z - z`` (> 0 in contact) and penetration
rate ``dd = -z'``:

* ``hunt_crossley`` (default): ``F_n = k d^e (1 + 3/2 alpha dd)``, clipped at 0 (no pull);
  continuous at touch-down, so RK4 sees a smooth right-hand side (Hunt & Crossley 1975);
* ``linear``: ``F_n = k d + b dd``, clipped at 0 (the seed's C and R in parallel);
* friction: smooth Coulomb ``F_x = -mu F_n tanh(x' / v_slip)`` along the ground.

Everything is recorded at the state where each step starts: the applied torque, the contact
forces and ABA's acceleration there, so inverse dynamics on the record recovers the torques
to round-off (see tests/exo_sim/test_forward.py). Vectors in :data:`COORDINATES` order.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from exo_core import names
from exo_core.errors import ExoError
from exo_core.names import FEET, JOINTS
from exo_dynamics.model import Biped, foot_points
from exo_sim import profiles

Arr = NDArray[np.float64]
CONTACT_POINTS = ("heel_r", "toe_r", "heel_l", "toe_l")
TorqueLaw = Callable[[float, Arr, Arr], Arr]
"""``(t, q, v) -> joint torques``: q, v in COORDINATES order, 6 torques in JOINTS order."""


class ForwardError(ExoError, ValueError):
    """Raised for invalid simulation settings or a diverging simulation."""


@dataclass(frozen=True)
class GroundContact:
    """Compliant flat ground at height ``ground_z`` (m) acting at each contact point.

    ``stiffness``: N/m^e (Hunt-Crossley) or N/m (linear); ``damping``: alpha in s/m
    (Hunt-Crossley) or b in N s/m (linear); ``friction``: Coulomb mu; ``slip_speed``: m/s of
    the tanh regularisation.
    """

    model: Literal["hunt_crossley", "linear"] = "hunt_crossley"
    stiffness: float = 2.0e6
    damping: float = 1.0
    exponent: float = 1.5
    friction: float = 0.8
    slip_speed: float = 0.05
    ground_z: float = 0.0

    def __post_init__(self) -> None:
        if self.model not in ("hunt_crossley", "linear"):
            raise ForwardError(f"contact model must be hunt_crossley or linear, not {self.model!r}")
        if self.stiffness <= 0 or self.damping < 0 or self.friction < 0 or self.slip_speed <= 0:
            raise ForwardError("contact needs stiffness > 0, damping >= 0, friction >= 0, "
                               "slip_speed > 0")

    def force(self, position: Arr, velocity: Arr) -> Arr:
        """World force (3,) of the ground on a point at ``position`` moving at ``velocity``."""
        d = self.ground_z - position[2]
        if d <= 0.0:
            return np.zeros(3)
        dd = -velocity[2]
        if self.model == "hunt_crossley":
            fn = self.stiffness * d**self.exponent * (1.0 + 1.5 * self.damping * dd)
        else:
            fn = self.stiffness * d + self.damping * dd
        fn = max(fn, 0.0)
        fx = -self.friction * fn * np.tanh(velocity[0] / self.slip_speed)
        return np.array([fx, 0.0, fn])

    def static_depth(self, load: float) -> float:
        """Penetration (m) at which one point carries ``load`` (N) at rest."""
        if self.model == "hunt_crossley":
            return float((load / self.stiffness) ** (1.0 / self.exponent))
        return load / self.stiffness


@dataclass
class Record:
    """A simulated motion, sampled where each RK4 step starts (COORDINATES order).

    ``tau``: generalized forces applied (pelvis entries 0); ``a``: ABA's acceleration at the
    sample; ``forces``/``points``: world force on and position of each contact point;
    ``wrenches``: per foot, the summed contact force and its moment about the world origin in
    world axes (the form :func:`~exo_dynamics.inverse_dynamics.rnea_with_loads` takes).
    """

    t: Arr
    q: Arr
    v: Arr
    a: Arr
    tau: Arr
    forces: dict[str, Arr] = field(default_factory=dict)
    points: dict[str, Arr] = field(default_factory=dict)
    wrenches: dict[str, Arr] = field(default_factory=dict)


class ForwardDynamics:
    """Direct dynamics of a :class:`~exo_dynamics.model.Biped` on a compliant ground."""

    def __init__(self, biped: Biped, contact: GroundContact | None = None) -> None:
        self.biped = biped
        self.contact = contact or GroundContact()
        self._data = biped.model.createData()  # own data: leaves biped.data to its users
        self._jid = {f"{p}_{s}": biped.foot_joint[f"foot_{s}"]
                     for s in ("r", "l") for p in ("heel", "toe")}
        self._joint_idx = np.array([biped.idx[j] for j in JOINTS])

    def contact_state(self, q: Arr, v: Arr) -> tuple[dict[str, Arr], dict[str, Arr]]:
        """Positions and ground forces of the contact points at Pinocchio ``q``, ``v``."""
        model, data = self.biped.model, self._data
        pin.forwardKinematics(model, data, q, v)
        pin.updateFramePlacements(model, data)
        points, forces = {}, {}
        for name in CONTACT_POINTS:
            fid = self.biped.frame[name]
            p = data.oMf[fid].translation.copy()
            vel = pin.getFrameVelocity(model, data, fid, pin.LOCAL_WORLD_ALIGNED).linear
            points[name], forces[name] = p, self.contact.force(p, vel)
        return points, forces

    def acceleration(self, q: Arr, v: Arr, tau: Arr) -> tuple[Arr, dict[str, Arr], dict[str, Arr]]:
        """ABA acceleration (Pinocchio order) with the contact forces; also points, forces."""
        points, forces = self.contact_state(q, v)
        model, data = self.biped.model, self._data
        fext = pin.StdVec_Force()
        for _ in range(model.njoints):
            fext.append(pin.Force.Zero())
        for name, f in forces.items():
            if not f.any():
                continue
            jid = self._jid[name]
            w = pin.Force(f, _cross(points[name], f))  # at the world origin, world axes
            fext[jid] = fext[jid] + data.oMi[jid].actInv(w)
        return pin.aba(model, data, q, v, tau, fext).copy(), points, forces

    def simulate(self, q0: Sequence[float], v0: Sequence[float], torque: TorqueLaw,
                 duration: float, dt: float = 1e-4) -> Record:
        """Integrate from ``q0``, ``v0`` (COORDINATES order) for ``duration`` s by RK4 at ``dt``."""
        if dt <= 0 or duration <= 0:
            raise ForwardError("dt and duration must be positive")
        b = self.biped
        steps = round(duration / dt)
        q, v = b.to_pin(np.asarray(q0, dtype=float)), b.to_pin(np.asarray(v0, dtype=float))

        def tau_of(t: float, q: Arr, v: Arr) -> Arr:
            joints = np.asarray(torque(t, b.from_pin(q), b.from_pin(v)), dtype=float)
            out = np.zeros(b.model.nv)
            out[self._joint_idx] = joints
            return out

        def rhs(t: float, q: Arr, v: Arr) -> Arr:
            return self.acceleration(q, v, tau_of(t, q, v))[0]

        rows: dict[str, list[Arr]] = {k: [] for k in ("q", "v", "a", "tau")}
        pts: dict[str, list[Arr]] = {k: [] for k in CONTACT_POINTS}
        frc: dict[str, list[Arr]] = {k: [] for k in CONTACT_POINTS}
        for k in range(steps + 1):
            t = k * dt
            tau = tau_of(t, q, v)
            a1, p, f = self.acceleration(q, v, tau)
            for key, val in (("q", q), ("v", v), ("a", a1), ("tau", tau)):
                rows[key].append(b.from_pin(val))
            for name in CONTACT_POINTS:
                pts[name].append(p[name])
                frc[name].append(f[name])
            if not (np.all(np.isfinite(a1)) and np.abs(v).max() < 1e3):
                raise ForwardError(f"simulation diverged at t = {t:.4f} s: reduce dt")
            if k == steps:
                break
            v1 = v
            q2, v2 = q + 0.5 * dt * v1, v + 0.5 * dt * a1
            a2 = rhs(t + 0.5 * dt, q2, v2)
            q3, v3 = q + 0.5 * dt * v2, v + 0.5 * dt * a2
            a3 = rhs(t + 0.5 * dt, q3, v3)
            q4, v4 = q + dt * v3, v + dt * a3
            a4 = rhs(t + dt, q4, v4)
            q = q + dt / 6.0 * (v1 + 2 * v2 + 2 * v3 + v4)
            v = v + dt / 6.0 * (a1 + 2 * a2 + 2 * a3 + a4)
        arr = {key: np.array(val) for key, val in rows.items()}
        rec = Record(
            t=np.arange(len(rows["q"]), dtype=float) * dt, q=arr["q"], v=arr["v"], a=arr["a"],
            tau=arr["tau"],
            forces={n: np.array(x) for n, x in frc.items()},
            points={n: np.array(x) for n, x in pts.items()},
        )
        rec.wrenches = foot_wrenches(rec.points, rec.forces)
        return rec


def _cross(r: Arr, f: Arr) -> Arr:
    """``r x f`` for 3-vectors (np.cross is slow on single vectors)."""
    return np.array([r[1] * f[2] - r[2] * f[1], r[2] * f[0] - r[0] * f[2],
                     r[0] * f[1] - r[1] * f[0]])


def foot_wrenches(points: dict[str, Arr], forces: dict[str, Arr]) -> dict[str, Arr]:
    """Per foot (n, 6): summed heel and toe force and moment about the world origin."""
    out = {}
    for foot in FEET:
        side = foot[-1]
        w = np.zeros((len(forces[f"heel_{side}"]), 6))
        for p in ("heel", "toe"):
            f, r = forces[f"{p}_{side}"], points[f"{p}_{side}"]
            w[:, :3] += f
            w[:, 3:] += np.cross(r, f)
        out[foot] = w
    return out


def pd_hold(q_ref: Sequence[float] | Callable[[float], Arr], kp: float | Sequence[float],
            kd: float | Sequence[float], feedforward: Sequence[float] | None = None) -> TorqueLaw:
    """Joint PD law ``tau = ff + kp (q_ref - q) - kd v`` on the six joints (JOINTS order).

    ``q_ref``: a COORDINATES vector (pelvis entries ignored) or a function of time returning
    the six joint references (a smooth reference keeps the motion smooth).
    """
    fixed = None if callable(q_ref) else np.asarray(q_ref, dtype=float)[3:]
    kp_, kd_ = np.broadcast_to(kp, 6).astype(float), np.broadcast_to(kd, 6).astype(float)
    ff = np.zeros(6) if feedforward is None else np.asarray(feedforward, dtype=float)

    def law(t: float, q: Arr, v: Arr) -> Arr:
        ref = fixed if fixed is not None else np.asarray(q_ref(t), dtype=float)  # type: ignore[operator]
        return ff + kp_ * (ref - q[3:]) - kd_ * v[3:]

    return law


def min_jerk(start: Sequence[float], end: Sequence[float], duration: float,
             ) -> Callable[[float], Arr]:
    """Minimum-jerk path from ``start`` to ``end`` over ``duration`` s, held after."""

    def path(t: float) -> Arr:
        return profiles.min_jerk(t, 0.0, duration, start, end)[0]

    return path


def standing_start(biped: Biped, contact: GroundContact, joints: Sequence[float] = (0.0,) * 6,
                   ) -> Arr:
    """COORDINATES vector standing on both feet with ``joints``, each contact point pressed to
    its share (a quarter) of the body weight at rest; pelvis_x 0, pelvis_tilt 0.
    """
    q = np.zeros(9)
    q[3:] = joints
    qp = biped.to_pin(q)
    lowest = min(p[2] for name, p in foot_points(biped, qp).items()
                 if name.split("_")[0] in ("heel", "toe"))
    weight = sum(i.mass for i in biped.model.inertias) * names.GRAVITY
    q[1] = contact.ground_z - lowest - contact.static_depth(weight / 4)
    return q
