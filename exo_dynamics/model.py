"""The Pinocchio model of the planar biped, built from URDF (generated or the user's own)."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np
import pinocchio as pin

from exo_core.errors import ExoError
from exo_core.names import COORDINATES, LUMBAR
from exo_dynamics.anthropometry import Subject
from exo_dynamics.knee_path import KneePath
from exo_dynamics.urdf import subject_urdf

FOOT_FRAMES = ("heel", "toe", "sole")


class ModelError(ExoError, ValueError):
    """Raised when a URDF does not describe the expected planar biped."""


@dataclass
class Biped:
    """A Pinocchio model with the name maps the pipeline needs.

    ``idx`` maps a coordinate name to its index in q (nq == nv for this planar model), so a
    vector ordered as :data:`COORDINATES` is ``x[biped.order]``. A model with a ``lumbar``
    joint has :attr:`coordinates` = :data:`COORDINATES` + (``lumbar``,); a vector of the nine
    :data:`COORDINATES` then holds the lumbar joint at zero (the welded trunk).
    """

    model: pin.Model
    data: pin.Data
    urdf: str
    idx: dict[str, int]
    foot_joint: dict[str, int]  # foot name -> Pinocchio joint id of its ankle
    frame: dict[str, int]  # frame name (heel_r, toe_r, sole_r, ...) -> frame id
    load_joint: dict[str, int] = field(default_factory=dict)  # load target -> joint id
    knee_path: KneePath | None = None  # the moving knee centre (None: hinge knees)
    knee_dofs: dict[str, tuple[int, int, int]] = field(default_factory=dict)
    """Per side (r, l) with a knee path: v indices of the knee, its x and its z offset."""

    def __post_init__(self) -> None:
        """Loads go on the feet, or with ``seat`` on the pelvis (a seat under the hips)."""
        if not self.load_joint:
            self.load_joint = {**self.foot_joint, "seat": self.model.getJointId("pelvis_tilt")}

    @cached_property
    def order(self) -> np.ndarray:
        """Indices in q of :data:`COORDINATES`, in that order (computed once)."""
        return np.array([self.idx[c] for c in COORDINATES])

    @property
    def has_lumbar(self) -> bool:
        """True when the trunk has a lumbar joint (else pelvis and torso are welded)."""
        return LUMBAR in self.idx

    @cached_property
    def coordinates(self) -> tuple[str, ...]:
        """All coordinates: :data:`COORDINATES`, then ``lumbar`` when the model has one."""
        return COORDINATES + ((LUMBAR,) if self.has_lumbar else ())

    @cached_property
    def full_order(self) -> np.ndarray:
        """Indices in q of :attr:`coordinates`, in that order."""
        return np.array([self.idx[c] for c in self.coordinates])

    @cached_property
    def _to_pin_index(self) -> np.ndarray | None:
        """``full_order``'s inverse when :attr:`coordinates` are all of q (else None)."""
        nv = self.model.nv
        if len(self.coordinates) != nv:
            return None
        inv = np.empty(nv, int)
        inv[self.full_order] = np.arange(nv)
        return inv

    def to_pin(self, values: np.ndarray) -> np.ndarray:
        """Reorder a vector from :data:`COORDINATES` (or :attr:`coordinates`) order to
        Pinocchio's q order; coordinates not given are zero.
        """
        inv = self._to_pin_index
        values = np.asarray(values, float)
        if inv is not None and values.shape == inv.shape:
            return values[inv]
        out = np.zeros(self.model.nv)
        out[self.order] = values
        return out

    def from_pin(self, values: np.ndarray) -> np.ndarray:
        """Reorder a Pinocchio vector (or rows of them) to :data:`COORDINATES` order."""
        return np.asarray(values).take(self.order, -1)

    def pin_states(
        self, q: np.ndarray, v: np.ndarray, a: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Pinocchio q, v, a from :data:`COORDINATES`-ordered ones, the knee offsets (with a
        knee path) prescribed by the knee angles.
        """
        qp, vp, ap = self.to_pin(q), self.to_pin(v), self.to_pin(a)
        if self.knee_path is not None:
            for k, ix, iz in self.knee_dofs.values():
                p, pd, pdd, _ = self.knee_path.states(qp[k], vp[k], ap[k])
                qp[[ix, iz]], vp[[ix, iz]], ap[[ix, iz]] = p, pd, pdd
        return qp, vp, ap

    def from_pin_full(self, values: np.ndarray) -> np.ndarray:
        """Reorder a Pinocchio vector (or rows of them) to :attr:`coordinates` order."""
        return np.asarray(values).take(self.full_order, -1)


    def generalized(self, tau_pin: np.ndarray, q_pin: np.ndarray) -> np.ndarray:
        """Generalized forces in :data:`COORDINATES` order from Pinocchio's: with a knee path
        each knee's is its rotation's plus its offsets' through d(offset)/d(knee).
        """
        tau = np.asarray(tau_pin, float)
        if self.knee_path is not None:
            tau = tau.copy()
            for k, ix, iz in self.knee_dofs.values():
                dx, dz = self.knee_path.offset(q_pin[k], 1)
                tau[k] += tau[ix] * dx + tau[iz] * dz
        return self.from_pin(tau)


def build_from_urdf(urdf: str, knee_path: KneePath | None = None) -> Biped:
    """Build the model from URDF text; check it has the planar biped's coordinates (and with
    ``knee_path`` the prismatic ``knee_tx_<side>``, ``knee_tz_<side>`` it moves).
    """
    model = pin.buildModelFromXML(urdf)
    if model.nq != model.nv:
        raise ModelError("the URDF must use 1-DoF joints only (planar model)")
    idx: dict[str, int] = {}
    for name in COORDINATES:
        if not model.existJointName(name):
            raise ModelError(f"URDF has no joint named {name!r} (needs {COORDINATES})")
        idx[name] = model.joints[model.getJointId(name)].idx_q
    dofs: dict[str, tuple[int, int, int]] = {}
    if knee_path is not None:
        for side in ("r", "l"):
            names_ = (f"knee_{side}", f"knee_tx_{side}", f"knee_tz_{side}")
            if not all(model.existJointName(n) for n in names_):
                raise ModelError(f"a knee path needs the joints {names_} in the URDF")
            ix, iz = (model.joints[model.getJointId(n)].idx_v for n in names_[1:])
            dofs[side] = (idx[names_[0]], ix, iz)
    if model.existJointName(LUMBAR):
        idx[LUMBAR] = model.joints[model.getJointId(LUMBAR)].idx_q
    expected = len(idx) + 2 * len(dofs)
    if model.nq != expected:
        raise ModelError(f"URDF has {model.nq} coordinates, expected {expected}: "
                         f"{COORDINATES}, optionally {LUMBAR!r} and a knee path's offsets")
    frames: dict[str, int] = {}
    for side in ("r", "l"):
        for f in FOOT_FRAMES:
            name = f"{f}_{side}"
            if not model.existFrame(name):
                raise ModelError(f"URDF has no frame named {name!r}")
            frames[name] = model.getFrameId(name)
    foot_joint = {f"foot_{s}": model.getJointId(f"ankle_{s}") for s in ("r", "l")}
    return Biped(model, model.createData(), urdf, idx, foot_joint, frames,
                 knee_path=knee_path, knee_dofs=dofs)


def build_biped(subject: Subject) -> Biped:
    """Build the model of ``subject`` through its generated URDF (with its knee path)."""
    return build_from_urdf(subject_urdf(subject), subject.knee_path)


def load_biped(path: str | Path) -> Biped:
    """Build the model from a user's URDF file."""
    return build_from_urdf(Path(path).read_text(encoding="utf-8"))


def foot_points(biped: Biped, q: np.ndarray) -> dict[str, np.ndarray]:
    """World positions of the heel, toe and sole frames at Pinocchio configuration ``q``."""
    pin.framesForwardKinematics(biped.model, biped.data, q)
    return {name: biped.data.oMf[fid].translation.copy() for name, fid in biped.frame.items()}


def center_of_mass(biped: Biped, q: np.ndarray) -> np.ndarray:
    """Whole-body centre of mass in ``world``."""
    return pin.centerOfMass(biped.model, biped.data, q).copy()
