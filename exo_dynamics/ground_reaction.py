"""Ground reaction from the floating-base dynamics, split between the feet, and joint torques
with a linearised uncertainty: joint torques through the whole gait cycle without plates.

Method and sources: ``docs/methods.md`` (Ground reaction without plates).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from exo_core.errors import ExoError
from exo_core.names import BASE, FEET
from exo_dynamics.contact import FootLoad
from exo_dynamics.model import Biped

_K1 = float(np.exp(4.0 / 9.0))
_K2 = _K1 * float(np.exp(-16.0 / 9.0)) / 2.0
_ROWS = [0, 2, 4]  # linear x, linear z, angular y of a 6-vector spatial force/velocity
_SIDE = {"foot_r": "r", "foot_l": "l"}
TIMING_STD = 0.02  # s: heel-strike / toe-off timing error of kinematic event detection
COP_STD = 0.02  # m: relative placement of the two nominal COPs in double support


class GroundReactionError(ExoError, ValueError):
    """Raised when the inputs cannot give a ground reaction (e.g. no contact information)."""


def sta_vertical(tau: np.ndarray | float) -> np.ndarray:
    """Ren et al. (2008) STA for the trailing foot's vertical force (and other components):
    ``exp(-(2 tau)^3)``; tau in [0, 1] is the progress through double support.
    """
    x = np.clip(np.asarray(tau, float), 0.0, 1.0)
    return np.exp(-((2.0 * x) ** 3))


def sta_anterior(tau: np.ndarray | float) -> np.ndarray:
    """Ren et al. (2008) STA for the trailing foot's anterior force (1 at 0, 0 at 1)."""
    x = np.clip(np.asarray(tau, float), 0.0, 1.0)
    return _K1 * np.exp(-((2.0 * (x - 1.0 / 3.0)) ** 2)) - 2.0 * _K2 * x


def smoothstep_share(tau: np.ndarray | float) -> np.ndarray:
    """Trailing foot's share of the current vertical force, ``1 - 3 tau^2 + 2 tau^3`` (split
    ``vpp``): not a published rule but the shape measured on OpenSim's subject01 walk (RMS
    0.04 from its three double supports, Ren's vertical STA 0.12; see
    ``validation.opensim_subject01.double_support_share``).
    """
    x = np.clip(np.asarray(tau, float), 0.0, 1.0)
    return 1.0 - x * x * (3.0 - 2.0 * x)


def _sta_slope(tau: float) -> float:
    """d/dtau of :func:`sta_vertical`."""
    x = float(np.clip(tau, 0.0, 1.0))
    return float(-24.0 * x * x * np.exp(-((2.0 * x) ** 3)))


@dataclass(frozen=True)
class ContactInterval:
    """One stance of one foot: heel strike ``start`` to toe off ``end`` (s, may be +-inf)."""

    foot: str
    start: float
    end: float

    def contains(self, t: float) -> bool:
        """True while the foot is in contact at ``t``."""
        return self.start <= t < self.end


def intervals_from_events(events: Iterable[tuple[str, str, float]]) -> list[ContactInterval]:
    """Stance intervals from ``(foot, kind, time)`` events, kind ``heel_strike``/``toe_off``.

    A foot whose first event is a toe off was in stance from ``-inf``; a last heel strike
    without toe off stays in stance to ``+inf``. Repeated kinds keep the first heel strike and
    the last toe off of a run.
    """
    out: list[ContactInterval] = []
    per: dict[str, list[tuple[float, str]]] = {}
    for foot, kind, t in events:
        if kind in ("heel_strike", "toe_off"):
            per.setdefault(foot, []).append((float(t), kind))
    for foot, evs in per.items():
        start: float | None = None
        first = True
        for t, kind in sorted(evs):
            if kind == "heel_strike":
                if start is None:
                    start = t
            else:
                if start is not None:
                    out.append(ContactInterval(foot, start, t))
                elif first:
                    out.append(ContactInterval(foot, -np.inf, t))
                elif out and out[-1].foot == foot:
                    out[-1] = ContactInterval(foot, out[-1].start, t)
                start = None
            first = False
        if start is not None:
            out.append(ContactInterval(foot, start, np.inf))
    return sorted(out, key=lambda c: (c.start, c.foot))


