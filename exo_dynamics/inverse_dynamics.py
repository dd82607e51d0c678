"""Inverse dynamics of the planar biped with ground loads, by Pinocchio's RNEA."""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from exo_core.names import FEET
from exo_dynamics.contact import GroundLoad, Plate, assign_foot, plate_load
from exo_dynamics.model import Biped


@dataclass(frozen=True)
class TorqueResult:
    """Generalized forces in ``COORDINATES`` order (pelvis residuals first), and the loads."""

    tau: np.ndarray
    loads: dict[str, GroundLoad] = field(default_factory=dict)  # foot name -> summed load

    @property
    def residual(self) -> np.ndarray:
        """Pelvis residual force x, force z (N) and tilt moment (N m), as OpenSim reports."""
        return self.tau[:3]

    @property
    def joints(self) -> np.ndarray:
        """Joint torques hip_r, knee_r, ankle_r, hip_l, knee_l, ankle_l (N m)."""
        return self.tau[3:]


def rnea_with_loads(
    biped: Biped,
    q: np.ndarray,
    v: np.ndarray,
    a: np.ndarray,
    wrenches: Mapping[str, np.ndarray],
    *,
    placed: bool = False,
    fext: pin.StdVec_Force | None = None,
) -> np.ndarray:
    """RNEA in Pinocchio order with external spatial forces on the feet.

    ``wrenches`` maps a foot name (or ``seat``: on the pelvis) to a 6-vector (force, moment
    about the world origin) in world axes. Returns a copy of ``data.tau``. ``placed``: the
    joint placements in ``biped.data`` are already those of ``q`` (forward kinematics is not
    run again); ``fext``: an all-zero force vector to reuse (returned all zero).
    """
    model, data = biped.model, biped.data
    if wrenches and not placed:
        pin.forwardKinematics(model, data, q)
    if fext is None:
        fext = pin.StdVec_Force()
        fext.extend([pin.Force.Zero()] * model.njoints)  # copies
    jids = [biped.load_joint[foot] for foot in wrenches]
    try:
        for jid, w in zip(jids, wrenches.values(), strict=True):
            fext[jid] = data.oMi[jid].actInv(pin.Force(w[:3], w[3:]))
        return pin.rnea(model, data, q, v, a, fext).copy()
    finally:
        for jid in jids:
            fext[jid] = pin.Force.Zero()


@dataclass
class InverseDynamics:
    """Step function: coordinates and plate wrenches in, joint torques out."""

    biped: Biped
    plates: Mapping[str, Plate]

    def __post_init__(self) -> None:
        """A zero external-force vector, reused every step."""
        self.unplaced: Counter[str] = Counter()  # plate -> loads with no foot (non-finite)
        self._fext = pin.StdVec_Force()
        self._fext.extend([pin.Force.Zero()] * self.biped.model.njoints)
        fr = self.biped.frame
        self._foot_frames = [(f, fr[f"heel_{f[-1]}"], fr[f"toe_{f[-1]}"]) for f in FEET]

    def loads(
        self,
        q_pin: np.ndarray,
        plate_wrenches: Mapping[str, tuple[np.ndarray, np.ndarray]],
    ) -> dict[str, GroundLoad]:
        """Ground load on each foot from the plates' (force, moment) pairs in plate frames."""
        feet = None
        per_foot: dict[str, list[GroundLoad]] = {}
        for name, (force, moment) in plate_wrenches.items():
            plate = self.plates[name]
            load = plate_load(plate, force, moment)
            if load is None:
                continue
            if feet is None:
                feet = self._feet(q_pin)
            foot = assign_foot(plate, load.cop, feet)
            if not foot:
                self.unplaced[name] += 1
                continue
            per_foot.setdefault(foot, []).append(load)
        return {foot: _sum_loads(ls) for foot, ls in per_foot.items()}

    def _feet(self, q_pin: np.ndarray) -> dict[str, tuple[list[float], list[float]]]:
        """Heel and toe positions of each foot (joint placements, then only those 4 frames:
        half the cost of every frame's placement read through ``data.oMf``).
        """
        model, data = self.biped.model, self.biped.data
        pin.forwardKinematics(model, data, q_pin)
        place = pin.updateFramePlacement
        return {
            foot: (
                place(model, data, heel).translation.tolist(),
                place(model, data, toe).translation.tolist(),
            )
            for foot, heel, toe in self._foot_frames
        }

    def step(
        self,
        q: np.ndarray,
        v: np.ndarray,
        a: np.ndarray,
        plate_wrenches: Mapping[str, tuple[np.ndarray, np.ndarray]],
    ) -> TorqueResult:
        """Torques for one frame; q, v, a in ``COORDINATES`` order."""
        b = self.biped
        qp, vp, ap = b.pin_states(q, v, a)
        loads = self.loads(qp, plate_wrenches)
        # A load implies loads() ran the forward kinematics of qp (for the feet).
        wrenches = {f: ld.wrench for f, ld in loads.items()}
        tau = rnea_with_loads(b, qp, vp, ap, wrenches, placed=True, fext=self._fext)
        return TorqueResult(b.generalized(tau, qp), loads)


def _sum_loads(loads: Sequence[GroundLoad]) -> GroundLoad:
    if len(loads) == 1:
        return loads[0]
    force = np.sum([ld.force for ld in loads], axis=0)
    moment = np.sum([ld.moment for ld in loads], axis=0)
    weights = np.array([ld.force[2] for ld in loads])
    cop = np.average([ld.cop for ld in loads], axis=0, weights=weights)
    return GroundLoad("+".join(ld.plate for ld in loads), force, moment, cop)
