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
@dataclass
class BodyReadings:
    """Predicted readings in each sensor's body (segment) frame and their Jacobians.

    Vectors (x, z) are complex ``x + iz``; Jacobian columns in filter-coordinate order.

    - ``rate`` (S,): sagittal rate (body y; the gyro reads ``gyro_axis * rate``), d/dqd
      is :attr:`PlanarChain.s`;
    - ``accel`` (S,): specific force; ``d_accel`` (S, 3, N): d/dq, d/dqd, d/dqdd;
    - ``up`` (S,): world up; ``d_up`` (S, N): d/dq;
    - ``foot_z`` (F,): heights of the foot points; :meth:`PlanarChain.foot_row` their
      d/dq rows.
    """

    rate: np.ndarray
    accel: np.ndarray
    d_accel: np.ndarray
    up: np.ndarray
    d_up: np.ndarray
    foot_z: np.ndarray
    foot_e: np.ndarray  # (F, K): exp(-i angle) of each foot term


@dataclass
class ChainReadings:
    """Predicted readings (S, 3) and Jacobians (S, 3, N) in sensor axes, filter-coordinate
    order; the foot points' heights (F,) and d/dq rows (F, N).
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
    """The sensors of an :class:`ImuModel` and some foot frames as planar chain terms.

    A planar rotation ``Ry(angle)`` of an (x, z) vector is the product of ``x + iz`` with
    ``exp(-i angle)``, and ``J`` (its derivative at zero) the product with ``-i``.
    """

    def __init__(self, sensors: Sequence[_Point], feet: Sequence[_Point], base: np.ndarray,
                 n: int) -> None:
        """Use :meth:`build`."""
        self.n = n
        a, c = _stack(sensors, n)
        self.a = a  # (S, K, N) angle rows of the terms
        self.ac = a.astype(complex)
        self.c = c[..., 0] + 1j * c[..., 1]  # (S, K) offsets
        self.jc = -1j * self.c
        self.s = np.array([p.s for p in sensors])  # (S, N) body angle rows
        self.base = base[0] + 1j * base[1]  # (N,) root translations
        rt = np.array([p.rot.T for p in sensors])  # body -> sensor axes
        self.rot = np.swapaxes(rt, 1, 2)  # sensor -> body axes
        self.m2 = rt[:, :, [0, 2]]  # (S, 3, 2): (x, z) in the body -> sensor axes
        self.gyro_axis = rt[:, :, 1]  # (S, 3): sensor-axes direction of body y
        fa, fc = _stack(feet, n)
        self.fa = fa
        self.fc = fc[..., 0] + 1j * fc[..., 1]
        self._coef = np.empty((len(sensors), 3, a.shape[1]), complex)
        self._coef[:, 0] = self.jc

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

    def body(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> BodyReadings:
        """Readings and Jacobians in body axes at filter-order ``q, v, a``."""
        ang = self.a @ np.stack([q, v, a], axis=1)  # (S, K, 3) term angles, rates, accels
        sv = self.s @ np.stack([q, v], axis=1)  # (S, 2) body angle and rate
        e = np.exp(-1j * (ang[..., 0] - sv[:, 0:1]))  # Ry(term angle - body angle)
        w = ang[..., 1]
        # Classical acceleration in body axes: terms Ry(rel) (J c phi'' - c phi'^2), plus
        # the root's B q'' and gravity rotated into the body (Ry(-body angle)).
        term = self.jc * ang[..., 2] - self.c * (w * w)
        eb = np.exp(1j * sv[:, 0])
        body = eb * (self.base @ a + 1j * GRAVITY)
        coef = self._coef
        coef[:, 1] = -2.0 * self.c * w
        coef[:, 2] = -1j * term
        coef *= e[:, None, :]
        accel = coef[:, 2].sum(axis=1) * 1j + body
        d = coef @ self.ac  # (S, 3, N): d/dqdd, d/dqd, d/dq (the last with the full rows)
        d[:, 0] += eb[:, None] * self.base
        # d/dq: terms' rows are relative to the body angle; the gravity part turns with it.
        d[:, 2] -= (coef[:, 2].sum(axis=1) - 1j * body)[:, None] * self.s
        coef[:, 0] = self.jc  # restore the constant row
        fe = np.exp(-1j * (self.fa @ q))
        foot_z = (fe * self.fc).sum(axis=1).imag + self.base.imag @ q
        return BodyReadings(sv[:, 1], accel, d[:, ::-1], 1j * eb, -eb[:, None] * self.s,
                            foot_z, fe)

    def foot_row(self, r: BodyReadings, i: int) -> np.ndarray:
        """d/dq of foot point ``i``'s height."""
        return ((r.foot_e[i] * -1j * self.fc[i]) @ self.fa[i]).imag + self.base.imag

    def evaluate(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> ChainReadings:
        """The readings of :class:`ImuModel` (sensor axes) and Jacobians, from :meth:`body`."""
        r = self.body(q, v, a)
        m2 = self.m2

        def axes(z: np.ndarray) -> np.ndarray:  # (S, ...) complex -> (S, 3, ...) sensor axes
            return np.einsum("sij,sj...->si...", m2, np.stack([z.real, z.imag], axis=1))

        dq, dv, da = (axes(r.d_accel[:, k]) for k in range(3))
        feet = np.array([self.foot_row(r, i) for i in range(len(r.foot_z))])
        return ChainReadings(
            self.gyro_axis * r.rate[:, None], self.gyro_axis[:, :, None] * self.s[:, None, :],
            axes(r.accel), dq, dv, da, axes(r.up), axes(r.d_up), r.foot_z, feet,
        )