@dataclass(frozen=True)
class Support:
    """The contact plan of one frame.

    Single support: ``feet`` has one foot. Double support: ``feet = (trail, lead)``, ``tau``
    the progress through it, ``trail_force`` the STA force (Fx, Fz) of the trailing foot,
    ``s_trail``/``s_lead`` the nominal COP fractions along heel -> toe, ``share_std`` the
    contact-assumption std of the trailing foot's share of the total force and
    ``trail_force_var`` the variance (Fx, Fz) it inherits from the total at the heel strike.
    """

    feet: tuple[str, ...]
    tau: float = np.nan
    trail_force: tuple[float, float] = (0.0, 0.0)
    s_trail: float = 1.0
    s_lead: float = 0.0
    share_std: float = 0.0
    trail_force_var: tuple[float, float] = (0.0, 0.0)
    alt_trail_force: tuple[float, float] | None = None  # the other rule's, for the std
    toward_com: bool = False  # fore-aft forces from the VPP rule (trail_force[0] unused)
    s_single: float | None = None  # rolling COP fraction in single support (None: from My)
    fixed_cop: bool = False  # double support: nominal COPs kept, not shifted to meet My
    cop_offsets: tuple[float, float] = (0.0, 0.0)  # m added to the rolling COPs (FEET order)

    @property
    def double(self) -> bool:
        """True in double support."""
        return len(self.feet) == 2


@dataclass
class FrameKinematics:
    """What the split needs from one configuration: base map, foot Jacobians, foot points."""

    s_inv: np.ndarray  # (3, 3): total planar wrench = s_inv @ RNEA_base
    jac: dict[str, np.ndarray]  # foot -> (6, nv) world Jacobian of its ankle joint
    heel_x: dict[str, float]
    toe_x: dict[str, float]
    sole_y: dict[str, float]
    lowest_z: dict[str, float] = field(default_factory=dict)
    com: tuple[float, float] = (0.0, 1.0)  # centre of mass x, z (m, world)


def frame_kinematics(biped: Biped, q: np.ndarray) -> FrameKinematics:
    """Jacobians and foot points at Pinocchio configuration ``q``."""
    model, data = biped.model, biped.data
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    base = [biped.idx[c] for c in BASE]
    jac = {
        f: pin.getJointJacobian(model, data, biped.foot_joint[f], pin.ReferenceFrame.WORLD)
        for f in FEET
    }
    sub = jac[FEET[0]][np.ix_(_ROWS, base)].T
    pts = {n: data.oMf[fid].translation for n, fid in biped.frame.items()}
    heel = {f: float(pts[f"heel_{_SIDE[f]}"][0]) for f in FEET}
    toe = {f: float(pts[f"toe_{_SIDE[f]}"][0]) for f in FEET}
    sole_y = {f: float(pts[f"sole_{_SIDE[f]}"][1]) for f in FEET}
    low = {
        f: float(min(pts[f"heel_{_SIDE[f]}"][2], pts[f"toe_{_SIDE[f]}"][2])) for f in FEET
    }
    com = pin.centerOfMass(model, data, q)
    return FrameKinematics(
        np.linalg.inv(sub), jac, heel, toe, sole_y, low, (float(com[0]), float(com[2]))
    )


def base_wrench(biped: Biped, kin: FrameKinematics, rnea: np.ndarray) -> np.ndarray:
    """Planar total ground wrench (Fx, Fz, My about the world origin) from the free RNEA."""
    return kin.s_inv @ rnea[[biped.idx[c] for c in BASE]]


