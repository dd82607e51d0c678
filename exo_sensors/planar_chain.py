"""Closed-form sagittal kinematics of the IMU chain: the readings of :class:`ImuModel` and
their exact Jacobians for all sensors at once, in numpy, without Pinocchio per frame.

The biped is planar: every joint rotates about the world y axis or (at the root) translates
along x or z, and no joint placement is rotated. A point fixed on a body then sits at
``p = B q + sum_m Ry(a_m . q) c_m`` (x, z components): ``B`` the root translations, ``c_m``
the constant offsets along the chain (joint placements, then the point's own offset) and
``a_m`` the coefficients of the coordinates in the angle of the frame each is expressed in.
Velocities, accelerations and their derivatives follow by hand (``Ry' = Ry J``, ``Ry'' =
-Ry``). :meth:`PlanarChain.build` returns None for a model it cannot express this way (the
filter then uses Pinocchio). Coordinates of the model that are not filter coordinates (a
knee path's offsets) are held at zero, as :meth:`exo_dynamics.model.Biped.to_pin` holds them.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from exo_sensors.imu_model import GRAVITY, ImuModel

_ROOT_AXES = {"JointModelPX": (1.0, 0.0), "JointModelPZ": (0.0, 1.0)}


def _axis_sign(jm: object) -> float | None:
    """+1/-1 for a revolute joint about +y/-y, None for any other joint."""
    name = jm.shortname()  # type: ignore[attr-defined]
    if name == "JointModelRY":
        return 1.0
    if name == "JointModelRevoluteUnaligned":
        ax = np.asarray(jm.extract().axis, float)  # type: ignore[attr-defined]
        if ax[0] == 0.0 and ax[2] == 0.0 and abs(ax[1]) == 1.0:
            return float(ax[1])
    return None


@dataclass(frozen=True)
class _Point:
    """One point: its angle rows ``a`` (K, N), offsets ``c`` (K, 2), body angle row ``s``."""

    a: np.ndarray
    c: np.ndarray
    s: np.ndarray
    rot: np.ndarray  # (3, 3): point frame axes in the body frame


def _point(model: pin.Model, fid: int, col: dict[int, int], n: int,
           base: np.ndarray) -> _Point | None:
    """The chain terms of frame ``fid`` (None when the model is not planar)."""
    frame = model.frames[fid]
    chain = []
    j = frame.parentJoint
    while j > 0:
        chain.append(j)
        j = model.parents[j]
    phi = np.zeros(n)
    rows, offs = [], []
    for j in reversed(chain):
        place = model.jointPlacements[j]
        if not np.array_equal(place.rotation, np.eye(3)):
            return None
        t = place.translation
        if t[0] != 0.0 or t[2] != 0.0:
            rows.append(phi.copy())
            offs.append((t[0], t[2]))
        jm = model.joints[j]
        k = col.get(jm.idx_v)
        if jm.nv != 1:
            return None
        if k is None:  # not a filter coordinate: held at zero, an identity motion
            continue
        sign = _axis_sign(jm)
        if sign is not None:
            phi[k] += sign
        elif jm.shortname() in _ROOT_AXES and not phi.any():
            base[:, k] = _ROOT_AXES[jm.shortname()]
        else:
            return None
    r = frame.placement.translation
    rows.append(phi.copy())
    offs.append((r[0], r[2]))
    return _Point(np.array(rows), np.array(offs, float), phi, frame.placement.rotation.copy())


def _stack(points: Sequence[_Point], n: int) -> tuple[np.ndarray, np.ndarray]:
    """Angle rows (P, K, N) and offsets (P, K, 2), zero-padded to the longest chain."""
    k = max(len(p.c) for p in points)
    a, c = np.zeros((len(points), k, n)), np.zeros((len(points), k, 2))
    for i, p in enumerate(points):
        a[i, : len(p.c)], c[i, : len(p.c)] = p.a, p.c
    return a, c


def _rot(cos: np.ndarray, sin: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``Ry(angle) v`` for (x, z) vectors ``v`` (..., 2), angles given by cos/sin (...)."""
    out = np.empty_like(v)
    out[..., 0] = cos * v[..., 0] + sin * v[..., 1]
    out[..., 1] = cos * v[..., 1] - sin * v[..., 0]
    return out


def _j(v: np.ndarray) -> np.ndarray:
    """``J v`` = d/dangle of ``Ry(angle) v`` at zero: (z, -x)."""
    out = np.empty_like(v)
    out[..., 0] = v[..., 1]
    out[..., 1] = -v[..., 0]
    return out


