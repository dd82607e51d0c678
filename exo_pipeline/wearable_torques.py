"""Joint torques without force plates (``grf: {source: estimated}``): the pipeline hook.

From any joint-state stream (measured angles through the Kalman/RTS bank, IMUs through the
chain EKF, an upstream estimate): contact from the foot-kinematics gait events (Zeni et al.
2008, :class:`exo_sensors.gait_events.FootKinematicsDetector`), ground reaction from the
floating-base dynamics split in double support by ``grf.split`` (``vpp`` by default, or
Ren et al. (2008)'s smooth transition assumption; :mod:`exo_dynamics.ground_reaction`),
torques and their 1-sigma uncertainty per frame.

Outputs added to the ``exo process`` bag in this mode:

* ``/exo/joint_torque_uncertainty`` (sensor_msgs/JointState, same names and stamps as
  ``/exo/joint_torques``): ``effort`` = torque std (N m; joint-state covariance plus the
  contact assumption), ``position``/``velocity`` = std of q and qd.
* ``/exo/ground_reaction/foot_r``, ``/exo/ground_reaction/foot_l``
  (geometry_msgs/WrenchStamped, frame ``world``): the estimated load on each foot (zero when
  in swing), force and moment about the world origin, as the plates' convention.

When the bag also has plates, the plate-based torques are kept for comparison
(:meth:`WearableTorques.agreement`); the published torques are the estimated ones.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from exo_core.errors import ConfigError
from exo_core.names import BASE, COORDINATES, FEET, FOOT_OF_LEG, JOINTS
from exo_dynamics import ground_reaction as gr
from exo_dynamics.model import Biped
from exo_io.config import GrfSettings
from exo_msgs_py import topics
from exo_pipeline.gait_step import KinematicEventStep, kinematic_events
from exo_sensors import gait_events as ge
from exo_sensors.imu_ground_force import total_force as _imu_force
from exo_sensors.imu_model import GRAVITY
from exo_sensors.joint_filter import Estimate, zero_lag_lowpass

GRF_SOURCES = ("plates", "estimated")
TOTAL_FORCES = ("dynamics", "accelerometers_vertical")
SPLIT_RULES = ("ren", "ren_vertical", "vpp")
RULE_NAMES = {
    "ren": "by Ren et al. (2008) STA",
    "ren_vertical": "by Ren et al. (2008) vertical STA on the whole force",
    "vpp": "by a smoothstep share with forces toward the centre of mass (vpp)",
}
UNCERTAINTY_TOPIC = topics.JOINT_TORQUE_UNCERTAINTY
GRF_TOPIC = topics.GROUND_REACTION
_JOINT_STATE = topics.JOINT_STATE_MSG
_WRENCH = topics.WRENCH_MSG
_TORQUE_NAMES = JOINTS + BASE
_FOOT = FOOT_OF_LEG
# s: foot-kinematics heel strikes come this much before the foot lands. Calibrated on OpenSim's
# subject01 walk against its plates (17, 28 and 23 ms early: mean 23 ms); the synthetic walks,
# which it was not fitted to, show 18-25 ms (tests/exo_pipeline/test_wearable_torques.py).
HS_DELAY = GrfSettings.heel_strike_delay  # the one default: exo_io.config


@dataclass
class WearableTorques:
    """Per-frame estimated torques, their std (T, 9, ``COORDINATES``), loads and events."""

    t: np.ndarray
    tau: np.ndarray
    tau_std: np.ndarray
    tau_std_kinematics: np.ndarray
    wrench: np.ndarray  # (T, 3) total planar ground wrench Fx, Fz, My (world origin)
    loads: list[dict[str, gr.FootLoad]]
    support: list[gr.Support]
    events: list[ge.GaitEvent] = field(default_factory=list)
    plate_tau: np.ndarray | None = None  # plate-based torques of the same frames
    tau_std_model: np.ndarray | None = None  # the ground-reaction model-error part of tau_std
    untrusted: dict[str, np.ndarray] = field(default_factory=dict)  # reason -> frames (trust_flags)

    def agreement(self) -> dict[str, float] | None:
        """RMS difference (N m) per joint between estimated and plate-based torques."""
        if self.plate_tau is None:
            return None
        d = self.tau - self.plate_tau
        ok = np.all(np.isfinite(d), axis=1)
        return {
            j: float(np.sqrt(np.mean(d[ok, COORDINATES.index(j)] ** 2))) for j in JOINTS
        }


def contact_events(biped: Biped, t: np.ndarray, q: np.ndarray) -> list[ge.GaitEvent]:
    """Foot-kinematics gait events (heel strike, toe off, ...) of both legs."""
    return kinematic_events(biped, t, q)


def contact_time(e: ge.GaitEvent, hs_delay: float = HS_DELAY, to_lead: float = 0.0) -> float:
    """When ``e`` starts or ends a contact: a foot-kinematics heel strike ``hs_delay`` s
    after it is reported (Zeni's heel-to-pelvis maximum comes before the foot lands), a
    foot-kinematics toe off ``to_lead`` s before it, any other event at its time.
    """
    if e.source != ge.SOURCE_KINEMATICS:
        return e.time
    if e.event == ge.HEEL_STRIKE:
        return e.time + hs_delay
    return e.time - to_lead if e.event == ge.TOE_OFF else e.time


def intervals(
    events: list[ge.GaitEvent], hs_delay: float = HS_DELAY, to_lead: float = 0.0
) -> list[gr.ContactInterval]:
    """Stance intervals from heel-strike and toe-off events (see :func:`contact_time`)."""
    return gr.intervals_from_events(
        (_FOOT[e.leg], e.event, contact_time(e, hs_delay, to_lead)) for e in events
    )


@dataclass(frozen=True)
class LoadError:
    """Model error of an estimated foot load (1 sigma): centre of pressure along the walking
    direction (m), fore-aft and vertical force (fractions of body weight). Each enters a
    leg joint's torque through its lever: ``Fz`` for the COP, the joint's height above the
    COP for ``Fx``, its fore-aft distance from the COP for ``Fz``; taken independent.
    """

    cop_m: float = 0.0
    fore_aft_bw: float = 0.0
    vertical_bw: float = 0.0

    @property
    def off(self) -> bool:
        """True when every term is zero."""
        return not (self.cop_m or self.fore_aft_bw or self.vertical_bw)


def load_error(grf: Any) -> LoadError:
    """The :class:`LoadError` of a ``grf`` config section (``cop_std`` m, ``fore_aft_std``
    and ``vertical_std`` fractions of body weight; absent = 0).
    """
    return LoadError(float(getattr(grf, "cop_std", 0.0)), float(getattr(grf, "fore_aft_std", 0.0)),
                     float(getattr(grf, "vertical_std", 0.0)))


def model_error_std(biped: Biped, q: np.ndarray, loads: list[dict[str, gr.FootLoad]],
                    error: LoadError) -> np.ndarray:
    """Torque std (T, 9, ``COORDINATES``) of the hip, knee and ankle of each loaded leg from
    ``error`` in that foot's estimated load (:class:`LoadError`); zero elsewhere.
    """
    model, data = biped.model, biped.data
    bw = pin.computeTotalMass(model) * float(np.linalg.norm(model.gravity.linear))
    out = np.zeros((len(loads), len(COORDINATES)))
    for k, frame in enumerate(loads):
        if not frame:
            continue
        pin.forwardKinematics(model, data, biped.to_pin(q[k]))
        for foot, ld in frame.items():
            side = foot[-1]
            fz = float(ld.force[2])
            for j in (f"hip_{side}", f"knee_{side}", f"ankle_{side}"):
                p = data.oMi[model.getJointId(j)].translation
                var = ((fz * error.cop_m) ** 2
                       + ((p[2] - ld.cop[2]) * error.fore_aft_bw * bw) ** 2
                       + ((p[0] - ld.cop[0]) * error.vertical_bw * bw) ** 2)
                out[k, COORDINATES.index(j)] = np.sqrt(var)
    return out


TRUST_REASONS = ("vertical force off body weight over a stride", "pulling vertical force",
                 "long double support")


def trust_flags(t: np.ndarray, wrench: np.ndarray, support: list[gr.Support], mass: float,
                events: list[ge.GaitEvent] | None = None, vertical_tol: float = 0.15,
                max_double: float = 0.4) -> dict[str, np.ndarray]:
    """Per frame, the reasons (``TRUST_REASONS``) not to trust the estimated torques.

    Bool arrays of ``t``'s length, one per reason:

    * the total vertical force averaged over the stride around the frame (centred, the
      median heel-strike interval, 1.2 s without one) is more than ``vertical_tol`` of body
      weight from it: over a stride the body's mean vertical acceleration is zero, so the
      kinematics that give it are wrong;
    * the total vertical force pulls (below zero);
    * double support has lasted over ``max_double`` s: contact is ambiguous.
    """
    t = np.asarray(t, float)
    fz = np.asarray(wrench, float)[:, 1]
    bw = mass * GRAVITY
    hs = sorted(e.time for e in events or [] if e.event == ge.HEEL_STRIKE and e.leg == "right")
    stride = float(np.median(np.diff(hs))) if len(hs) > 2 else 1.2
    rate = 1.0 / float(np.median(np.diff(t))) if t.size > 1 else 1.0
    n = max(round(stride * rate), 1)
    k = np.ones(n)
    mean = np.convolve(fz, k, "same") / np.convolve(np.ones_like(fz), k, "same")
    double = np.array([s.double for s in support])
    run = np.zeros(t.size)
    for i in range(1, t.size):
        run[i] = run[i - 1] + (t[i] - t[i - 1]) if double[i] and double[i - 1] else 0.0
    return {
        TRUST_REASONS[0]: np.abs(mean / bw - 1.0) > vertical_tol,
        TRUST_REASONS[1]: fz < 0.0,
        TRUST_REASONS[2]: run > max_double,
    }


def estimate_torques(
    biped: Biped,
    ests: list[Estimate],
    plate_tau: np.ndarray | None = None,
    rule: str = "vpp",
    events: list[ge.GaitEvent] | None = None,
    hs_delay: float = HS_DELAY,
    cop: str = "moment",
    lowpass_hz: float = 0.0,
    fore_aft: str = "dynamics",
    to_lead: float = 0.0,
    load_error: LoadError | None = None,
    cop_offset: str = "none",
    cop_offset_bias: float = 0.0,
    total_force: np.ndarray | None = None,
) -> WearableTorques:
    """Torques and uncertainty for an estimate stream; contact from its own kinematics
    (Zeni events) unless ``events`` are given (``hs_delay``, ``to_lead``: see
    :func:`contact_time`); ``cop``, ``fore_aft`` as
    :func:`exo_dynamics.ground_reaction.estimate`; ``lowpass_hz`` > 0 low-passes the total
    wrench (:func:`exo_sensors.joint_filter.zero_lag_lowpass`, 4th order two-pass);
    ``load_error``: the loads' model error, added to the std (:func:`model_error_std`).
    ``cop_offset``: ``moment`` (with ``cop: rolling``) moves each foot's rolling COP by its
    mean moment-row offset plus ``cop_offset_bias`` (m;
    :func:`exo_dynamics.ground_reaction.foot_cop_offsets`) and splits again.
    ``total_force`` (T, 2): Fx, Fz in place of the dynamics' (e.g. :func:`imu_total_force`).
    """
    t = np.array([e.t for e in ests])
    q, qd, qdd = (np.array([getattr(e, a) for e in ests]) for a in ("q", "qd", "qdd"))
    var: tuple[np.ndarray, ...] | None = tuple(
        np.array([getattr(e, a) for e in ests]) for a in ("var_q", "var_qd", "var_qdd")
    )
    if not all(np.all(np.isfinite(v)) for v in var or ()):
        var = None  # e.g. Butterworth: no variances -> contact term only
    evs = contact_events(biped, t, q) if events is None else events
    iv = intervals(evs, hs_delay, to_lead)
    filt = None
    if lowpass_hz > 0 and t.size > 12:
        def filt(tt: np.ndarray, w: np.ndarray) -> np.ndarray:
            return zero_lag_lowpass(tt, w, lowpass_hz)

    res = gr.estimate(
        biped, t, q, qd, qdd, iv, var, rule=rule, cop=cop, wrench_filter=filt,  # type: ignore[arg-type]
        fore_aft=fore_aft, total_force=total_force,
    )
    if cop_offset == "moment" and cop == "rolling":
        res = gr.estimate(
            biped, t, q, qd, qdd, iv, var, rule=rule, cop=cop, wrench_filter=filt,  # type: ignore[arg-type]
            fore_aft=fore_aft, cop_offset=gr.foot_cop_offsets(res, cop_offset_bias),
            total_force=total_force,
        )
    std, model = res.tau_std, None
    if load_error is not None and not load_error.off:
        model = model_error_std(biped, q, res.loads, load_error)
        std = np.sqrt(std**2 + model**2)
    return WearableTorques(
        t, res.tau, std, res.tau_std_kinematics, res.wrench, res.loads, res.support,
        evs, plate_tau, model,
    )


@dataclass
class EstimatedTorqueStep:
    """Torques without plates, one estimate at a time (the live nodes' step): foot-kinematics
    events as they are confirmed, the causal contact plan (:class:`gr.CausalSupport`), then
    :func:`gr.frame_torques` with the estimate's variances.
    """

    biped: Biped
    rule: str = "vpp"
    hs_delay: float = HS_DELAY
    to_lead: float = 0.0

    def __post_init__(self) -> None:
        self.events = KinematicEventStep(self.biped)
        self.support = gr.CausalSupport(self.rule)
        self.last_support = gr.Support(())

    def __call__(self, est: Estimate) -> tuple[gr.FrameResult, list[ge.GaitEvent]]:
        """(torques, std, wrench and foot loads of the frame; the events it confirmed)."""
        evs = self.events.step(est.t, est.q)
        for e in evs:
            when = contact_time(e, self.hs_delay, self.to_lead)
            self.support.event(_FOOT[e.leg], e.event, when)
        var = (est.var_q, est.var_qd, est.var_qdd)
        var_ok = var if all(np.all(np.isfinite(v)) for v in var) else None
        kin, w, w_var = gr.frame_wrench(self.biped, est.q, est.qd, est.qdd, var_ok)
        sup = self.last_support = self.support.frame(est.t, w, w_var, kin)
        return gr.frame_torques(self.biped, est.q, est.qd, est.qdd, sup, var_ok), evs


def estimate_torques_causal(
    biped: Biped, ests: list[Estimate], rule: str = "vpp", hs_delay: float = HS_DELAY,
    to_lead: float = 0.0,
) -> WearableTorques:
    """:class:`EstimatedTorqueStep` over a stream: what the live nodes publish."""
    step = EstimatedTorqueStep(biped, rule, hs_delay, to_lead)
    frames, events, support = [], [], []
    for e in ests:
        res, evs = step(e)
        frames.append(res)
        events += evs
        support.append(step.last_support)
    return WearableTorques(
        np.array([e.t for e in ests]),
        np.array([f.tau for f in frames]),
        np.array([f.tau_std for f in frames]),
        np.array([f.tau_std_kinematics for f in frames]),
        np.array([f.wrench for f in frames]),
        [f.loads for f in frames],
        support,
        events,
    )


def imu_total_force(biped: Biped, imu: Any, ests: list[Estimate]) -> tuple[np.ndarray, str]:
    """(Fx, Fz (T, 2) of the total ground force from the accelerometers, a note naming the
    segments measured) for the estimates of an IMU trial (``exo_pipeline.sensor_inputs.
    ImuTrial``, one estimate per fusion step; :mod:`exo_sensors.imu_ground_force`).
    """
    if imu is None:
        raise ConfigError("grf.total_force: accelerometers_vertical needs IMU kinematics "
                          "(kinematics.source: imu)")
    if len(imu.steps) != len(ests):
        raise ConfigError(f"grf.total_force: accelerometers_vertical: {len(ests)} estimates "
                          f"for {len(imu.steps)} IMU steps")
    q, qd, qdd = (np.array([getattr(e, a) for e in ests]) for a in ("q", "qd", "qdd"))
    res = _imu_force(biped, imu.mounts, q, qd, qdd, [rs for _, rs in imu.steps])
    seen = ", ".join(f"{s} {100 * v:.0f} %" for s, v in res.measured.items())
    note = ("grf.total_force accelerometers_vertical: COM accelerations from the IMUs (frames: "
            f"{seen}); other segments and missing samples from the model kinematics")
    return res.force[:, [0, 2]], note


def total_force_of(grf: Any, biped: Biped, imu: Any, ests: list[Estimate],
                   notes: list[str] | None = None) -> np.ndarray | None:
    """The (T, 2) total force ``grf.total_force`` asks for in place of the dynamics' (None
    for ``dynamics``): ``accelerometers_vertical``, Fz from the IMUs
    (:func:`imu_total_force`) and Fx from the dynamics. The accelerometers' Fx was tried
    too and made the fore-aft force and the torques worse on the real development walks.
    """
    if getattr(grf, "total_force", "dynamics") == "dynamics":
        return None
    force, note = imu_total_force(biped, imu, ests)
    if notes is not None:
        notes.append(note)
    force[:, 0] = [gr.frame_wrench(biped, e.q, e.qd, e.qdd)[1][0] for e in ests]
    return force


def apply(
    cfg: Any,
    biped: Biped,
    ests: list[Estimate],
    tau: np.ndarray,
    notes: list[str],
    has_plates: bool,
    imu: Any = None,
) -> tuple[np.ndarray, WearableTorques | None]:
    """``process_trial`` hook: (torques to publish, WearableTorques or None) for ``cfg.grf``;
    ``tau`` are the plate-based torques (kept for comparison when ``has_plates``); ``imu``:
    the trial's IMU steps (``ImuTrial``), needed by ``grf.total_force: accelerometers_vertical``.
    """
    if getattr(cfg.grf, "source", "plates") != "estimated" or not ests:
        return tau, None
    force = total_force_of(cfg.grf, biped, imu, ests, notes)
    try:
        wt = estimate_torques(
            biped,
            ests,
            tau.copy() if has_plates else None,
            getattr(cfg.grf, "split", "vpp"),
            hs_delay=getattr(cfg.grf, "heel_strike_delay", HS_DELAY),
            cop=getattr(cfg.grf, "cop", "moment"),
            lowpass_hz=getattr(cfg.grf, "lowpass_hz", 0.0),
            fore_aft=getattr(cfg.grf, "fore_aft", "dynamics"),
            to_lead=getattr(cfg.grf, "toe_off_lead", 0.0),
            load_error=load_error(cfg.grf),
            cop_offset=getattr(cfg.grf, "cop_offset", "none"),
            cop_offset_bias=getattr(cfg.grf, "cop_offset_bias", 0.0),
            total_force=force,
        )
    except gr.GroundReactionError as exc:
        notes.append(f"grf.source estimated: {exc}; plate-based torques kept")
        return tau, None
    notes[:] = [n for n in notes if not n.startswith("no force-plate data")]
    notes.append(
        "grf.source estimated: ground reaction from the floating-base dynamics, double "
        f"support split {RULE_NAMES[getattr(cfg.grf, 'split', 'vpp')]}; torque std on "
        + UNCERTAINTY_TOPIC
    )
    mass = getattr(getattr(cfg, "subject", None), "mass", None)
    if mass:
        wt.untrusted = trust_flags(wt.t, wt.wrench, wt.support, float(mass), wt.events)
        bad = {r: int(m.sum()) for r, m in wt.untrusted.items() if m.any()}
        if bad:
            n = int(np.any(list(wt.untrusted.values()), axis=0).sum())
            notes.append(
                f"warning: estimated torques not to be trusted in {n} of {wt.t.size} frames ("
                + ", ".join(f"{r}: {c}" for r, c in bad.items()) + ")"
            )
    agree = wt.agreement()
    if agree is not None:
        notes.append(
            "estimated vs plate-based torques, RMS N m: "
            + ", ".join(f"{j} {v:.1f}" for j, v in agree.items())
        )
    return wt.tau, wt


def write_uncertainty(w: Any, res: Any) -> None:
    """Write the torque std and the estimated foot loads of a ``Result`` (no-op without)."""
    from exo_io.bagio import set_floats  # lazy: keeps this module light for tests

    wt: WearableTorques | None = getattr(res, "wearable", None)
    if wt is None:
        return
    reorder = [COORDINATES.index(c) for c in _TORQUE_NAMES]
    for k, est in enumerate(res.estimates):
        js = w.new(_JOINT_STATE)
        js.name = list(_TORQUE_NAMES)
        sq = np.sqrt(np.nan_to_num(np.asarray(est.var_q, float), nan=0.0))
        sv = np.sqrt(np.nan_to_num(np.asarray(est.var_qd, float), nan=0.0))
        set_floats(js, position=sq[reorder], velocity=sv[reorder], effort=wt.tau_std[k][reorder])
        w.write(UNCERTAINTY_TOPIC, _JOINT_STATE, est.t, js)
        for foot in FEET:
            ld = wt.loads[k].get(foot)
            msg = w.new(_WRENCH)
            msg.header.frame_id = "world"
            f, m = msg.wrench.force, msg.wrench.torque
            if ld is not None:
                wr = ld.wrench
                f.x, f.y, f.z = (float(x) for x in wr[:3])
                m.x, m.y, m.z = (float(x) for x in wr[3:])
            w.write(GRF_TOPIC.format(foot=foot), _WRENCH, est.t, msg)