def split(
    w: np.ndarray, support: Support, kin: FrameKinematics, cop_shift: float = 0.0
) -> dict[str, FootLoad]:
    """Per-foot loads from the total planar wrench ``w`` and the frame's contact plan.

    ``cop_shift`` moves the leading nominal COP (m; for the uncertainty only).
    """
    fx, fz, my = (float(x) for x in w)
    fz_safe = fz if abs(fz) > 1e-6 else 1e-6
    if not support.double:
        (foot,) = support.feet
        x = -my / fz_safe
        if support.s_single is not None:
            x = kin.heel_x[foot] + support.s_single * (kin.toe_x[foot] - kin.heel_x[foot])
            x += support.cop_offsets[FEET.index(foot)]
        if support.toward_com:  # the force points at the centre of mass
            xc, zc = kin.com
            fx = fz * (xc - x) / zc
        point = np.array([x, kin.sole_y[foot], 0.0])
        return {foot: FootLoad(np.array([fx, 0.0, fz]), point)}
    trail, lead = support.feet
    fz_t = float(np.clip(support.trail_force[1], 0.0, max(fz, 0.0)))
    fx_t = float(support.trail_force[0])
    force = {trail: (fx_t, fz_t), lead: (fx - fx_t, fz - fz_t)}
    nominal = {
        f: kin.heel_x[f] + s * (kin.toe_x[f] - kin.heel_x[f])
        for f, s in ((trail, support.s_trail), (lead, support.s_lead))
    }
    nominal[lead] += cop_shift
    shift = (-my - sum(nominal[f] * force[f][1] for f in (trail, lead))) / fz_safe
    if support.fixed_cop:
        shift = 0.0
        for f in (trail, lead):
            nominal[f] += support.cop_offsets[FEET.index(f)]
    cop = {f: nominal[f] + shift for f in (trail, lead)}
    if support.toward_com:  # each force points at the centre of mass, the rest by Fz share
        xc, zc = kin.com
        fx_f = {f: force[f][1] * (xc - cop[f]) / zc for f in (trail, lead)}
        rest = fx - sum(fx_f.values())
        force = {f: (float(fx_f[f] + rest * force[f][1] / fz_safe), force[f][1]) for f in force}
    return {
        f: FootLoad(
            np.array([force[f][0], 0.0, force[f][1]]), np.array([cop[f], kin.sole_y[f], 0.0])
        )
        for f in (trail, lead)
    }


def _torques(
    biped: Biped, rnea: np.ndarray, kin: FrameKinematics, loads: dict[str, FootLoad]
) -> np.ndarray:
    """Generalized forces (Pinocchio order) with the feet's loads: RNEA - sum J^T f."""
    tau = rnea.copy()
    for f, ld in loads.items():
        tau -= kin.jac[f].T @ ld.wrench
    return tau


@dataclass(frozen=True)
class FrameResult:
    """One frame: torques and their std (``COORDINATES`` order), total wrench, foot loads."""

    tau: np.ndarray
    tau_std: np.ndarray
    tau_std_kinematics: np.ndarray  # the joint-state part of tau_std
    wrench: np.ndarray
    wrench_std: np.ndarray
    loads: dict[str, FootLoad]