@dataclass
class ChainReadings:
    """Predicted readings (S, 3) and Jacobians (S, 3, N) in filter-coordinate order; the
    foot points' heights (F,) and their d/dq rows (F, N).
    """

    gyro: np.ndarray
    dg_v: np.ndarray  # d gyro / d qd (d/dq and d/dqdd are zero on a planar chain)
    accel: np.ndarray
    df_q: np.ndarray
    df_v: np.ndarray
    df_a: np.ndarray
    up: np.ndarray
    du_q: np.ndarray
    foot_z: np.ndarray
    foot_jz: np.ndarray


class PlanarChain:
    """The sensors of an :class:`ImuModel` and some foot frames as planar chain terms."""

    def __init__(self, sensors: Sequence[_Point], feet: Sequence[_Point], base: np.ndarray,
                 n: int) -> None:
        """Use :meth:`build`."""
        self.n = n
        self.base = base  # (2, N): root translations
        self.a, self.c = _stack(sensors, n)
        self.jc = _j(self.c)
        self.s = np.array([p.s for p in sensors])  # (S, N) body angle rows
        self.rel = self.a - self.s[:, None, :]  # rows of the angles relative to the body
        rt = np.array([p.rot.T for p in sensors])  # body -> sensor axes
        self.m2 = rt[:, :, [0, 2]]  # (S, 3, 2): (x, z) in the body -> sensor axes
        self.gyro_axis = rt[:, :, 1]  # (S, 3): sensor-axes direction of body y
        self.fa, self.fc = _stack(feet, n)
        self.fjc = _j(self.fc)

    @classmethod
    def build(cls, imu: ImuModel, coordinates_index: Sequence[int],
              feet: Sequence[int]) -> PlanarChain | None:
        """From ``imu``'s model: ``coordinates_index`` the velocity index of each filter
        coordinate, ``feet`` frame ids. None when the model is not a planar chain.
        """
        model = imu.model
        n = len(coordinates_index)
        col = {int(iv): k for k, iv in enumerate(coordinates_index)}
        if model.nq != model.nv:
            return None
        base = np.zeros((2, n))
        sensors = [_point(model, f, col, n, base) for f in imu.frames]
        foot = [_point(model, f, col, n, base) for f in feet]
        if any(p is None for p in (*sensors, *foot)) or not sensors or not foot:
            return None
        return cls(sensors, foot, base, n)  # type: ignore[arg-type]

    def evaluate(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> ChainReadings:
        """Readings and Jacobians at filter-order ``q, v, a``."""
        phi, w, al = self.a @ q, self.a @ v, self.a @ a  # (S, K) term angles and rates
        ps, ws = self.s @ q, self.s @ v  # (S,) body angles and rates
        rel = phi - ps[:, None]
        cr, sr = np.cos(rel), np.sin(rel)
        # Classical acceleration in body (x, z) axes: terms Ry(rel) (J c phi'' - c phi'^2)
        # plus the root's B q'' and gravity rotated into the body.
        term = self.jc * al[..., None] - self.c * (w * w)[..., None]
        cs, ss = np.cos(ps), np.sin(ps)
        lift = self.base @ a
        lift[1] += GRAVITY
        body = _rot(cs, -ss, np.broadcast_to(lift, (len(ps), 2)))  # Ry(-phi_s) (B q'' + g)
        f2 = _rot(cr, sr, term).sum(axis=1) + body
        dfa = np.einsum("skc,skn->scn", _rot(cr, sr, self.jc), self.a)
        dfa += _rot(cs[:, None], -ss[:, None], np.broadcast_to(self.base.T, (len(ps), self.n, 2))
                    ).transpose(0, 2, 1)
        dfv = np.einsum("skc,skn->scn", _rot(cr, sr, -2.0 * self.c * w[..., None]), self.a)
        dfq = np.einsum("skc,skn->scn", _rot(cr, sr, _j(term)), self.rel)
        dfq -= _j(body)[:, :, None] * self.s[:, None, :]
        m2 = self.m2
        up2 = np.stack([-ss, cs], axis=1)
        dup2 = -np.stack([cs, ss], axis=1)[:, :, None] * self.s[:, None, :]
        gyro = self.gyro_axis * ws[:, None]
        dg_v = self.gyro_axis[:, :, None] * self.s[:, None, :]
        fphi = self.fa @ q
        fcos, fsin = np.cos(fphi), np.sin(fphi)
        foot_z = (fcos * self.fc[..., 1] - fsin * self.fc[..., 0]).sum(axis=1) + self.base[1] @ q
        foot_jz = np.einsum("fk,fkn->fn", fcos * self.fjc[..., 1] - fsin * self.fjc[..., 0],
                            self.fa) + self.base[1]
        return ChainReadings(
            gyro, dg_v, np.einsum("sij,sj->si", m2, f2),
            m2 @ dfq, m2 @ dfv, m2 @ dfa, np.einsum("sij,sj->si", m2, up2), m2 @ dup2,
            foot_z, foot_jz,
        )
