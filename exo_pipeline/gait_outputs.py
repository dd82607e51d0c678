"""Gait events, gait phase and sit-to-stand phases of a processed trial, as bag messages.

From a :class:`exo_pipeline.offline.Result`: the streaming event stage of the live node
(:class:`exo_pipeline.gait_step.GaitEventStep`: plate events from the per-frame ground loads,
foot-kinematics events from the estimated coordinates), then a hindsight pass over its
output: plate events refined to the noise floor, the phase from the plate events (else the
kinematic ones) with known toe off, and, when no walking
cycle is found but the centre of mass rises, the sit-to-stand phases. Written to
``/exo/gait_events`` (one message per event, stamped when it was detected) and
``/exo/gait_phase`` (one per kinematic frame).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from exo_core.names import FOOT_OF_LEG
from exo_dynamics.model import Biped
from exo_msgs_py import topics
from exo_msgs_py.convert import fill_stamp, sec_to_ns
from exo_pipeline.gait_step import (  # noqa: F401  (KinematicEventStep, kinematic_events: re-exported)
    GaitEventStep,
    KinematicEventStep,
    foot_fz,
    frame_loads,
    kinematic_events,
)
from exo_sensors import gait_events as ge
from exo_sensors import gait_phase as gp
from exo_sensors import sit_to_stand as ss

GAIT_EVENT = topics.GAIT_EVENT_MSG
GAIT_PHASE = topics.GAIT_PHASE_MSG
_FOOT = FOOT_OF_LEG


@dataclass
class GaitOutputs:
    """Everything the gait topics carry for one trial."""

    t: np.ndarray
    events: list[ge.GaitEvent] = field(default_factory=list)
    phase_source: str = ""
    phases: dict[str, list[gp.LegPhase]] = field(default_factory=dict)
    cadence: float = np.nan
    activity: str = "unknown"
    sts: dict[str, float] = field(default_factory=dict)

    def cycles(self, leg: str) -> int:
        """Complete strides (heel strike to heel strike) of ``leg`` in the phase source."""
        hs = [e for e in self.events if e.leg == leg and e.event == ge.HEEL_STRIKE]
        return max(0, len([e for e in hs if e.source == self.phase_source]) - 1)

    def summary_line(self) -> str:
        """One line for the ``exo process`` summary."""
        if self.activity == "sit_to_stand":
            b = self.sts
            return (
                "sit-to-stand: start {:.2f} s, I->II {:.2f} s, II->III {:.2f} s, "
                "standing {:.2f} s".format(*(b.get(k, np.nan) for k in ss_keys()))
            )
        if self.activity != "walking":
            return "gait: no cycles found"
        strides = [
            s for s in (self.phases[leg][-1].stride_time for leg in ge.LEGS) if np.isfinite(s)
        ]
        return (
            f"gait cycles found ({self.phase_source}): right {self.cycles('right')}, "
            f"left {self.cycles('left')}; stride {np.mean(strides):.3f} s, "
            f"cadence {self.cadence:.1f} steps/min"
        )


def ss_keys() -> tuple[str, ...]:
    """Sit-to-stand boundary names in order."""
    return ("start", "I_end", "II_end", "end")


def gait_outputs(res: Any, biped: Biped) -> GaitOutputs:
    """Detect events, phases and activity for a processed ``Result``."""
    t = np.array([e.t for e in res.estimates])
    q = np.array([e.q for e in res.estimates]).reshape(-1, 9)
    out = GaitOutputs(t)
    if t.size < 3:
        return out
    # The streaming event stage (as live), then the hindsight pass over its output.
    stream = GaitEventStep(biped)
    causal: dict[str, list[ge.GaitEvent]] = {leg: [] for leg in ge.LEGS}
    kin: list[ge.GaitEvent] = []
    for k in range(t.size):
        p, kk = stream.step(float(t[k]), q[k], frame_loads(res, k))
        for e in p:
            causal[e.leg].append(e)
        kin += kk
    plate: list[ge.GaitEvent] = []
    always_loaded = bool(res.loads and any(res.loads))
    if res.loads and any(res.loads):
        for leg in ge.LEGS:
            fz = np.array([foot_fz(ld, leg) for ld in res.loads])
            plate += ge.refine_plate_events(t, fz, causal[leg])
            always_loaded &= bool(np.all(fz > 0.0))
    out.events = sorted(plate + kin, key=lambda e: e.detected)
    # Plates that carry both feet all along (standing, sit-to-stand) rule out steps: the
    # kinematic detector's events are then noise.
    use = plate if always_loaded or any(e.event == ge.HEEL_STRIKE for e in plate) else kin
    out.phase_source = ge.SOURCE_FORCEPLATE if use is plate else ge.SOURCE_KINEMATICS
    out.phases = gp.run_phases(use, t, live=False)
    est = gp.GaitPhaseEstimator()
    for e in sorted(use, key=lambda e: e.time):
        est.add(e)
    out.cadence = est.cadence()
    if min(out.cycles(leg) for leg in ge.LEGS) >= 1:
        out.activity = "walking"
        return out
    qd = np.array([e.qd for e in res.estimates]).reshape(-1, 9)
    v = np.empty((t.size, 3))
    for i in range(t.size):
        pin.centerOfMass(biped.model, biped.data, biped.to_pin(q[i]), biped.to_pin(qd[i]))
        v[i] = biped.data.vcom[0]
    sts = ss.sts_phases_offline(t, v[:, 0], v[:, 2])
    if sts and np.ptp(q[:, 1]) > 0.15:
        out.activity, out.sts = "sit_to_stand", sts
    out.events = [
        e for e in out.events if out.activity == "walking" or e.source != ge.SOURCE_KINEMATICS
    ]
    return out


def write_gait(w: Any, g: GaitOutputs) -> None:
    """Write ``/exo/gait_events`` and ``/exo/gait_phase`` with a ``BagWriter`` (the phases
    encoded from arrays, one template per set of strings).
    """
    from exo_io.bagio import stamp_fields  # lazy: keeps this module free of rosbags

    for e in g.events:
        m = w.new(GAIT_EVENT)
        m.leg, m.event, m.source, m.latency = e.leg, e.event, e.source, float(e.latency)
        fill_stamp(m.event_time, sec_to_ns(max(e.time, 0.0)))
        w.write(topics.GAIT_EVENTS, GAIT_EVENT, max(e.detected, 0.0), m)
    if not g.t.size:
        return
    legs = list(ge.LEGS) if g.phases else []
    n = g.t.size
    frac = np.zeros(n)
    act_phase = [""] * n
    if g.activity == "sit_to_stand":
        act_phase = [ss.phase_at(g.sts, float(t)) for t in g.t]
        frac = np.array([_sts_fraction(g.sts, float(t)) for t in g.t], float)
    elif g.activity == "walking":
        act_phase = ["walking"] * n
    phase = [tuple(g.phases[leg][k].phase for leg in legs) for k in range(n)]
    sub = [tuple(g.phases[leg][k].sub_phase for leg in legs) for k in range(n)]
    cycle = np.array([[g.phases[leg][k].cycle_fraction for leg in legs] for k in range(n)],
                     float).reshape(n, len(legs))
    stride = np.array([[g.phases[leg][k].stride_time for leg in legs] for k in range(n)],
                      float).reshape(n, len(legs))
    ns, stamp = stamp_fields(g.t)
    cadence = float(g.cadence) if np.isfinite(g.cadence) else 0.0
    groups: dict[tuple, list[int]] = {}
    for k, key in enumerate(zip(act_phase, phase, sub, strict=True)):
        groups.setdefault(key, []).append(k)
    raws: list[bytes] = [b""] * n
    for (a_phase, ph, sp), rows in groups.items():
        m = w.new(GAIT_PHASE)
        m.activity, m.activity_phase = g.activity, a_phase
        m.leg, m.phase, m.sub_phase = legs, list(ph), list(sp)
        m.cycle_fraction = m.stride_time = np.zeros(len(legs))
        idx = np.array(rows)
        encoded = w.encoder(GAIT_PHASE, m).encode(
            idx.size, **{k: v[idx] for k, v in stamp.items()}, activity_fraction=frac[idx],
            cycle_fraction=cycle[idx], stride_time=stride[idx], cadence=cadence,
        )
        for k, raw in zip(rows, encoded, strict=True):
            raws[k] = raw
    w.write_rows([(topics.GAIT_PHASE, GAIT_PHASE, raws)], ns)


def _sts_fraction(b: dict[str, float], t: float) -> float:
    """Progress through the current sit-to-stand phase, [0, 1]."""
    edges = [b[k] for k in ss_keys()]
    for a, c in itertools.pairwise(edges):
        if a <= t < c:
            return float((t - a) / max(c - a, 1e-9))
    return 0.0 if t < edges[0] else 1.0