def frame_torques(
    biped: Biped,
    q: np.ndarray,
    qd: np.ndarray,
    qdd: np.ndarray,
    support: Support,
    var: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
    eps: float = 1e-6,
    wrench: np.ndarray | None = None,
) -> FrameResult:
    """Torques of one frame (q, qd, qdd in ``COORDINATES`` order) and their uncertainty.

    ``var``: variances of q, qd, qdd (``COORDINATES`` order; NaN or None = no kinematic term).
    """
    model, data = biped.model, biped.data
    qp, vp, ap = biped.to_pin(q), biped.to_pin(qd), biped.to_pin(qdd)
    d_q, d_v, d_a = pin.computeRNEADerivatives(model, data, qp, vp, ap)
    rnea = pin.rnea(model, data, qp, vp, ap).copy()
    d_q, d_v = d_q.copy(), d_v.copy()
    d_a = np.triu(d_a) + np.triu(d_a, 1).T
    kin = frame_kinematics(biped, qp)
    w = base_wrench(biped, kin, rnea) if wrench is None else np.asarray(wrench, float)
    loads = split(w, support, kin)
    tau = _torques(biped, rnea, kin, loads)
    n = model.nv

    def g(r: np.ndarray, k: FrameKinematics, sup: Support = support, shift: float = 0.0):
        return _torques(biped, r, k, split(base_wrench(biped, k, r), sup, k, shift))

    # dG/dr = I + dh/dw S^-1 E_base (G = r + h(w(r)), h piecewise linear) and dG/dq at fixed r.
    base = [biped.idx[c] for c in BASE]
    dh_dw = np.empty((n, 3))
    for i in range(3):
        dw = np.zeros(3)
        dw[i] = 1.0
        dh_dw[:, i] = _torques(biped, np.zeros(n), kin, split(w + dw, support, kin)) - (
            tau - rnea
        )
    g_r = np.eye(n)
    g_r[:, base] += dh_dw @ kin.s_inv
    # g() splits the wrench of the dynamics; with a given (filtered) wrench its differences
    # are taken from its own value here, not from tau.
    tau0 = tau if wrench is None else g(rnea, kin)
    g_q = np.empty((n, n))
    for i in range(n):
        dq = np.zeros(n)
        dq[i] = eps
        g_q[:, i] = (g(rnea, frame_kinematics(biped, qp + dq)) - tau0) / eps
    var_tau = np.zeros(n)
    w_var = np.zeros(3)
    if var is not None and all(np.all(np.isfinite(x)) for x in var):
        jq = g_q + g_r @ d_q
        jv = g_r @ d_v
        ja = g_r @ d_a
        vq, vv, va = (biped.to_pin(np.asarray(x, float)) for x in var)
        var_tau = jq**2 @ vq + jv**2 @ vv + ja**2 @ va
        w_q, w_v, w_a = (kin.s_inv @ m[base] for m in (d_q, d_v, d_a))
        w_var = w_q**2 @ vq + w_v**2 @ vv + w_a**2 @ va
    var_kin = var_tau.copy()
    if support.double:
        # STA force inherited from the heel strike, shares uncertain, nominal COP placement.
        for comp, fvar in enumerate(support.trail_force_var):
            if fvar > 0:
                tf = list(support.trail_force)
                tf[comp] += 1.0
                sens = g(rnea, kin, _with(support, trail_force=tuple(tf))) - tau0
                var_tau += sens**2 * fvar
        if support.share_std > 0:
            tf_share = (
                support.trail_force[0] + support.share_std * w[0],
                support.trail_force[1] + support.share_std * w[1],
            )
            var_tau += (g(rnea, kin, _with(support, trail_force=tf_share)) - tau0) ** 2
        var_tau += (g(rnea, kin, support, COP_STD) - tau0) ** 2
        if support.alt_trail_force is not None:  # rule ambiguity: anterior split unknown
            alt = _with(support, trail_force=support.alt_trail_force, toward_com=False)
            var_tau += (g(rnea, kin, alt) - tau0) ** 2
    return FrameResult(
        biped.from_pin(tau),
        biped.from_pin(np.sqrt(var_tau)),
        biped.from_pin(np.sqrt(var_kin)),
        w,
        np.sqrt(w_var),
        loads,
    )


def _with(s: Support, **kw: object) -> Support:
    fields = {**s.__dict__, **kw}
    return Support(**fields)


def _contact_at(intervals: Sequence[ContactInterval], t: float) -> list[ContactInterval]:
    return [c for c in intervals if c.contains(t)]


def cop_fraction(kin: FrameKinematics, w: np.ndarray, foot: str) -> float:
    """Single-support COP of wrench ``w`` as a fraction of ``foot``'s heel -> toe line."""
    fz = float(w[1])
    if fz <= 1e-6:
        return 0.5
    length = kin.toe_x[foot] - kin.heel_x[foot]
    if not length:
        return 0.5
    return float(np.clip((-float(w[2]) / fz - kin.heel_x[foot]) / length, 0.0, 1.0))


def double_support(
    trail: str,
    lead: str,
    tau: float,
    t_ds: float,
    w_hs: np.ndarray,
    var_hs: np.ndarray,
    w_now: np.ndarray,
    s_trail0: float,
    s_lead1: float,
    rule: str = "vpp",
    timing_std: float = TIMING_STD,
) -> Support:
    """The contact plan of a double-support frame (offline and live).

    ``tau``: progress through double support (``t_ds`` s long, from the leading heel strike);
    ``w_hs``/``var_hs``: total wrench and its variance at that heel strike; ``w_now``: the
    frame's total wrench; ``s_trail0``: trailing COP fraction at the heel strike; ``s_lead1``:
    leading COP fraction at the trailing toe off.
    """
    ren = (float(w_hs[0] * sta_anterior(tau)), float(w_hs[1] * sta_vertical(tau)))
    # "ren_vertical": the vertical STA share applied to the whole force vector
    share = float(np.clip(w_hs[1] * sta_vertical(tau) / max(float(w_now[1]), 1e-6), 0, 1))
    prop = (float(share * w_now[0]), float(share * w_now[1]))
    x = float(np.clip(tau, 0.0, 1.0))
    shape, slope = float(sta_vertical(x)), _sta_slope(x)
    if rule == "ren":
        trail_force, alt = ren, prop
        f_var = (
            float(var_hs[0] * sta_anterior(tau) ** 2),
            float(var_hs[1] * sta_vertical(tau) ** 2),
        )
    elif rule == "ren_vertical":
        trail_force, alt = prop, ren
        f_var = (0.0, float(var_hs[1] * sta_vertical(tau) ** 2))
    else:  # "vpp": smoothstep share of the current vertical force, fore-aft in split()
        shape, slope = float(smoothstep_share(x)), -6.0 * x * (1.0 - x)
        trail_force = (float(shape * w_now[0]), float(shape * w_now[1]))
        alt, f_var = ren, (0.0, 0.0)
    share_std = float(np.hypot(abs(shape - (1.0 - x)), slope * timing_std / t_ds))
    return Support(
        (trail, lead),
        tau,
        trail_force,
        s_trail0 + (1.0 - s_trail0) * x,
        s_lead1 * x,
        share_std,
        f_var,
        alt,
        rule == "vpp",
    )


