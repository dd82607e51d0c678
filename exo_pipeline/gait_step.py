"""The streaming gait stage: events, phase and activity one inverse-dynamics frame at a time
(no rclpy here), used by the live gait node and by ``exo process``.

:class:`GaitEventStep` runs the causal detectors of :mod:`exo_sensors` (plate contact and
foot kinematics) on one frame; :class:`GaitStep` adds the causal phase and activity the live
node publishes. Offline, :func:`exo_pipeline.gait_outputs.gait_outputs` runs the event stage
over the trial and then a separate hindsight pass (plate events refined, phases with known
toe off, activity of the whole trial); :func:`replay_gait` runs the whole streaming stage
over a processed trial, i.e. what the live node gives for the same frames.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from exo_core.names import FOOT_OF_LEG
from exo_dynamics.model import Biped
from exo_sensors import gait_events as ge
from exo_sensors import gait_phase as gp
from exo_sensors import sit_to_stand as ss

FOOT = FOOT_OF_LEG
_SIDE = {"right": ("r", "l", 3), "left": ("l", "r", 6)}


@dataclass
class KinematicEventStep:
    """Foot-kinematics gait events of both legs, one frame at a time (offline and live)."""

    biped: Biped
    detectors: dict[str, ge.FootKinematicsDetector] = field(
        default_factory=lambda: {leg: ge.FootKinematicsDetector(leg) for leg in ge.LEGS}
    )

    def step(self, t: float, q: np.ndarray) -> list[ge.GaitEvent]:
        """Feed one frame (``COORDINATES`` order); the events it confirms."""
        b = self.biped
        model, data, place = b.model, b.data, pin.updateFramePlacement
        pin.forwardKinematics(model, data, b.to_pin(q))  # then only the six foot frames
        x = {name: place(model, data, fid).translation[0] for name, fid in b.frame.items()}
        out: list[ge.GaitEvent] = []
        for leg, det in self.detectors.items():
            me, other, hip = _SIDE[leg]
            shank = q[2] + q[hip] - q[hip + 1]
            out += det.step(
                t,
                x[f"heel_{me}"],
                x[f"toe_{me}"],
                q[0],
                x[f"sole_{me}"],
                x[f"sole_{other}"],
                shank,
                shank + q[hip + 2],
            )
        return out


def kinematic_events(biped: Biped, t: np.ndarray, q: np.ndarray) -> list[ge.GaitEvent]:
    """Foot-kinematics gait events (heel strike, toe off, ...) of both legs, causally."""
    step = KinematicEventStep(biped)
    return [e for i in range(t.size) for e in step.step(float(t[i]), q[i])]


@dataclass
class GaitEventStep:
    """Plate-contact and foot-kinematics events of both legs, one frame at a time."""

    biped: Biped
    plate: dict[str, ge.PlateContactDetector] = field(
        default_factory=lambda: {leg: ge.PlateContactDetector(leg) for leg in ge.LEGS}
    )
    kin: KinematicEventStep = field(init=False)

    def __post_init__(self) -> None:
        self.kin = KinematicEventStep(self.biped)

    def step(
        self, t: float, q: np.ndarray, loads: Mapping[str, Any]
    ) -> tuple[list[ge.GaitEvent], list[ge.GaitEvent]]:
        """(plate events, kinematic events) this frame confirms (``loads``: foot ->
        load with a world ``force``; a foot without one carries 0 N).
        """
        plate: list[ge.GaitEvent] = []
        for leg, det in self.plate.items():
            plate += det.step(t, foot_fz(loads, leg))
        return plate, self.kin.step(t, q)


def foot_fz(loads: Mapping[str, Any], leg: str) -> float:
    """Vertical ground force on ``leg``'s foot (N; 0 when no plate loads it)."""
    ld = loads.get(FOOT[leg])
    return float(ld.force[2]) if ld is not None else 0.0


@dataclass
class GaitFrame:
    """What one frame gives the gait topics."""

    t: float
    events: list[ge.GaitEvent]
    phases: dict[str, gp.LegPhase]
    activity: str
    activity_phase: str
    activity_fraction: float
    cadence: float


@dataclass
class GaitStep:
    """Causal gait events, phase and activity, one frame at a time."""

    biped: Biped
    use_plates: bool  # phase from plate events (else from foot kinematics)
    events: GaitEventStep = field(init=False)
    phase: gp.GaitPhaseEstimator = field(default_factory=gp.GaitPhaseEstimator)
    sts: ss.SitToStandDetector = field(default_factory=ss.SitToStandDetector)
    strikes: dict[str, int] = field(default_factory=lambda: dict.fromkeys(ge.LEGS, 0))
    walking: bool = False
    stepped: bool = False  # a toe off in the phase source: not a sit-to-stand
    sts_z0: float = np.inf  # COM height at the detected start of a rise
    frames: int = 0
    _cadence: float | None = None  # of the strides so far (recomputed after events)

    def __post_init__(self) -> None:
        self.events = GaitEventStep(self.biped)

    @property
    def source(self) -> str:
        """The events the phase follows."""
        return ge.SOURCE_FORCEPLATE if self.use_plates else ge.SOURCE_KINEMATICS

    def step(self, t: float, q: np.ndarray, qd: np.ndarray, loads: Mapping[str, Any]) -> GaitFrame:
        """Feed one frame (``COORDINATES`` order, ``loads``: foot -> GroundLoad)."""
        self.frames += 1
        plate, kin = self.events.step(t, q, loads)
        for e in plate if self.use_plates else kin:
            self.phase.add(e)
            if e.event == ge.HEEL_STRIKE:
                self.strikes[e.leg] += 1
            self.stepped = self.stepped or e.event == ge.TOE_OFF
        self.walking = self.walking or min(self.strikes.values()) >= 2
        phases = {leg: self.phase.at(t, leg) for leg in ge.LEGS}
        activity, a_phase, a_frac = ss.UNKNOWN, "", 0.0
        if self.walking:
            activity, a_phase = "walking", "walking"
        else:
            pq, pv = self.biped.to_pin(q), self.biped.to_pin(qd)
            pin.centerOfMass(self.biped.model, self.biped.data, pq, pv)
            v, z = self.biped.data.vcom[0], float(self.biped.data.com[0][2])
            for name, _ in self.sts.step(t, float(v[0]), float(v[2]), z):
                if name == "start":
                    self.sts_z0 = z
            state = self.sts.phase()
            rose = z - self.sts_z0 >= 0.5 * self.sts.rise_min  # walking: a few cm at most
            if not self.stepped and rose and (state in ss.PHASES or state == ss.STANDING):
                activity, a_phase = "sit_to_stand", state
                a_frac = 1.0 if state == ss.STANDING else 0.0
        events = plate + kin
        if plate and kin:
            events.sort(key=lambda e: e.detected)
        if events or self._cadence is None:  # the strides change only with an event
            self._cadence = self.phase.cadence()
        return GaitFrame(t, events, phases, activity, a_phase, a_frac, self._cadence)


def frame_loads(res: Any, k: int) -> Mapping[str, Any]:
    """The foot loads of a processed trial's frame ``k`` (none without plates)."""
    return res.loads[k] if res.loads else {}


def replay_gait(res: Any, biped: Biped, use_plates: bool) -> list[GaitFrame]:
    """The streaming gait stage over a processed trial's frames (``exo_pipeline.offline.
    Result``): what the live gait node publishes for them.
    """
    step = GaitStep(biped, use_plates=use_plates)
    return [step.step(e.t, e.q, e.qd, frame_loads(res, k)) for k, e in enumerate(res.estimates)]