def lowest_foot(kin: FrameKinematics) -> str:
    """The foot whose lowest point is lowest (the support when contact is unknown)."""
    return min(FEET, key=lambda f: kin.lowest_z[f])


def plan_support(
    times: np.ndarray,
    wrenches: np.ndarray,
    kins: Sequence[FrameKinematics],
    intervals: Sequence[ContactInterval],
    wrench_var: np.ndarray | None = None,
    timing_std: float = TIMING_STD,
    rule: str = "vpp",
    cop: str = "moment",
    fore_aft: str = "dynamics",
    cop_offset: Mapping[str, float] | None = None,
) -> list[Support]:
    """Contact plan of every frame (offline: uses hindsight for t_to and the COPs).

    ``cop``: ``moment`` puts the single-support COP where the total moment says and shifts
    the double-support COPs to meet it; ``rolling`` rolls each COP along its foot with the
    stance progress (:func:`rolling_fraction`) and leaves the moment to the pelvis residual.
    ``fore_aft``: ``dynamics`` gives a single-support foot the whole fore-aft force of the
    dynamics; ``toward_com`` (with ``rolling``) points its force from the COP at the centre of
    mass, as the ``vpp`` split does in double support, so doubly differentiated horizontal
    motion does not enter. ``cop_offset`` (with ``rolling``): m added to each foot's rolling
    COP (e.g. :func:`foot_cop_offsets`).

    ``wrenches`` (T, 3): total planar wrench per frame; ``kins``: per-frame kinematics;
    ``intervals``: stance intervals. A frame with no foot in contact (detection gap) puts the
    load on the foot whose lowest point is lowest.
    """
    times = np.asarray(times, float)
    if wrench_var is None:
        wrench_var = np.zeros_like(wrenches)
    offsets = cop_offset or {}
    offs = (float(offsets.get(FEET[0], 0.0)), float(offsets.get(FEET[1], 0.0)))

    def at(t: float, arr: np.ndarray) -> np.ndarray:
        return np.array([np.interp(t, times, arr[:, j]) for j in range(arr.shape[1])])

    def frame(t: float) -> int:
        return int(np.clip(np.searchsorted(times, t), 0, len(times) - 1))

    out: list[Support] = []
    for k, t in enumerate(times):
        cs = _contact_at(intervals, float(t))
        if not cs:
            out.append(Support((lowest_foot(kins[k]),)))
            continue
        if len(cs) == 1 or cs[0].foot == cs[1].foot:
            sup = Support((cs[0].foot,))
            roll = cop == "rolling"
            out.append(_rolling(sup, cs, float(t), fore_aft == "toward_com", offs) if roll else sup)
            continue
        lead_c, trail_c = sorted(cs[:2], key=lambda c: -c.start)
        t_hs = lead_c.start if np.isfinite(lead_c.start) else float(times[0])
        t_to = trail_c.end if np.isfinite(trail_c.end) else float(times[-1])
        t_ds = max(t_to - t_hs, 1e-3)
        k_hs, k_to = frame(t_hs), frame(t_to)
        sup = double_support(
            trail_c.foot,
            lead_c.foot,
            float((t - t_hs) / t_ds),
            t_ds,
            at(t_hs, wrenches),
            at(t_hs, wrench_var),
            wrenches[k],
            cop_fraction(kins[k_hs], wrenches[k_hs], trail_c.foot),
            cop_fraction(kins[k_to], wrenches[k_to], lead_c.foot),
            rule,
            timing_std,
        )
        out.append(_rolling(sup, cs, float(t), offsets=offs) if cop == "rolling" else sup)
    return out


ROLLING_KNOTS = (
    (0.0, 0.05, 0.15, 0.25, 0.35, 0.45, 0.55, 0.65, 0.75, 0.85, 0.95, 1.0),
    (-0.10, -0.07, 0.11, 0.23, 0.29, 0.30, 0.28, 0.29, 0.33, 0.43, 0.57, 0.62),
)
"""COP fraction along the heel -> toe line against stance progress (``cop: rolling``): the
median of both feet of CapacitiveSensingDataset subjects 01-03 (real treadmill walks, belt COP
against the chain EKF's feet; the development set, see docs/wearable_real_data.md)."""


def rolling_fraction(progress: float) -> float:
    """Nominal COP fraction along heel -> toe at ``progress`` (0 = heel strike, 1 = toe
    off) of a stance.
    """
    return float(np.interp(progress, *ROLLING_KNOTS))


def _stance_progress(c: ContactInterval, t: float) -> float | None:
    if not (np.isfinite(c.start) and np.isfinite(c.end)) or c.end <= c.start:
        return None
    return float(np.clip((t - c.start) / (c.end - c.start), 0.0, 1.0))


def _rolling(sup: Support, cs: Sequence[ContactInterval], t: float,
             toward_com: bool = False, offsets: tuple[float, float] = (0.0, 0.0)) -> Support:
    """``sup`` with rolling COPs from the stance progress of its contact intervals (and, with
    ``toward_com``, a single-support fore-aft force pointing from the COP at the COM).
    """
    by_foot = {c.foot: c for c in cs}
    if not sup.double:
        c = by_foot.get(sup.feet[0])
        p = None if c is None else _stance_progress(c, t)
        if p is None:
            return sup
        return _with(sup, s_single=rolling_fraction(p), toward_com=toward_com,
                     cop_offsets=offsets)
    trail, lead = sup.feet
    pt, pl = _stance_progress(by_foot[trail], t), _stance_progress(by_foot[lead], t)
    if pt is None or pl is None:
        return sup
    return _with(sup, s_trail=rolling_fraction(pt), s_lead=rolling_fraction(pl), fixed_cop=True,
                 cop_offsets=offsets)


DS_DEFAULT = 0.12  # s: double-support duration assumed live until one has been seen
S_LEAD_DEFAULT = 0.2  # leading COP fraction at toe off assumed live until one has been seen


@dataclass
class CausalSupport:
    """The live contact plan: :func:`plan_support` without hindsight.

    Feed heel strikes and toe offs as they are detected (:meth:`event`, with the time they
    happened) and every frame (:meth:`frame`, after its events). A double support's duration
    is predicted by the previous one's (``DS_DEFAULT`` at first; ``tau`` is clipped at 1 until
    the toe off is detected) and the leading COP at toe off likewise (``S_LEAD_DEFAULT``); the
    trailing COP and total wrench at the heel strike come from the frames kept (``history``
    s). When the other foot's first toe off is seen, a foot never seen to strike counts as
    in contact from the start (offline: from ``-inf``) until its first heel strike; with no
    foot in contact the lowest one carries.
    """

    rule: str = "vpp"
    timing_std: float = TIMING_STD
    history: float = 1.0
    stance: dict[str, float] = field(default_factory=dict)  # foot -> heel-strike time
    swing: set[str] = field(default_factory=set)
    t_ds: float = DS_DEFAULT
    s_lead1: float = S_LEAD_DEFAULT
    _ds: tuple[str, str, float] | None = None  # (trail, lead, t_hs) of the open double support
    _lead_at: tuple[float, str] | None = None  # (toe-off time, leading foot) to read
    _frames: deque[tuple[float, np.ndarray, np.ndarray, dict[str, float]]] = field(
        default_factory=deque
    )

    def event(self, foot: str, kind: str, when: float) -> None:
        """A detected ``heel_strike`` or ``toe_off`` of ``foot`` that happened at ``when``."""
        assumed = self.stance.get(foot) == -np.inf  # in contact by assumption only
        if kind == "heel_strike" and (foot not in self.stance or assumed):
            others = [f for f in self.stance if f != foot]
            self.stance[foot] = when
            self.swing.discard(foot)
            if others:
                self._ds = (others[0], foot, when)
        elif kind == "toe_off" and (foot in self.stance or foot not in self.swing):
            ds = self._ds
            if ds is not None and ds[0] == foot and when > ds[2]:
                self.t_ds = when - ds[2]
                self._lead_at = (when, ds[1])  # its COP from the first frame at or after
            self._ds = None if ds is not None and foot in ds[:2] else ds
            self.stance.pop(foot, None)
            self.swing.add(foot)
            if not self.stance and len(self.swing) < len(FEET):
                # the other foot, never seen, must carry: in contact from the start
                (other,) = [f for f in FEET if f not in self.swing]
                self.stance[other] = -np.inf

    def frame(
        self, t: float, w: np.ndarray, w_var: np.ndarray, kin: FrameKinematics
    ) -> Support:
        """The contact plan of the frame at ``t`` (total wrench ``w``, its variance)."""
        cops = {f: cop_fraction(kin, w, f) for f in FEET}
        self._frames.append((t, np.asarray(w, float), np.asarray(w_var, float), cops))
        while self._frames and t - self._frames[0][0] > self.history:
            self._frames.popleft()
        if self._lead_at is not None and self._frames[-1][0] >= self._lead_at[0]:
            self.s_lead1 = self._cop_at(*self._lead_at)
            self._lead_at = None
        if self._ds is not None:
            trail, lead, t_hs = self._ds
            w0, v0 = self._at(t_hs)
            return double_support(
                trail,
                lead,
                float((t - t_hs) / self.t_ds),
                self.t_ds,
                w0,
                v0,
                w,
                self._cop_at(t_hs, trail),
                self.s_lead1,
                self.rule,
                self.timing_std,
            )
        if len(self.stance) >= 1:
            return Support((next(iter(self.stance)),))
        return Support((lowest_foot(kin),))

    def _at(self, when: float) -> tuple[np.ndarray, np.ndarray]:
        ts = np.array([f[0] for f in self._frames])
        w = np.array([f[1] for f in self._frames])
        v = np.array([f[2] for f in self._frames])

        def interp(a: np.ndarray) -> np.ndarray:
            return np.array([np.interp(when, ts, a[:, j]) for j in range(a.shape[1])])

        return interp(w), interp(v)

    def _cop_at(self, when: float, foot: str) -> float:
        """COP fraction on ``foot`` of the first kept frame at or after ``when`` (else the
        last one).
        """
        for t, _, _, cops in self._frames:
            if t >= when:
                return cops[foot]
        return self._frames[-1][3][foot] if self._frames else 0.5


@dataclass
class GroundReactionResult:
    """Per-frame torques and std (``COORDINATES`` order), total wrench, loads, contact plan."""

    t: np.ndarray
    tau: np.ndarray
    tau_std: np.ndarray
    tau_std_kinematics: np.ndarray
    wrench: np.ndarray  # (T, 3): Fx, Fz, My at the world origin
    wrench_std: np.ndarray
    loads: list[dict[str, FootLoad]]
    support: list[Support]


def frame_wrench(
    biped: Biped,
    q: np.ndarray,
    qd: np.ndarray,
    qdd: np.ndarray,
    var: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> tuple[FrameKinematics, np.ndarray, np.ndarray]:
    """One frame's kinematics, total ground wrench and its variance (zero without ``var``;
    arrays in ``COORDINATES`` order).
    """
    model, data = biped.model, biped.data
    qp, vp, ap = biped.to_pin(q), biped.to_pin(qd), biped.to_pin(qdd)
    rnea = pin.rnea(model, data, qp, vp, ap).copy()
    kin = frame_kinematics(biped, qp)
    w = base_wrench(biped, kin, rnea)
    w_var = np.zeros(3)
    if var is not None and np.all(np.isfinite(var)):
        base = [biped.idx[c] for c in BASE]
        d_q, d_v, d_a = pin.computeRNEADerivatives(model, data, qp, vp, ap)
        d_a = np.triu(d_a) + np.triu(d_a, 1).T
        vs = [biped.to_pin(np.asarray(x, float)) for x in var]
        w_var = sum(
            (kin.s_inv @ m[base]) ** 2 @ vv for m, vv in zip((d_q, d_v, d_a), vs, strict=True)
        )
    return kin, w, np.asarray(w_var, float)


def estimate(
    biped: Biped,
    t: np.ndarray,
    q: np.ndarray,
    qd: np.ndarray,
    qdd: np.ndarray,
    intervals: Sequence[ContactInterval],
    var: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
    timing_std: float = TIMING_STD,
    rule: str = "vpp",
    cop: str = "moment",
    wrench_filter: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
    fore_aft: str = "dynamics",
    cop_offset: Mapping[str, float] | None = None,
    total_force: np.ndarray | None = None,
) -> GroundReactionResult:
    """Ground reaction and joint torques of a whole trial (arrays (T, 9), COORDINATES order).

    ``var``: per-frame variances (T, 9) of q, qd, qdd, or None (no kinematic uncertainty).
    ``cop``, ``fore_aft``, ``cop_offset``: see :func:`plan_support`.
    ``wrench_filter(t, wrenches)``: applied
    to the total ground wrench (T, 3) before it is split (e.g. a zero-lag low-pass, which
    keeps soft-tissue and differentiation spikes of real kinematics out of the loads).
    ``total_force`` (T, 2): Fx, Fz of the total ground force from another source (e.g. the
    accelerometers, :mod:`exo_sensors.imu_ground_force`) in place of the dynamics'; the
    moment stays the dynamics'. Applied before ``wrench_filter``.
    """
    if not intervals:
        raise GroundReactionError("no contact interval: cannot place the ground reaction")
    t = np.asarray(t, float)
    kins, wr, wvar = [], np.empty((t.size, 3)), np.zeros((t.size, 3))
    for k in range(t.size):
        vk = None if var is None else (var[0][k], var[1][k], var[2][k])
        kin, wr[k], wvar[k] = frame_wrench(biped, q[k], qd[k], qdd[k], vk)
        kins.append(kin)
    filtered = wrench_filter is not None or total_force is not None
    if total_force is not None:
        tf = np.asarray(total_force, float)
        if tf.shape != (t.size, 2) or not np.all(np.isfinite(tf)):
            raise GroundReactionError(
                f"total_force: {tf.shape} finite (Fx, Fz) rows needed, one per frame ({t.size})"
            )
        wr[:, :2] = tf
    if wrench_filter is not None:
        wr = wrench_filter(t, wr)
    support = plan_support(t, wr, kins, intervals, wvar, timing_std, rule, cop, fore_aft,
                           cop_offset)
    frames = [
        frame_torques(
            biped,
            q[k],
            qd[k],
            qdd[k],
            support[k],
            None if var is None else (var[0][k], var[1][k], var[2][k]),
            wrench=wr[k] if filtered else None,
        )
        for k in range(t.size)
    ]
    return GroundReactionResult(
        t,
        np.array([f.tau for f in frames]),
        np.array([f.tau_std for f in frames]),
        np.array([f.tau_std_kinematics for f in frames]),
        wr,
        np.array([f.wrench_std for f in frames]),
        [f.loads for f in frames],
        support,
    )


def foot_cop_offsets(result: GroundReactionResult, bias: float = 0.0) -> dict[str, float]:
    """Per-foot offset (m) of the single-support COP the whole-body moment row gives
    (``-My / Fz``) from the rolling COP, averaged over the trial, plus ``bias``: where each
    foot's rolling COP should be moved. The moment row is too noisy to place the COP frame
    by frame, but its mean per foot sees a foot the kinematics put a few cm off.
    """
    w = result.wrench
    x_moment = -w[:, 2] / np.where(np.abs(w[:, 1]) > 1e-6, w[:, 1], np.nan)
    out = {}
    for foot in FEET:
        d = [x_moment[k] - ld[foot].cop[0] for k, (ld, sup) in
             enumerate(zip(result.loads, result.support, strict=True))
             if not sup.double and sup.s_single is not None and foot in ld and w[k, 1] > 0]
        d = [v for v in d if np.isfinite(v)]
        out[foot] = float(np.mean(d)) + bias if d else 0.0
    return out
